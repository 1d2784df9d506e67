"""Shared test fixtures: paths and a uniform-beam config builder."""

from __future__ import annotations

import os

# One BLAS thread for the small dense problems here (a threaded BLAS on a shared 2-core machine
# turns a 0.3 s eigenproblem into 10 s); set before numpy is imported. Callers may override.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def uniform_beam(
    *,
    length_m: float = 1.0,
    ei_flap: float = 100.0,
    ei_lag: float = 2000.0,
    gj: float = 50.0,
    mass_per_length: float = 2.0,
    torsional_inertia: float = 1e-3,
    element_size_m: float = 0.02,
    elastic_axis: float = 0.4,
    mass_axis: float = 0.4,
    chord_m: float = 0.2,
) -> dict:
    """Plain data of a uniform one-segment direct-form beam config."""
    return {
        "name": "uniform",
        "chord_m": chord_m,
        "elastic_axis_chord": elastic_axis,
        "mass_axis_chord": mass_axis,
        "element_size_m": element_size_m,
        "segments": [
            {
                "length_m": length_m,
                "ei_flap_nm2": ei_flap,
                "ei_lag_nm2": ei_lag,
                "gj_nm2": gj,
                "mass_per_length_kg_m": mass_per_length,
                "torsional_inertia_kg_m": torsional_inertia,
            }
        ],
    }


@pytest.fixture
def repo() -> Path:
    return REPO


# DDS discovery never leaves this machine, whatever a test or a child process does.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
