"""Helpers shared by the command-line front ends: config loading, output files, progress."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ros_nodes import names
from sim_core.config.schema import load_yaml
from sim_core.errors import ConfigError
from sim_core.run_config import (
    RunConfig,
    load_run_config,
    run_config_from_mapping,
    with_changes,
)


def namespace_argument(text: str) -> str:
    """``--namespace``: a ROS namespace (:func:`ros_nodes.names.check_namespace`)."""
    try:
        return names.check_namespace(text)
    except ConfigError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--namespace ")) from None


def is_wing_config(path: Path | None) -> bool:
    """True when ``path`` holds a wing config alone (segments, no run sections)."""
    if path is None:
        return False
    data = load_yaml(path)
    return isinstance(data, Mapping) and "segments" in data and "wing" not in data


def help_text(docstring: str | None) -> str:
    """A module docstring as ``--help`` text: reStructuredText's double backticks become single
    ones (a terminal shows them raw)."""
    return (docstring or "").replace("``", "`").strip()


def load_any_config(path: Path | None) -> RunConfig:
    """A run config, or a wing config placed into the default run (``--config`` accepts both).

    A wing alone takes the default run's aircraft, flight and numerics, but what depends on the
    wing comes from the wing: the aspect ratio of its finite-span lift slope
    (:attr:`BeamConfig.aspect_ratio`), not the thesis wing's 7.5.
    """
    if path is None:
        return load_run_config()
    if not is_wing_config(path):
        return load_run_config(path)
    default = load_yaml(_default_path())
    merged = {**default, "wing": dict(load_yaml(path))}
    try:
        config = run_config_from_mapping(merged, path.parent)
        return with_changes(config, aero={"aspect_ratio": config.wing.aspect_ratio})
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def aerodynamics_source(path: Path | None) -> str:
    """Where the aerodynamics of ``--config`` come from, for the output."""
    if path is None:
        return "the default run (thesis wing)"
    if is_wing_config(path):
        return "the default run, with the aspect ratio of the wing (2 span / chord)"
    return f"the run config {path}"


def _default_path() -> Path:
    from sim_core.run_config import DEFAULT_RUN_CONFIG

    return DEFAULT_RUN_CONFIG


def output_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {path}: cannot create directory: {exc.strerror}") from None
    return path


def write_json(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data, indent=2, default=_plain) + "\n", encoding="utf-8")
    return path


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_columns_csv(path: Path, times_s: np.ndarray, columns: Mapping[str, np.ndarray]) -> Path:
    """CSV with a ``time_s`` column then one column per signal; names carry their SI units."""
    names = list(columns)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["time_s", *names])
        data = np.column_stack([times_s, *(columns[n] for n in names)])
        for row in data:
            writer.writerow([repr(float(x)) for x in row])
    return path


def progress_bar(label: str):  # type: ignore[no-untyped-def]
    """A progress callback printing ``label: 45 %`` on stderr: one line, rewritten, on a
    terminal; elsewhere (a log, a pipe) a line at each quarter, so a log does not fill with
    carriage returns."""
    terminal = sys.stderr.isatty()
    shown = [-1]

    def report(done: int, total: int) -> None:
        percent = 100 * done // total
        if terminal:
            end = "\n" if done >= total else ""
            print(f"\r{label}: {percent:3d} %", end=end, file=sys.stderr, flush=True)
        elif percent // 25 > shown[0]:
            shown[0] = percent // 25
            print(f"{label}: {percent:3d} %", file=sys.stderr, flush=True)

    return report
