"""``hybrid-tunnel config``: check a config file, show the resolved default, write the schema."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from ros_nodes.cli.common import is_wing_config, load_any_config
from sim_core.model.assembly import build_parts, clamped_wing
from sim_core.run.preflight import check_run
from sim_core.run_config import run_config_text, schema_markdown


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "config",
        help="check, show or document run configs",
        description="Check a run or wing config (exit 0 if valid, 2 with one line naming the "
        "field otherwise), print the complete resolved config, or print the schema as Markdown. "
        "--check checks what the command named by --for needs: for a run or simulation, exactly "
        "what `run` checks before any node starts (every stage of the loop built from the config, "
        "plausible delays and airspeed, the platform's envelope holding the gust response, a step "
        "fine enough for the modes); "
        "flutter and beam need only a wing that assembles.",
    )
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--check", type=Path, metavar="FILE", help="validate FILE")
    group.add_argument(
        "--show",
        nargs="?",
        const="",
        metavar="FILE",
        help="print the resolved config (default: the embedded default)",
    )
    group.add_argument("--schema", action="store_true", help="print docs/run_config.md tables")
    parser.add_argument(
        "--for",
        dest="purpose",
        choices=("run", "flutter"),
        help="what --check checks for: run (exactly what `run` checks before any node starts; "
        "simulate needs a subset of it) or flutter (flutter and beam); "
        "default: flutter for a wing config alone, run for a run config",
    )
    parser.set_defaults(handler=run)


SHOWN_DIGITS = 15
"""Significant digits of the floats ``--show`` prints: a float's round-off from unit arithmetic
(``2613.5099999999998``) shows as the number it stands for (``2613.51``)."""


class _ShownDumper(yaml.SafeDumper):
    """YAML with floats rounded to :data:`SHOWN_DIGITS` significant digits."""


def _represent_float(dumper: yaml.SafeDumper, value: float) -> Any:
    return dumper.represent_float(float(f"{value:.{SHOWN_DIGITS}g}"))


_ShownDumper.add_representer(float, _represent_float)


def shown_text(config_text: str) -> str:
    """The resolved config as a person reads it (the bags store the exact text)."""
    return yaml.dump(yaml.safe_load(config_text), Dumper=_ShownDumper, sort_keys=False)


def run(args: argparse.Namespace) -> int:
    if args.check is not None:
        config = load_any_config(args.check)
        purpose = args.purpose or ("flutter" if is_wing_config(args.check) else "run")
        if purpose == "flutter":
            clamped_wing(build_parts(config))
            print(
                f"{args.check}: valid for flutter and beam ({config.wing.name}, "
                f"{config.structure.n_modes} modes, {config.aero.n_strips} strips)"
            )
            return 0
        envelope = check_run(config, str(args.check))  # what `run` checks, before any node
        assert envelope is not None
        print(
            f"{args.check}: valid ({config.wing.name} at {config.flight.speed_m_s:g} m/s); "
            f"the gust needs heave {envelope['heave_m']['max_abs']:.3g} m, "
            f"pitch {envelope['pitch_rad']['max_abs']:.3g} rad of stroke"
        )
    elif args.show is not None:
        config = load_any_config(Path(args.show) if args.show else None)
        print(shown_text(run_config_text(config)), end="")
    else:
        print(schema_markdown(), end="")
    return 0
