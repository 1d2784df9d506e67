"""Where a study's independent runs go: this process, every core of this machine, or a lab's own
Dask cluster (``--workers``, ``--scheduler``; docs/studies.md).

A study (``simulate margin``) is a list of independent, deterministic tasks
(:data:`sim_core.studies.margin_map.Mapper`): with one worker they run here, one after the other;
otherwise a ``dask.distributed`` cluster runs them, an embedded local one (one single-threaded
worker process per core, its scheduler on loopback, no dashboard) or the one at ``--scheduler``.
The results come back in the tasks' order, so a study's output does not depend on how many
workers computed it.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from sim_core.errors import ConfigError

Mapper = Callable[[Callable[[Any], Any], Sequence[Any]], Iterable[Any]]


def add_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="study: worker processes of the embedded Dask cluster (default: one per core; "
        "1: this process alone)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="study: the Dask scheduler of a cluster to run on (e.g. tcp://10.0.0.5:8786) "
        "instead of an embedded one",
    )


def _workers(args: argparse.Namespace) -> int:
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ConfigError(f"--workers {workers}: expected at least 1")
    return workers


@contextlib.contextmanager
def study_mapper(args: argparse.Namespace) -> Iterator[tuple[Mapper, str]]:
    """The mapper of ``--workers`` / ``--scheduler`` and a line saying where the tasks run."""
    workers = _workers(args)
    if args.scheduler is None and workers == 1:
        yield map, "study: 1 worker (this process)"
        return
    from dask.distributed import Client, LocalCluster

    cluster = None
    if args.scheduler is not None:
        try:
            client = Client(args.scheduler, timeout=10)
        except OSError as exc:
            raise ConfigError(f"--scheduler {args.scheduler}: cannot connect: {exc}") from None
        where = f"study: the Dask cluster at {args.scheduler}"
    else:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        where = f"study: {workers} workers (an embedded Dask cluster on this machine)"

    def mapper(function: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        data = client.scatter(list(items))  # the tasks' inputs as data, not in the graph
        futures = client.map(function, data, pure=False)
        for future in futures:  # in the items' order, whatever order they finish in
            yield future.result()

    try:
        yield mapper, where
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
