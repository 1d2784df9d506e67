"""``hybrid-tunnel model export``: save the numerical substructure as a model artifact."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from ros_nodes.cli.common import load_any_config
from sim_core import __version__
from sim_core.loop.substructure import SUBSTRUCTURE_KIND, load_substructure
from sim_core.model.assembly import build_parts, numerical_substructure
from sim_core.model.statespace import save_model
from sim_core.run_config import run_config_text

DESCRIPTION = """Build the numerical substructure (the rest of the aircraft, driven by the measured
root loads) of a config and save it as a model artifact (docs/model_artifact.md) that the model
node loads with its 'artifact' parameter; 'model show FILE' prints an artifact's metadata."""


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = sub.add_parser(
        "model", help="export or inspect model artifacts", description=DESCRIPTION
    )
    model_sub = parser.add_subparsers(dest="model_command", metavar="SUBCOMMAND", required=True)
    export = model_sub.add_parser("export", help="save the numerical substructure")
    export.add_argument("--config", type=Path, help="run or wing config (default: thesis case)")
    export.add_argument("--out", type=Path, required=True, help="artifact file (.npz)")
    export.set_defaults(handler=run_export)
    show = model_sub.add_parser("show", help="print an artifact's names and metadata")
    show.add_argument("file", type=Path)
    show.set_defaults(handler=run_show)


def run_export(args: argparse.Namespace) -> int:
    config = load_any_config(args.config)
    model = numerical_substructure(build_parts(config))
    model = dataclasses.replace(
        model, metadata={**model.metadata, "config": run_config_text(config)}
    )
    save_model(model, args.out, kind=SUBSTRUCTURE_KIND, version=__version__)
    print(f"wrote {args.out}: {model.n_states} states, inputs {', '.join(model.input_names)}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    model = load_substructure(args.file)
    meta = {k: v for k, v in model.metadata.items() if k != "config"}
    print(f"{args.file}: numerical substructure, {model.n_states} states")
    print(f"  inputs:  {', '.join(model.input_names)}")
    print(f"  outputs: {', '.join(model.output_names)}")
    for key, value in meta.items():
        print(f"  {key}: {value}")
    return 0
