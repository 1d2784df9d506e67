"""Wagner and Kuessner lag-state realisations: exact step responses equal Jones' formulas."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.linalg import expm

from sim_core.aero.indicial import (
    KUESSNER_JONES,
    WAGNER_JONES,
    IndicialFunction,
    lag_state_space,
    lag_state_space_semichords,
)
from sim_core.errors import ConfigError

Formula = Callable[[np.ndarray], np.ndarray]


def wagner_formula(s: np.ndarray) -> np.ndarray:
    return 1 - 0.165 * np.exp(-0.0455 * s) - 0.335 * np.exp(-0.3 * s)


def kuessner_formula(s: np.ndarray) -> np.ndarray:
    return 1 - 0.5 * np.exp(-0.13 * s) - 0.5 * np.exp(-s)


def exact_step_response(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, times: np.ndarray
) -> np.ndarray:
    """Unit-step response by the matrix exponential of the augmented system (x, u)' = (Ax+Bu, 0)."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n:] = b
    out = []
    for t in times:
        x = expm(aug * t)[:n, n]  # zero initial state, unit input
        out.append((c @ x + d[:, 0])[0])
    return np.array(out)


S = np.array([0.0, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 100.0, 400.0])


@pytest.mark.parametrize(
    ("function", "formula"), [(WAGNER_JONES, wagner_formula), (KUESSNER_JONES, kuessner_formula)]
)
def test_step_response_in_semichords(function: IndicialFunction, formula: Formula) -> None:
    a, b, c, d = lag_state_space_semichords(function)
    assert a.shape == (2, 2) and b.shape == (2, 1) and c.shape == (1, 2) and d.shape == (1, 1)
    np.testing.assert_allclose(exact_step_response(a, b, c, d, S), formula(S), rtol=0, atol=1e-6)
    np.testing.assert_allclose(function(S), formula(S), atol=1e-15)


@pytest.mark.parametrize(
    ("function", "formula"), [(WAGNER_JONES, wagner_formula), (KUESSNER_JONES, kuessner_formula)]
)
def test_step_response_in_physical_time(function: IndicialFunction, formula: Formula) -> None:
    speed, semichord = 20.0, 0.1  # 200 semichords per second
    a, b, c, d = lag_state_space(function, speed, semichord)
    times = S * semichord / speed
    np.testing.assert_allclose(exact_step_response(a, b, c, d, times), formula(S), atol=1e-6)


def test_initial_and_final_values() -> None:
    assert WAGNER_JONES.initial_value == pytest.approx(0.5, abs=1e-15)
    assert KUESSNER_JONES.initial_value == pytest.approx(0.0, abs=1e-15)
    for function in (WAGNER_JONES, KUESSNER_JONES):
        a, b, c, d = lag_state_space(function, 15.0, 0.2)
        dc_gain = (d - c @ np.linalg.solve(a, b))[0, 0]
        assert dc_gain == pytest.approx(1.0, abs=1e-12), f"{function.name}: f(inf) = 1"
    assert float(WAGNER_JONES(-1.0)) == 0.0


@pytest.mark.parametrize(("speed", "semichord"), [(-1.0, 0.1), (0.0, 0.1), (10.0, 0.0)])
def test_bad_flow_raises(speed: float, semichord: float) -> None:
    with pytest.raises(ConfigError, match=r"(speed_m_s|semichord_m) = .*expected .*> 0"):
        lag_state_space(WAGNER_JONES, speed, semichord)


def test_bad_indicial_function_raises() -> None:
    with pytest.raises(ConfigError, match="rates"):
        IndicialFunction("bad", (0.5,), (-0.1,))
    with pytest.raises(ConfigError, match="equal length"):
        IndicialFunction("bad", (0.5, 0.5), (0.1,))
