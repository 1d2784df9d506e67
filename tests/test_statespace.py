"""State-space tools against closed forms: ZOH, FOH, prediction, interconnection, artifacts."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from sim_core.errors import DataError, ModelError
from sim_core.model.statespace import (
    DiscreteStepper,
    StateSpace,
    connect,
    discretize,
    load_model,
    predictive_foh,
    save_model,
    simulate,
)


def first_order(tau: float = 0.2) -> StateSpace:
    return StateSpace(
        np.array([[-1 / tau]]),
        np.array([[1 / tau]]),
        np.eye(1),
        np.zeros((1, 1)),
        ("u",),
        ("y",),
        ("x",),
    )


def test_zoh_step_response_is_exact():
    tau, dt = 0.2, 0.01
    y = simulate(discretize(first_order(tau), dt), np.ones((50, 1)))[:, 0]
    t = np.arange(50) * dt
    np.testing.assert_allclose(y, 1 - np.exp(-t / tau), rtol=0, atol=1e-14)


def test_foh_ramp_response_is_exact():
    # y' = (u - y)/tau with u = t: y = t - tau (1 - e^(-t/tau))
    tau, dt = 0.2, 0.01
    t = np.arange(60) * dt
    y = simulate(discretize(first_order(tau), dt, "foh"), t[:, None])[:, 0]
    np.testing.assert_allclose(y, t - tau * (1 - np.exp(-t / tau)), rtol=0, atol=1e-13)


@pytest.mark.parametrize("horizon", [1, 3])
def test_predictive_foh_predicts_the_ramp_response_ahead(horizon):
    tau, dt = 0.2, 0.01
    t = np.arange(60) * dt
    y = simulate(predictive_foh(first_order(tau), dt, 1.0, horizon), t[:, None])[:, 0]
    ahead = t + horizon * dt
    expected = ahead - tau * (1 - np.exp(-ahead / tau))
    # from the second sample on, the extrapolated input is the exact ramp
    np.testing.assert_allclose(y[1:], expected[1:], rtol=0, atol=1e-12)


def test_connect_solves_the_algebraic_loop():
    # Static gains: y1 = 2 u1, u1 = r - y2, y2 = 3 y1  ->  y1 = 2 r / 7.
    def gain(k: float) -> StateSpace:
        return StateSpace(
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((1, 0)),
            np.array([[k]]),
            ("u",),
            ("y",),
            (),
        )

    summing = StateSpace(
        np.zeros((0, 0)),
        np.zeros((0, 2)),
        np.zeros((1, 0)),
        np.array([[1.0, -1.0]]),
        ("r", "f"),
        ("e",),
        (),
    )
    loop = connect(
        [summing, gain(2.0), gain(3.0)],
        [("1.u", "0.e"), ("2.u", "1.y"), ("0.f", "2.y")],
        ["0.r"],
        ["1.y"],
    )
    assert loop.d[0, 0] == pytest.approx(2.0 / 7.0)


def test_stepper_allocates_nothing_per_step():
    model = discretize(first_order(), 0.01)
    stepper = DiscreteStepper(model)
    u = np.ones(1)
    stepper.step(u)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(1000):
        stepper.step(u)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert grown < 2048, f"{grown} bytes allocated over 1000 steps"


def test_stepper_reports_divergence():
    model = StateSpace(
        np.array([[math.inf]]),
        np.ones((1, 1)),
        np.eye(1),
        np.zeros((1, 1)),
        ("u",),
        ("y",),
        ("x",),
        0.01,
    )
    stepper = DiscreteStepper(model)
    stepper.reset([1.0])
    assert stepper.step(np.ones(1)) is False


def test_artifact_round_trip_and_refusals(tmp_path):
    model = StateSpace(
        np.array([[-1.0]]),
        np.array([[2.0]]),
        np.array([[3.0]]),
        np.array([[0.5]]),
        ("u",),
        ("y",),
        ("x",),
        None,
        {"speed_m_s": 20.0},
    )
    path = save_model(model, tmp_path / "m.npz", kind="test", version="1.2.3")
    loaded = load_model(path, kind="test")
    np.testing.assert_array_equal(loaded.a, model.a)
    assert loaded.input_names == ("u",) and loaded.metadata["speed_m_s"] == 20.0
    assert loaded.metadata["software_version"] == "1.2.3"
    with pytest.raises(DataError, match="model kind 'test'; expected 'other'"):
        load_model(path, kind="other")
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(DataError, match=r"not a (readable )?model artifact"):
        load_model(corrupt)
    with pytest.raises(DataError, match="no such model artifact"):
        load_model(tmp_path / "missing.npz")
    wrong_shape = tmp_path / "shape.npz"
    archive = dict(np.load(path, allow_pickle=False))
    archive["b"] = np.zeros((2, 2))
    np.savez(wrong_shape, **archive)
    with pytest.raises(DataError, match="shape"):
        load_model(wrong_shape)


def test_bad_shapes_are_refused():
    with pytest.raises(ModelError, match="B has shape"):
        StateSpace(
            np.zeros((2, 2)),
            np.zeros((3, 1)),
            np.zeros((1, 2)),
            np.zeros((1, 1)),
            ("u",),
            ("y",),
            ("a", "b"),
        )


def test_lifted_simulation_equals_the_stepper():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    a *= 0.95 / np.max(np.abs(np.linalg.eigvals(a)))
    model = StateSpace(
        a,
        rng.normal(size=(6, 2)),
        rng.normal(size=(3, 6)),
        rng.normal(size=(3, 2)),
        ("u1", "u2"),
        ("y1", "y2", "y3"),
        tuple(f"x{i}" for i in range(6)),
        0.01,
    )
    u = rng.normal(size=(1000, 2))
    from sim_core.model.statespace import simulate_lifted

    np.testing.assert_allclose(
        simulate_lifted(model, u, block=64), simulate(model, u), rtol=0, atol=1e-9
    )


def test_artifact_of_another_format_version_is_refused(tmp_path):
    import json

    model = StateSpace(
        np.array([[-1.0]]),
        np.ones((1, 1)),
        np.ones((1, 1)),
        np.zeros((1, 1)),
        ("u",),
        ("y",),
        ("x",),
    )
    path = save_model(model, tmp_path / "m.npz", kind="test", version="1")
    archive = dict(np.load(path, allow_pickle=False))
    meta = json.loads(str(archive["meta"]))
    meta["format_version"] = 99
    archive["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "future.npz", **archive)
    with pytest.raises(DataError, match="format version 99; this software reads version 1"):
        load_model(tmp_path / "future.npz")


def test_a_decaying_mode_never_reaches_subnormal_numbers():
    """x_(k+1) = 0.9 x_k from 1 reaches the subnormal range (below float's smallest normal,
    2.2e-308) after about 6720 steps, where arithmetic is ~100 times slower; the stepper zeroes
    states below 1e-150 every 64 steps, so it never gets there, and is exact until then."""
    tau = -0.01 / math.log(0.9)  # exp(-dt / tau) = 0.9 at dt = 0.01
    model = discretize(first_order(tau), 0.01, method="zoh")
    stepper = DiscreteStepper(model)
    stepper.reset([1.0])
    u = np.zeros(1)
    smallest_normal = np.finfo(float).tiny
    for k in range(1, 8001):
        assert stepper.step(u)
        x = abs(float(stepper.state[0]))
        assert x == 0.0 or x >= smallest_normal, f"subnormal state {x} at step {k}"
        if 0.9**k > 1e-140:
            assert x == pytest.approx(0.9**k, rel=1e-9), k
    assert stepper.state[0] == 0.0
