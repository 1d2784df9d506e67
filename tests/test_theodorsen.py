"""Theodorsen's C(k) against tabulated values and an independent Bessel-function form."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import j0, j1, y0, y1

from sim_core.aero.theodorsen import theodorsen, theodorsen_jones

# Tabulated C(k) = F + iG (Theodorsen 1935 tables; DESIGN.md section 2).
REFERENCE = [(0.1, 0.8319 - 0.1723j), (0.5, 0.5979 - 0.1507j), (1.0, 0.5394 - 0.1003j)]


@pytest.mark.parametrize(("k", "expected"), REFERENCE)
def test_theodorsen_matches_tabulated_values(k: float, expected: complex) -> None:
    value = complex(theodorsen(k))
    assert abs(value.real - expected.real) < 1e-4, (
        f"F({k}) = {value.real:.5f}, table {expected.real}"
    )
    assert abs(value.imag - expected.imag) < 1e-4, (
        f"G({k}) = {value.imag:.5f}, table {expected.imag}"
    )


def test_theodorsen_equals_bessel_form() -> None:
    # The classical form of F and G in Bessel functions of the first and second kind.
    k = np.geomspace(1e-3, 20.0, 60)
    den = (j1(k) + y0(k)) ** 2 + (y1(k) - j0(k)) ** 2
    f = (j1(k) * (j1(k) + y0(k)) + y1(k) * (y1(k) - j0(k))) / den
    g = -(y1(k) * y0(k) + j1(k) * j0(k)) / den
    np.testing.assert_allclose(theodorsen(k), f + 1j * g, rtol=0, atol=1e-12)


def test_theodorsen_limits_and_symmetry() -> None:
    assert complex(theodorsen(0.0)) == 1.0
    assert abs(complex(theodorsen(1e3)) - 0.5) < 1e-3, "C(k) -> 1/2 for k -> infinity"
    assert abs(complex(theodorsen(1e-6)) - 1.0) < 1e-4, "C(k) -> 1 for k -> 0"
    k = np.array([0.05, 0.3, 2.0])
    np.testing.assert_allclose(theodorsen(-k), np.conj(theodorsen(k)), atol=1e-15)
    assert theodorsen(k).shape == (3,)
    with pytest.raises(ValueError, match="finite"):
        theodorsen(np.nan)


def test_jones_rational_form() -> None:
    k = np.array([0.01, 0.1, 0.5, 1.0, 3.0])
    expected = 1 - 0.165 / (1 - 0.0455j / k) - 0.335 / (1 - 0.3j / k)
    np.testing.assert_allclose(theodorsen_jones(k), expected, atol=1e-14)
    assert complex(theodorsen_jones(0.0)) == 1.0
    assert abs(complex(theodorsen_jones(1e6)) - 0.5) < 1e-6


def test_jones_is_close_to_exact() -> None:
    # R.T. Jones' fit is good to a few per cent of |C| over the flutter range of k.
    k = np.geomspace(0.01, 2.0, 50)
    error = np.abs(theodorsen_jones(k) - theodorsen(k))
    assert np.max(error) < 0.02, f"max |C_J - C| = {np.max(error):.4f}"


def test_jones_is_the_transform_of_the_wagner_function() -> None:
    # C(k) = phi(0) + integral_0^inf phi'(s) exp(-i k s) ds (Fourier transform of dphi/ds).
    def dphi(s: float) -> float:
        return 0.165 * 0.0455 * np.exp(-0.0455 * s) + 0.335 * 0.3 * np.exp(-0.3 * s)

    for k in (0.05, 0.4, 1.5):
        re = quad(lambda s, k=k: dphi(s) * np.cos(k * s), 0, np.inf, limit=400)[0]
        im = quad(lambda s, k=k: -dphi(s) * np.sin(k * s), 0, np.inf, limit=400)[0]
        value = 0.5 + re + 1j * im
        assert abs(complex(theodorsen_jones(k)) - value) < 1e-6, f"k = {k}"
