"""One BLAS thread while fitting.

The fit solves thousands of eigenproblems of a few hundred rows; there OpenBLAS threads only add
synchronisation and, on a shared machine, contention (measured here: 6 min instead of 1 min for
the three test fits at a load of 8 on 2 cores). :func:`single_blas_thread` uses ``threadpoolctl``
when it is installed, else calls the ``*_set_num_threads`` entry points of the OpenBLAS libraries
this process has loaded (numpy's and scipy's wheels each bundle one), found in /proc/self/maps;
anywhere else it does nothing. The previous thread counts are restored on exit.
"""

from __future__ import annotations

import contextlib
import ctypes
from collections.abc import Iterator
from pathlib import Path

_ENTRY_POINTS = (
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
)


def _loaded_openblas() -> list[tuple[object, object]]:
    """(get, set) function pairs of the OpenBLAS libraries loaded in this process."""
    try:
        maps = Path("/proc/self/maps").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    paths = sorted({line.split()[-1] for line in maps.splitlines() if "openblas" in line})
    pairs = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get_name, set_name in _ENTRY_POINTS:
            get, set_ = getattr(lib, get_name, None), getattr(lib, set_name, None)
            if get is not None and set_ is not None:
                get.restype = ctypes.c_int
                set_.argtypes = [ctypes.c_int]
                pairs.append((get, set_))
                break
    return pairs


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        pass
    else:
        with threadpool_limits(limits=1, user_api="blas"):
            yield
        return
    pairs = _loaded_openblas()
    previous = []
    for get, set_ in pairs:
        previous.append(int(get()))  # type: ignore[operator]
        set_(1)  # type: ignore[operator]
    try:
        yield
    finally:
        for (_, set_), count in zip(pairs, previous, strict=True):
            set_(count)  # type: ignore[operator]
