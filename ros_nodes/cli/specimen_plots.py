"""Frequency-response plot of specimen identification: measured against fitted root loads."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim_core.studies.specimen_identify import StepFit
from sim_core.studies.specimen_model import LOAD_UNITS, LOADS

AXIS_UNITS = (("heave", "m"), ("pitch", "rad"))


def write_frf_plot(step: StepFit, out_dir: Path) -> Path:
    """``frf_wind_off.png`` / ``frf_wind_on.png``: per axis (columns) and root load (rows), the
    magnitude (with 2 sigma) and phase of the measured response, the model's before the fit and
    the fitted one."""
    wind = "wind_on" if step.wind_on else "wind_off"
    f = step.measured.frequencies_hz
    fig, axes = plt.subplots(2 * len(LOADS), 2, figsize=(12, 15), sharex=True)
    for column, (axis, unit) in enumerate(AXIS_UNITS):
        for row, (load, load_unit) in enumerate(zip(LOADS, LOAD_UNITS, strict=True)):
            ax_mag, ax_phase = axes[2 * row, column], axes[2 * row + 1, column]
            h = step.measured.response[column, :, row]
            sigma = step.measured.noise[column, :, row]
            ax_mag.loglog(f, np.abs(h), "o", ms=4, label="measured")
            ax_mag.fill_between(
                f, np.maximum(np.abs(h) - 2 * sigma, 1e-12), np.abs(h) + 2 * sigma, alpha=0.2, lw=0
            )
            ax_mag.loglog(f, np.abs(step.model[column, :, row]), "--", label="model")
            ax_mag.loglog(f, np.abs(step.fitted[column, :, row]), "-", label="fitted")
            error = step.fit_error[f"{axis}->{load}"]
            shown = np.abs(np.concatenate([h, step.fitted[column, :, row]]))
            ax_mag.set_ylim(shown.min() / 3, shown.max() * 3)
            ax_mag.set_title(f"{axis} -> {load}: residual {100 * error:.1f} %", fontsize=9)
            ax_mag.set_ylabel(f"[{load_unit}/{unit}]")
            for values, style in ((h, "o"), (step.model[column, :, row], "--")):
                ax_phase.semilogx(f, np.degrees(np.angle(values)), style, ms=4)
            ax_phase.semilogx(f, np.degrees(np.angle(step.fitted[column, :, row])), "-")
            ax_phase.set_ylabel("phase [deg]")
            ax_phase.set_ylim(-190, 190)
            for ax in (ax_mag, ax_phase):
                ax.grid(alpha=0.3, which="both")
        axes[-1, column].set_xlabel("frequency [Hz]")
    axes[0, 0].legend(fontsize=8)
    values = ", ".join(
        f"{name} {value:.4g} +- {std:.2g}"
        for name, value, std in zip(step.names, step.values, step.std, strict=True)
    )
    fig.suptitle(
        f"{wind.replace('_', ' ')}: {values}; reduced chi-square {step.chi2:.2f}", fontsize=9
    )
    fig.tight_layout()
    path = out_dir / f"frf_{wind}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
