r"""Named linear state-space models, zero-order-hold discretisation and an allocation-free step.

A :class:`StateSpace` holds :math:`\dot x = A x + B u,\ y = C x + D u` (continuous, ``period_s``
None) or :math:`x_{k+1} = A x_k + B u_k,\ y_k = C x_k + D u_k` (discrete, period T), with a name for
every input, output and state and free-form metadata. :func:`discretize` is exact for inputs held
constant over each period (ZOH, via the matrix exponential of the augmented matrix
:math:`\begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix} T`). :class:`DiscreteStepper` is the
per-tick kernel used both by real-time nodes and by offline simulation: its ``step`` writes into
preallocated arrays and allocates nothing.

Model artifacts are saved as a NumPy ``.npz`` archive without pickles
(see ``docs/model_artifact.md``):
arrays ``a``, ``b``, ``c``, ``d`` and ``meta``, a JSON string with the names, period, kind, the
source config and the software version.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from sim_core.errors import DataError, ModelError

FloatArray = NDArray[np.float64]
ARTIFACT_FORMAT = "hybrid-tunnel-statespace"
ARTIFACT_VERSION = 1


@dataclass(frozen=True)
class StateSpace:
    """A named linear time-invariant model (continuous if ``period_s`` is None)."""

    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]
    period_s: float | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, m, p = len(self.state_names), len(self.input_names), len(self.output_names)
        for name, matrix, shape in (
            ("A", self.a, (n, n)),
            ("B", self.b, (n, m)),
            ("C", self.c, (p, n)),
            ("D", self.d, (p, m)),
        ):
            if np.shape(matrix) != shape:
                raise ModelError(
                    f"state space {name} has shape {np.shape(matrix)}; expected {shape} "
                    f"for {n} states, {m} inputs, {p} outputs"
                )
        for label, names in (
            ("input", self.input_names),
            ("output", self.output_names),
            ("state", self.state_names),
        ):
            if len(set(names)) != len(names):
                raise ModelError(f"duplicate {label} names in {names}")

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def input_index(self, names: Sequence[str]) -> list[int]:
        return [_index(self.input_names, n, "input") for n in names]

    def output_index(self, names: Sequence[str]) -> list[int]:
        return [_index(self.output_names, n, "output") for n in names]

    def select(
        self, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None
    ) -> StateSpace:
        """The same model restricted to some inputs and outputs (others dropped)."""
        i = self.input_index(inputs) if inputs is not None else list(range(len(self.input_names)))
        o = (
            self.output_index(outputs)
            if outputs is not None
            else list(range(len(self.output_names)))
        )
        return StateSpace(
            self.a,
            self.b[:, i],
            self.c[o, :],
            self.d[np.ix_(o, i)],
            tuple(self.input_names[k] for k in i),
            tuple(self.output_names[k] for k in o),
            self.state_names,
            self.period_s,
            self.metadata,
        )

    def eigenvalues(self) -> NDArray[np.complex128]:
        return np.asarray(np.linalg.eigvals(self.a), dtype=complex)


def _index(names: Sequence[str], name: str, label: str) -> int:
    try:
        return list(names).index(name)
    except ValueError:
        raise ModelError(f"no {label} named {name!r}; have {', '.join(names)}") from None


def zoh_matrices(a: FloatArray, b: FloatArray, period_s: float) -> tuple[FloatArray, FloatArray]:
    r"""Zero-order-hold :math:`\Phi = e^{AT}`, :math:`\Gamma = \int_0^T e^{As} ds\, B`, both from
    one matrix exponential of :math:`[[A, B], [0, 0]] T` (Van Loan; what
    ``scipy.signal.cont2discrete`` does for ``"zoh"``, without importing ``scipy.signal``, which
    costs every node process about a second at start-up)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a * period_s
    block[:n, n:] = b * period_s
    expm = scipy.linalg.expm(block)
    return np.array(expm[:n, :n]), np.array(expm[:n, n:])


def discretize(model: StateSpace, period_s: float, method: str = "zoh") -> StateSpace:
    r"""Discretise at ``period_s``: ``"zoh"`` holds each input over the period (exact for
    piecewise-constant inputs); ``"foh"`` interpolates inputs linearly between samples (exact for
    piecewise-linear inputs; Franklin, Powell and Workman, *Digital Control*, sec. 6.3.2), in the
    state :math:`\xi_k = x_k - \Gamma_1 u_k` so that the model keeps the form
    :math:`\xi_{k+1} = \Phi\xi_k + (\Gamma_0 + \Phi\Gamma_1 - \Gamma_1) u_k`,
    :math:`y_k = C\xi_k + (D + C\Gamma_1) u_k`, with
    :math:`\Gamma_0 = \int_0^T e^{As} ds\, B` and :math:`\Gamma_1 = \frac1T \int_0^T e^{As}
    (T - s)\, ds\, B`.
    """
    if model.period_s is not None:
        raise ModelError(f"model is already discrete (period {model.period_s} s)")
    if not (np.isfinite(period_s) and period_s > 0):
        raise ModelError(f"period_s = {period_s!r}: expected a finite number > 0 (s)")
    if method not in ("zoh", "foh"):
        raise ModelError(f"method = {method!r}: expected 'zoh' or 'foh'")
    n, m = model.b.shape
    t = float(period_s)
    if method == "zoh":
        a_d, b_d = zoh_matrices(model.a, model.b, t)
        c_d, d_d = model.c.copy(), model.d.copy()
    else:
        block = np.zeros((n + 2 * m, n + 2 * m))
        block[:n, :n] = model.a * t
        block[:n, n : n + m] = model.b * t
        block[n : n + m, n + m :] = np.eye(m)
        expm = scipy.linalg.expm(block)
        phi, gamma0, gamma1 = expm[:n, :n], expm[:n, n : n + m], expm[:n, n + m :]
        a_d = phi
        b_d = gamma0 + phi @ gamma1 - gamma1
        c_d = model.c.copy()
        d_d = model.d + model.c @ gamma1
    return StateSpace(
        a_d,
        b_d,
        c_d,
        d_d,
        model.input_names,
        model.output_names,
        model.state_names,
        t,
        {**model.metadata, "discretization": method},
    )


FLUSH_PERIOD = 64
"""Ticks between two flushes of tiny states (:func:`flush_tiny`)."""
FLUSH_BELOW = 1e-150
"""States smaller than this are zeroed: a state decaying by less than a factor 1e-2 per tick
(any mode slower than about 0.2 ms at 1 kHz) cannot get from there to the subnormal range (below
2.2e-308) within :data:`FLUSH_PERIOD` ticks, and no state means anything at that size (SI)."""


def flush_tiny(x: FloatArray, work_abs: FloatArray, work_mask: NDArray[np.bool_]) -> None:
    """Zero the entries of ``x`` below :data:`FLUSH_BELOW` in magnitude, in place (work arrays of
    ``x``'s shape). A mode left to decay (the gust's aerodynamic lags after the gust) otherwise
    reaches subnormal numbers, whose arithmetic is about a hundred times slower: a per-tick step
    of 30 us became 100-260 us after a gust."""
    np.abs(x, out=work_abs)
    np.less(work_abs, FLUSH_BELOW, out=work_mask)
    np.copyto(x, 0.0, where=work_mask)


class DiscreteStepper:
    """Per-tick kernel of a discrete model: ``y = C x + D u`` then ``x <- A x + B u``.

    ``step(u)`` writes the output into :attr:`output` and advances :attr:`state`; both arrays are
    preallocated and reused, so the call allocates nothing. It returns False (and leaves the state
    unchanged) if the new state is not finite, the status a node acts on. Every
    :data:`FLUSH_PERIOD` steps the tiny states are zeroed (:func:`flush_tiny`).
    """

    def __init__(self, model: StateSpace) -> None:
        if model.period_s is None:
            raise ModelError("DiscreteStepper needs a discrete model: discretize() it first")
        self.model = model
        self._a = np.ascontiguousarray(model.a)
        self._b = np.ascontiguousarray(model.b)
        self._c = np.ascontiguousarray(model.c)
        self._d = np.ascontiguousarray(model.d)
        self.state = np.zeros(model.n_states)
        self.output = np.zeros(len(model.output_names))
        self._next = np.zeros(model.n_states)
        self._work_x = np.zeros(model.n_states)
        self._work_y = np.zeros(len(model.output_names))
        self._tiny = np.zeros(model.n_states, dtype=bool)
        self._steps = 0

    def reset(self, state: ArrayLike | None = None) -> None:
        self.state[:] = 0.0 if state is None else np.asarray(state, dtype=float)
        self._steps = 0

    def step(self, u: FloatArray) -> bool:
        np.dot(self._c, self.state, out=self.output)
        np.dot(self._d, u, out=self._work_y)
        self.output += self._work_y
        np.dot(self._a, self.state, out=self._next)
        np.dot(self._b, u, out=self._work_x)
        self._next += self._work_x
        if not np.isfinite(self._next).all():
            return False
        self.state, self._next = self._next, self.state
        self._steps += 1
        if self._steps % FLUSH_PERIOD == 0:
            flush_tiny(self.state, self._work_x, self._tiny)
        return True


def simulate(model: StateSpace, inputs: ArrayLike, state0: ArrayLike | None = None) -> FloatArray:
    """Outputs (n_steps, n_outputs) of a discrete model driven by ``inputs`` (n_steps, n_inputs),
    by the same :class:`DiscreteStepper` the real-time nodes use."""
    u = _check_inputs(model, inputs)
    stepper = DiscreteStepper(model)
    stepper.reset(state0)
    return run_steps(stepper, u)


def run_steps(stepper: Any, inputs: FloatArray) -> FloatArray:
    """Outputs (n_steps, n_outputs) of ``stepper`` (a :class:`DiscreteStepper`, or one that
    steps like it: ``step(u) -> bool``, ``output``, ``model``) from its present state, driven by
    ``inputs`` (n_steps, its inputs); ``ModelError`` naming the step where it diverged."""
    out = np.empty((inputs.shape[0], len(stepper.model.output_names)))
    for k in range(inputs.shape[0]):
        if not stepper.step(inputs[k]):
            raise ModelError(f"state became non-finite at step {k}: the model diverged")
        out[k] = stepper.output
    return out


def _check_inputs(model: StateSpace, inputs: ArrayLike) -> FloatArray:
    u = np.asarray(inputs, dtype=float)
    if u.ndim != 2 or u.shape[1] != len(model.input_names):
        raise ModelError(
            f"inputs have shape {u.shape}; expected (n_steps, {len(model.input_names)})"
        )
    if model.period_s is None:
        raise ModelError("simulate() needs a discrete model: discretize() it first")
    return u


def simulate_lifted(model: StateSpace, inputs: ArrayLike, block: int = 64) -> FloatArray:
    r"""The same outputs as :func:`simulate` from rest, computed a block of L steps at a time.

    Over a block, :math:`Y = \mathcal{O} x_k + \mathcal{T} U` and
    :math:`x_{k+L} = A^L x_k + \mathcal{C} U` with the observability matrix
    :math:`\mathcal{O} = [C; CA; \dots; CA^{L-1}]`, the block-Toeplitz matrix of Markov
    parameters :math:`\mathcal{T}` and :math:`\mathcal{C} = [A^{L-1}B, \dots, B]`, so the work is
    a few matrix products per block instead of four small ones per step (exact up to rounding).
    """
    u = _check_inputs(model, inputs)
    a, b, c, d = model.a, model.b, model.c, model.d
    n, m = b.shape
    p = c.shape[0]
    steps = u.shape[0]
    length = max(1, min(block, steps))
    powers = [np.eye(n)]
    for _ in range(length):
        powers.append(a @ powers[-1])
    obs = np.vstack([c @ powers[i] for i in range(length)])  # (p L, n)
    markov = [d] + [c @ powers[i] @ b for i in range(length - 1)]  # h_0 = D, h_i = C A^(i-1) B
    toeplitz = np.zeros((p * length, m * length))
    for i in range(length):
        for j in range(i + 1):
            toeplitz[p * i : p * (i + 1), m * j : m * (j + 1)] = markov[i - j]
    ctrb = np.hstack([powers[length - 1 - j] @ b for j in range(length)])  # (n, m L)
    a_l = powers[length]
    out = np.empty((steps, p))
    x = np.zeros(n)
    for start in range(0, steps, length):
        stop = min(start + length, steps)
        k = stop - start
        u_block = u[start:stop].reshape(-1)
        if k == length:
            out[start:stop] = (obs @ x + toeplitz @ u_block).reshape(k, p)
            x = a_l @ x + ctrb @ u_block
        else:
            out[start:stop] = (obs[: p * k] @ x + toeplitz[: p * k, : m * k] @ u_block).reshape(
                k, p
            )
    if not np.isfinite(out).all():
        raise ModelError("outputs became non-finite: the model diverged")
    return out


def save_model(model: StateSpace, path: str | Path, *, kind: str, version: str) -> Path:
    """Write a model artifact (``.npz``, no pickles) with its names and metadata."""
    path = Path(path)
    meta = {
        "format": ARTIFACT_FORMAT,
        "format_version": ARTIFACT_VERSION,
        "kind": kind,
        "software_version": version,
        "period_s": model.period_s,
        "input_names": list(model.input_names),
        "output_names": list(model.output_names),
        "state_names": list(model.state_names),
        "metadata": dict(model.metadata),
    }
    with path.open("wb") as handle:
        np.savez(
            handle, a=model.a, b=model.b, c=model.c, d=model.d, meta=np.array(json.dumps(meta))
        )
    return path


def load_model(
    path: str | Path, *, kind: str | None = None, period_s: float | None = None
) -> StateSpace:
    """Read a model artifact, checking format, version, shapes and optionally kind and period."""
    path = Path(path)
    expected = "expected a .npz archive written by `hybrid-tunnel model export`"
    if path.is_file() and not zipfile.is_zipfile(path):
        # numpy would try it as a pickle and advise loading it unsafely: never
        raise DataError(f"{path}: not a model artifact (not a .npz archive); {expected}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {k: archive[k] for k in ("a", "b", "c", "d", "meta")}
    except FileNotFoundError:
        raise DataError(f"{path}: no such model artifact") from None
    except KeyError as exc:
        raise DataError(f"{path}: not a model artifact (no array {exc}); {expected}") from None
    except ValueError as exc:
        if "pickle" in str(exc):  # object arrays: refused, and never loaded unsafely
            raise DataError(f"{path}: holds object (pickled) arrays, refused; {expected}") from None
        raise DataError(f"{path}: not a readable model artifact ({exc})") from None
    except (OSError, zipfile.BadZipFile) as exc:
        raise DataError(f"{path}: not a readable model artifact ({exc})") from None
    try:
        meta = json.loads(str(arrays["meta"]))
    except json.JSONDecodeError:
        raise DataError(f"{path}: corrupt metadata") from None
    if meta.get("format") != ARTIFACT_FORMAT:
        raise DataError(f"{path}: format {meta.get('format')!r}; expected {ARTIFACT_FORMAT!r}")
    if meta.get("format_version") != ARTIFACT_VERSION:
        raise DataError(
            f"{path}: format version {meta.get('format_version')!r}; this software reads "
            f"version {ARTIFACT_VERSION}"
        )
    if kind is not None and meta.get("kind") != kind:
        raise DataError(f"{path}: model kind {meta.get('kind')!r}; expected {kind!r}")
    if period_s is not None and (
        meta.get("period_s") is None or abs(meta["period_s"] - period_s) > 1e-12 * period_s
    ):
        raise DataError(f"{path}: period {meta.get('period_s')!r} s; expected {period_s} s")
    try:
        return StateSpace(
            arrays["a"].astype(float),
            arrays["b"].astype(float),
            arrays["c"].astype(float),
            arrays["d"].astype(float),
            tuple(meta["input_names"]),
            tuple(meta["output_names"]),
            tuple(meta["state_names"]),
            meta["period_s"],
            {**meta["metadata"], "software_version": meta.get("software_version")},
        )
    except ModelError as exc:
        raise DataError(f"{path}: {exc}") from None


def connect(
    systems: Sequence[StateSpace],
    connections: Sequence[tuple[str, str]],
    inputs: Sequence[str],
    outputs: Sequence[str],
) -> StateSpace:
    r"""Interconnect continuous models by signal names, solving algebraic loops.

    ``connections`` are (input, output) pairs: that input of one system is driven by that output
    of another; names are ``"index.name"`` (index into ``systems``). ``inputs`` and ``outputs``
    name the external signals the same way. With all inputs U = P Y + Q u and outputs
    Y = C X + D U, the loop is closed as :math:`Y = (I - D P)^{-1} (C X + D Q u)`, then
    :math:`\dot X = A X + B (P Y + Q u)`.
    """
    if any(s.period_s is not None for s in systems):
        raise ModelError("connect() works on continuous models")
    in_names = [f"{i}.{n}" for i, s in enumerate(systems) for n in s.input_names]
    out_names = [f"{i}.{n}" for i, s in enumerate(systems) for n in s.output_names]
    states = [f"{i}.{n}" for i, s in enumerate(systems) for n in s.state_names]
    a = scipy.linalg.block_diag(*[s.a for s in systems])
    b = scipy.linalg.block_diag(*[s.b for s in systems])
    c = scipy.linalg.block_diag(*[s.c for s in systems])
    d = scipy.linalg.block_diag(*[s.d for s in systems])
    p = np.zeros((len(in_names), len(out_names)))
    q = np.zeros((len(in_names), len(inputs)))
    for target, source in connections:
        p[_index(in_names, target, "input"), _index(out_names, source, "output")] = 1.0
    for j, name in enumerate(inputs):
        q[_index(in_names, name, "input"), j] = 1.0
    loop = np.eye(len(out_names)) - d @ p
    try:
        solve = np.linalg.inv(loop)
    except np.linalg.LinAlgError:
        raise ModelError("connect(): the algebraic loop is singular") from None
    cy, dy = solve @ c, solve @ d @ q
    a_cl = a + b @ p @ cy
    b_cl = b @ (p @ dy + q)
    rows = [_index(out_names, name, "output") for name in outputs]
    return StateSpace(a_cl, b_cl, cy[rows], dy[rows], tuple(inputs), tuple(outputs), tuple(states))


def predictive_foh(
    model: StateSpace, period_s: float, extrapolation: ArrayLike = 1.0, horizon_steps: int = 1
) -> StateSpace:
    r"""Outputs ``horizon_steps`` periods ahead with extrapolated inputs: a causal predictor for
    loops that act h periods after they measure (one for the measure-then-act order of a tick,
    plus any known transport delay of the actuator).

    With the FOH model of :func:`discretize` (state :math:`\xi`, exact for piecewise-linear
    inputs), :math:`\xi_{k+h} = \Phi^h\xi_k + \sum_{j<h}\Phi^{h-1-j}B'\hat u_{k+j}` and
    :math:`y_{k+h} = C\xi_{k+h} + D'\hat u_{k+h}`, with the inputs extrapolated linearly from
    the last two samples, :math:`\hat u_{k+j} = u_k + j\alpha(u_k - u_{k-1})` (``extrapolation``
    :math:`\alpha` per output row: 1 linear, 0 held). The previous input joins the state:
    states :math:`(\xi, u_{k-1})`.
    """
    if horizon_steps < 1:
        raise ModelError(f"horizon_steps = {horizon_steps!r}: expected an integer >= 1")
    foh = discretize(model, period_s, method="foh")
    n, m = foh.b.shape
    p = foh.d.shape[0]
    alpha = np.broadcast_to(np.asarray(extrapolation, dtype=float), (p,))[:, None]
    h = horizon_steps
    powers = [np.eye(n)]
    for _ in range(h):
        powers.append(foh.a @ powers[-1])
    # xi_{k+h} = Phi^h xi + sum_j Phi^(h-1-j) B' (u + j alpha (u - u_prev))
    held = sum(powers[h - 1 - j] @ foh.b for j in range(h))
    ramp = sum(j * (powers[h - 1 - j] @ foh.b) for j in range(h))
    c_state = foh.c @ powers[h]
    c_prev = -alpha * (foh.c @ ramp) - alpha * h * foh.d
    d_now = foh.c @ held + alpha * (foh.c @ ramp) + (1.0 + alpha * h) * foh.d
    a = np.zeros((n + m, n + m))
    a[:n, :n] = foh.a
    b = np.vstack([foh.b, np.eye(m)])
    return StateSpace(
        a,
        b,
        np.hstack([c_state, c_prev]),
        d_now,
        foh.input_names,
        foh.output_names,
        (*foh.state_names, *(f"previous.{u}" for u in foh.input_names)),
        foh.period_s,
        {**foh.metadata, "outputs": f"{h} period(s) ahead, inputs extrapolated"},
    )
