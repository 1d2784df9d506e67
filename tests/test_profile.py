"""Motion profiles: file round trip, interpolation, and one clear refusal per kind of bad input.

Reference values are written out by hand from the numbers in each test (no call into the module
under test computes an expected figure).
"""

from __future__ import annotations

import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from sim_core.errors import DataError
from sim_core.loop.platform_config import AxisLimits
from sim_core.studies.profile import COLUMNS, FORMAT, Profile, load_profile, write_profile

HEADER = ",".join(COLUMNS)
DEFAULT_LIMITS = (AxisLimits.heave_default(), AxisLimits.pitch_default())
# default envelope: heave +-0.1 m, 1 m/s, 20 m/s^2, 1000 m/s^3;
#                   pitch +-0.2618 rad, 3 rad/s, 100 rad/s^2, 5000 rad/s^3


def _write(tmp_path: Path, text: str, name: str = "p.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _rows(*rows: tuple[float, ...]) -> str:
    return "".join(",".join(repr(v) for v in row) + "\n" for row in rows)


REST = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _at_rest(n: int, dt: float = 0.001) -> list[list[float]]:
    return [[k * dt, *REST] for k in range(n)]


def _text(rows: list[list[float]], comments: str = "# source: test\n") -> str:
    return comments + HEADER + "\n" + _rows(*map(tuple, rows))


def _sine(n: int = 11, dt: float = 0.001) -> tuple[np.ndarray, ...]:
    """heave 0.01 sin(10 pi t) m, pitch 0.05 cos(10 pi t) rad and their exact derivatives."""
    t = np.arange(n) * dt
    w = 10 * math.pi
    x = np.column_stack([0.01 * np.sin(w * t), 0.05 * np.cos(w * t)])
    v = np.column_stack([0.01 * w * np.cos(w * t), -0.05 * w * np.sin(w * t)])
    a = -(w**2) * x
    return t, x, v, a


# --- round trip and sampling ------------------------------------------------------------------


def test_write_then_load_round_trips_exactly(tmp_path: Path) -> None:
    t, x, v, a = _sine()
    path = write_profile(
        tmp_path / "sine.csv", t, x, v, a, metadata={"source_config": "thesis.yaml", "speed": 20}
    )
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[:4] == [f"# format: {FORMAT}", "# source_config: thesis.yaml", "# speed: 20",
                         HEADER]  # fmt: skip
    assert len(lines) == 4 + 11
    profile = load_profile(path, DEFAULT_LIMITS)
    np.testing.assert_array_equal(profile.times, t)
    np.testing.assert_array_equal(profile.positions, x)
    np.testing.assert_array_equal(profile.velocities, v)
    np.testing.assert_array_equal(profile.accelerations, a)
    assert dict(profile.metadata) == {"format": FORMAT, "source_config": "thesis.yaml",
                                      "speed": "20"}  # fmt: skip
    assert profile.n_samples == 11 and profile.start_s == 0.0
    assert profile.duration_s == pytest.approx(0.01, abs=1e-15)
    with pytest.raises(ValueError, match="read-only"):
        profile.positions[0, 0] = 1.0
    with pytest.raises(TypeError):
        profile.metadata["speed"] = "30"  # type: ignore[index]


def test_hand_written_file_without_format_key(tmp_path: Path) -> None:
    text = (
        "# hand written, no key\n#speed: 20 m/s\n\n"
        f"{HEADER}\n0, 0, 0, 0, 0, 0, 0\n 0.5 ,0.01,-0.02,0,0,0,0\n\n"
    )
    profile = load_profile(_write(tmp_path, text))
    assert dict(profile.metadata) == {"speed": "20 m/s"}
    np.testing.assert_array_equal(profile.positions, [[0.0, 0.0], [0.01, -0.02]])


def test_sample_interpolates_linearly_and_holds_the_ends() -> None:
    profile = Profile(
        times=np.array([0.0, 0.1, 0.3]),
        positions=np.array([[0.0, 0.0], [0.01, -0.02], [0.03, 0.04]]),
        velocities=np.array([[0.1, 0.0], [0.2, -0.4], [0.0, 0.4]]),
        accelerations=np.array([[1.0, 2.0], [3.0, 4.0], [-1.0, 0.0]]),
    )
    # t = 0.2 is halfway between samples 1 and 2
    position, velocity, acceleration = profile.sample(0.2)
    np.testing.assert_allclose(position, [0.02, 0.01], rtol=0, atol=1e-15)
    np.testing.assert_allclose(velocity, [0.1, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(acceleration, [1.0, 2.0], rtol=0, atol=1e-15)
    # t = 0.025 is a quarter of the way from sample 0 to sample 1
    position, velocity, acceleration = profile.sample(0.025)
    np.testing.assert_allclose(position, [0.0025, -0.005], rtol=0, atol=1e-15)
    np.testing.assert_allclose(velocity, [0.125, -0.1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(acceleration, [1.5, 2.5], rtol=0, atol=1e-15)
    # at a sample time: that sample exactly
    position, velocity, _ = profile.sample(0.1)
    assert position.tolist() == [0.01, -0.02] and velocity.tolist() == [0.2, -0.4]
    for before in (-1.0, 0.0, math.nan):
        position, velocity, acceleration = profile.sample(before)
        assert position.tolist() == [0.0, 0.0] and acceleration.tolist() == [1.0, 2.0]
    for after in (0.3, 7.0, math.inf):
        position, velocity, acceleration = profile.sample(after)
        assert position.tolist() == [0.03, 0.04] and velocity.tolist() == [0.0, 0.4]
    # going back in time after playing forward
    assert profile.sample(0.05)[0].tolist() == pytest.approx([0.005, -0.01], abs=1e-15)


def test_sample_reuses_one_buffer_and_allocates_nothing() -> None:
    n = 100_000  # 100 s at 1 kHz: any copy of the arrays would allocate megabytes
    t = np.arange(n) * 1e-3
    x = np.column_stack([0.01 * np.sin(t), 0.1 * np.sin(t)])
    profile = Profile(t, x, np.zeros((n, 2)), np.zeros((n, 2)))
    first = profile.sample(0.5)
    assert all(a is b for a, b in zip(profile.sample(1.5), first, strict=True))
    tracemalloc.start()
    try:
        for k in range(20_000):
            profile.sample(k * 0.0037)  # increasing, crossing several samples per call
        for k in range(200):
            profile.sample(90.0 - k * 0.4)  # decreasing: the search path
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 20_000, f"sample() allocated up to {peak} bytes"


def test_random_profiles_within_the_envelope_stay_within_it_when_sampled(tmp_path: Path) -> None:
    """Invariant (fixed seeds): interpolated states satisfy the bounds the samples satisfy."""
    limits = DEFAULT_LIMITS
    for seed in range(5):
        rng = np.random.default_rng(seed)
        n = 400
        t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, size=n))  # non-uniform sampling
        columns = []
        for axis_limits in limits:
            w = rng.uniform(2.0, 30.0, size=3)
            phase = rng.uniform(0, 2 * math.pi, size=3)
            amplitude = rng.uniform(0.2, 1.0, size=3)
            # scale the sum of sines so that each derivative uses at most 90 % of its bound
            scale = 0.9 * min(
                axis_limits.stroke_max / amplitude.sum(),
                axis_limits.max_velocity / (amplitude * w).sum(),
                axis_limits.max_acceleration / (amplitude * w**2).sum(),
                axis_limits.max_jerk / (amplitude * w**3).sum(),
            )
            arg = np.outer(t, w) + phase
            columns.append(
                (
                    (scale * amplitude * np.sin(arg)).sum(axis=1),
                    (scale * amplitude * w * np.cos(arg)).sum(axis=1),
                    -(scale * amplitude * w**2 * np.sin(arg)).sum(axis=1),
                )
            )
        x, v, a = (np.column_stack([columns[0][i], columns[1][i]]) for i in range(3))
        path = write_profile(tmp_path / f"random_{seed}.csv", t, x, v, a)
        profile = load_profile(path, limits)
        for query in rng.uniform(t[0] - 0.01, t[-1] + 0.01, size=2000):
            states = profile.sample(float(query))
            for axis, axis_limits in enumerate(limits):
                position, velocity, acceleration = (s[axis] for s in states)
                assert np.isfinite([position, velocity, acceleration]).all()
                assert axis_limits.stroke_min <= position <= axis_limits.stroke_max
                assert abs(velocity) <= axis_limits.max_velocity
                assert abs(acceleration) <= axis_limits.max_acceleration


# --- refusals: structure ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", r"p\.csv: empty motion profile"),
        ("# speed: 20\n\n", r"p\.csv: empty motion profile"),
        (HEADER + "\n", r"p\.csv: the header is not followed by any sample"),
        (HEADER + "\n0,0,0,0,0,0,0\n", r"p\.csv: a profile needs at least 2 samples, got 1"),
        (
            "# a\ntime_s,heave_m,pitch_rad,heave_rate_m_s,pitch_rate_rad_s,heave_acc_m_s2\n",
            r"p\.csv:2: wrong columns \(missing pitch_acc_rad_s2\); expected the header time_s,",
        ),
        (HEADER + ",foo\n", r"p\.csv:1: wrong columns \(unknown 'foo'\)"),
        (
            "time_s,pitch_rad,heave_m,heave_rate_m_s,pitch_rate_rad_s,heave_acc_m_s2,"
            "pitch_acc_rad_s2\n",
            r"p\.csv:1: wrong columns \(wrong order or repeated columns",
        ),
        ("t,x\n", r"p\.csv:1: wrong columns \(missing time_s, heave_m, .*unknown 't', 'x'\)"),
        (
            HEADER + "\n0,0,0,0,0,0,0\n0.001,abc,0,0,0,0,0\n",
            r"p\.csv:3: sample 1: heave_m = 'abc' is not a number",
        ),
        (
            HEADER + "\n0,0,0,0,0,0,0\n0.001,0,0,0,0,0\n",
            r"p\.csv:3: sample 1: 6 values, expected 7",
        ),
        (
            "# x: 1\n" + HEADER + "\n0,0,0,0,0,0,0\n0.001,0,0,0,nan,0,0\n",
            r"p\.csv:4: sample 1: pitch_rate_rad_s = 'nan'; expected a finite number",
        ),
        (
            HEADER + "\n0,0,0,0,0,0,-inf\n",
            r"p\.csv:2: sample 0: pitch_acc_rad_s2 = '-inf'; expected a finite number",
        ),
        (
            HEADER + "\n0,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n",
            r"p\.csv:4: sample 2: duplicate time: t = 0\.001 s after t = 0\.001 s",
        ),
        (
            HEADER + "\n0,0,0,0,0,0,0\n0.002,0,0,0,0,0,0\n0.001,0,0,0,0,0,0\n",
            r"p\.csv:4: sample 2: time goes backwards: t = 0\.001 s after t = 0\.002 s",
        ),
        (
            HEADER + "\n0,0,0,0,0,0,0\n# late: 1\n",
            r"p\.csv:3: comment after the header",
        ),
        ("# a: 1\n# a: 2\n", r"p\.csv:2: metadata key 'a' repeated"),
        (
            "# format: hybrid-tunnel motion profile 2\n" + HEADER + "\n0,0,0,0,0,0,0\n",
            r"unsupported format 'hybrid-tunnel motion profile 2'",
        ),
    ],
)
def test_malformed_files_are_refused_with_file_and_line(
    tmp_path: Path, text: str, expected: str
) -> None:
    with pytest.raises(DataError, match=expected) as caught:
        load_profile(_write(tmp_path, text), DEFAULT_LIMITS)
    assert "\n" not in str(caught.value), "one line"


def test_missing_or_binary_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"cannot read motion profile .*nothing\.csv"):
        load_profile(tmp_path / "nothing.csv")
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\x89MCAP0\r\n\xff\xfe")
    with pytest.raises(DataError, match="cannot read motion profile"):
        load_profile(path)


# --- refusals: envelope -----------------------------------------------------------------------


def _envelope_error(
    tmp_path: Path,
    rows: list[list[float]],
    limits: tuple[AxisLimits, AxisLimits] = DEFAULT_LIMITS,
) -> str:
    path = _write(tmp_path, _text(rows))  # line 1 comment, line 2 header: sample k on line k + 3
    load_profile(path)  # structurally fine: without limits it loads
    with pytest.raises(DataError) as caught:
        load_profile(path, limits)
    return str(caught.value).removeprefix(f"{tmp_path}/")


def test_beyond_stroke(tmp_path: Path) -> None:
    rows = _at_rest(10)
    rows[6][1] = 0.12  # heave 0.12 m at sample 6 (line 9); jumps allowed by a wide velocity bound
    message = _envelope_error(tmp_path, rows, (AxisLimits(max_velocity=1e3), DEFAULT_LIMITS[1]))
    assert message.startswith("p.csv:9: sample 6 (t = 0.006 s): heave position 0.12 m")
    assert "outside the platform's stroke [-0.1, 0.1] m" in message
    assert "range over the profile [0, 0.12] m" in message


def test_beyond_velocity(tmp_path: Path) -> None:
    rows = _at_rest(8)
    rows[3][4] = -3.5  # pitch rate at sample 3, limit 3 rad/s
    rows[5][4] = 4.0
    message = _envelope_error(tmp_path, rows, (DEFAULT_LIMITS[0], AxisLimits.pitch_default()))
    assert message.startswith("p.csv:6: sample 3 (t = 0.003 s): pitch velocity is 3.5 rad/s;")
    assert "the platform allows 3 rad/s (pitch max_velocity)" in message
    assert "the profile needs up to 4 rad/s (sample 5)" in message


def test_beyond_acceleration(tmp_path: Path) -> None:
    rows = [[k * 0.1, *REST] for k in range(6)]  # dt = 0.1 s keeps the jerk small
    rows[4][5] = 25.0  # heave 25 m/s^2 > 20; jerk 250 m/s^3 < 1000
    message = _envelope_error(tmp_path, rows)
    assert message.startswith("p.csv:7: sample 4 (t = 0.4 s): heave acceleration is 25 m/s^2;")
    assert "allows 20 m/s^2 (heave max_acceleration)" in message


def test_position_jump(tmp_path: Path) -> None:
    rows = _at_rest(6)
    for row in rows[3:]:
        row[1] = 0.005  # 5 mm in 1 ms: a mean velocity of 5 m/s, columns v and a say rest
    message = _envelope_error(tmp_path, rows)
    assert message.startswith(
        "p.csv:6: sample 3 (t = 0.003 s): heave mean velocity from the position jump between "
        "samples 2 and 3 is 5 m/s; the platform allows 1 m/s (heave max_velocity)"
    )


def test_velocity_jump(tmp_path: Path) -> None:
    rows = [[k * 0.01, *REST] for k in range(6)]
    rows[2][4] = 2.0  # pitch rate 0 -> 2 rad/s in 10 ms: 200 rad/s^2 > 100
    message = _envelope_error(tmp_path, rows)
    assert "p.csv:5: sample 2 (t = 0.02 s): pitch mean acceleration from the velocity jump" in (
        message
    )
    assert "is 200 rad/s^2; the platform allows 100 rad/s^2" in message


def test_jerk_limit(tmp_path: Path) -> None:
    rows = _at_rest(6)
    for row in rows[4:]:
        row[5] = 2.0  # heave acceleration 0 -> 2 m/s^2 in 1 ms: jerk 2000 m/s^3 > 1000
    message = _envelope_error(tmp_path, rows)
    assert message.startswith(
        "p.csv:7: sample 4 (t = 0.004 s): heave jerk (finite difference of the acceleration) "
        "between samples 3 and 4 is 2000 m/s^3; the platform allows 1000 m/s^3 (heave max_jerk)"
    )


def test_first_offending_sample_is_reported(tmp_path: Path) -> None:
    rows = [[k * 0.1, *REST] for k in range(12)]
    rows[9][1] = 0.2  # heave beyond stroke at sample 9
    rows[9][2] = 0.5  # pitch beyond stroke at sample 9 too
    rows[4][3] = 1.5  # heave velocity beyond 1 m/s at sample 4: first in time
    message = _envelope_error(
        tmp_path, rows, (AxisLimits(max_jerk=1e6), AxisLimits.pitch_default())
    )
    assert message.startswith("p.csv:7: sample 4 (t = 0.4 s): heave velocity is 1.5 m/s")
    rows[4][3] = 0.0
    message = _envelope_error(tmp_path, rows, (AxisLimits(max_velocity=10.0),) * 2)
    assert message.startswith("p.csv:12: sample 9 (t = 0.9 s): heave position 0.2 m"), (
        "at one sample: heave before pitch, stroke before the jumps"
    )


def test_bounds_are_inclusive(tmp_path: Path) -> None:
    limits = (AxisLimits(stroke_min=-0.1, stroke_max=0.1, max_velocity=1.0, max_acceleration=20.0,
                         max_jerk=1000.0),) * 2  # fmt: skip
    rows = [[k * 0.1, *REST] for k in range(4)]
    rows[1][1:] = [0.1, -0.1, 1.0, -1.0, 20.0, -20.0]  # every value exactly at its bound
    rows[2][1:] = [0.1, -0.1, 1.0, -1.0, 20.0, -20.0]
    load_profile(_write(tmp_path, _text(rows)), limits)
    with pytest.raises(DataError, match=r"sample 1 .*heave position 0\.1 m is outside"):
        tight = (AxisLimits(stroke_max=0.0999), limits[1])
        load_profile(_write(tmp_path, _text(rows), "tight.csv"), tight)


# --- writing ----------------------------------------------------------------------------------


def test_write_refuses_bad_arrays(tmp_path: Path) -> None:
    t, x, v, a = _sine(5)
    with pytest.raises(DataError, match=r"positions must have shape \(5, 2\)"):
        write_profile(tmp_path / "a.csv", t, x[:, :1], v, a)
    bad = v.copy()
    bad[3, 1] = math.nan
    with pytest.raises(DataError, match="sample 3: NaN or infinite"):
        write_profile(tmp_path / "a.csv", t, x, bad, a)
    with pytest.raises(DataError, match="sample 2: duplicate time"):
        write_profile(tmp_path / "a.csv", np.array([0, 1, 1, 2, 3.0]), x, v, a)
    with pytest.raises(DataError, match="metadata key 'a:b'"):
        write_profile(tmp_path / "a.csv", t, x, v, a, metadata={"a:b": 1})
    with pytest.raises(DataError, match="must be one line"):
        write_profile(tmp_path / "a.csv", t, x, v, a, metadata={"gust": "1-cos\n20 m/s"})
    assert not (tmp_path / "a.csv").exists()
