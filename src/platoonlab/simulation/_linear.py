"""The exactly linearised closed loop: which problems qualify, and running them through the
batched kernel of :mod:`platoonlab.simulation._batch_kernel`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.simulation._metrics import divergence_thresholds, finalize
from platoonlab.simulation._problem import MAX_STEPS, Problem
from platoonlab.simulation._result import SimulationResult, SolverStats
from platoonlab.vehicles._model import _resistance, throttle_for_jerk

FloatArray = npt.NDArray[np.float64]

LINEAR_METHOD = "dopri5-linear"
"""``SolverStats.method`` of a run of the batched linear kernel."""
NONLINEAR_METHOD = "dopri5-nonlinear"
"""``SolverStats.method`` of a run of the general (nonlinear) kernel."""

_MODEL_FIELDS = ("mass", "aero", "mech", "sing", "wind", "mu_sp", "mu_val", "mu_len")


def linear_reason(problem: Problem) -> str | None:
    """Why ``problem`` is outside the exactly linearised class the batch kernel integrates
    (None if it is inside).

    Inside: the consensus controller with a continuous delay (any form, either delayed-state
    mode), any topology schedule and link failures, either spacing policy, the leader on its
    jerk table or its speed-tracking law, the feedback linearisation built from the true
    parameters (so ȧ = u exactly, eq. 10), ideal actuators and the built-in initial history.
    Outside (the nonlinear kernel is needed): actuator limits or lag, sampled communication,
    a linearisation from other parameters, a user-supplied history.
    """
    sc = problem.scenario
    kp = problem.kernel
    if sc.controller.kind != "consensus":
        return f"controller {sc.controller.kind!r}"
    if kp.sampled:
        return "sampled communication"
    if sc.actuator.active:
        return "actuator limits or lag"
    if kp.hist_kind == 2:
        return "user-supplied history"
    for name in _MODEL_FIELDS:
        if not np.array_equal(getattr(kp, name), getattr(kp, "n" + name)):
            return "feedback linearisation from parameters other than the true ones"
    return None


def _padded(rows: Sequence[npt.ArrayLike], dtype: type = float) -> npt.NDArray[Any]:
    """Stack arrays of equal rank (≥ 1) and varying shape along a new batch axis, zero-padded."""
    arrays: list[npt.NDArray[Any]] = [np.asarray(r, dtype=dtype) for r in rows]
    shape = tuple(int(m) for m in np.max([a.shape for a in arrays], axis=0))
    out: npt.NDArray[Any] = np.zeros((len(arrays), *shape), dtype=dtype)
    for b, a in enumerate(arrays):
        index: tuple[int | slice, ...] = (b, *(slice(0, m) for m in a.shape))
        out[index] = a
    return out


def _linear_state(problem: Problem) -> FloatArray:
    """Initial (x, v, a) from the problem's (x, v, ξ): a = ξ − r(v) (eq. 8)."""
    n = problem.n_vehicles
    y0 = problem.y0[:3 * n].copy()
    for j, p in enumerate(problem.vehicles):
        y0[2 * n + j] -= float(_resistance(p, y0[n + j]))
    return y0


def _pack(problems: Sequence[Problem], t_outs: Sequence[FloatArray]
          ) -> dict[str, npt.NDArray[Any]]:
    """The lane arrays of :func:`~platoonlab.simulation._batch_kernel.integrate_batch`."""
    kps = [p.kernel for p in problems]
    solver = [p.scenario.solver for p in problems]
    return {
        "n": np.array([k.n for k in kps], dtype=np.int64),
        "y0": _padded([_linear_state(p) for p in problems]),
        "flags": np.array([[k.hist_kind == 1, k.self_delayed] for k in kps], dtype=np.int64),
        "offset": _padded([k.offset for k in kps]),
        "headway": np.array([k.headway for k in kps], dtype=float),
        "gains": _padded([np.stack([k.kx, k.kv, k.ka]) for k in kps]),
        "nnz": np.array([k.indices.size for k in kps], dtype=np.int64),
        "indptr": _padded([k.indptr for k in kps], np.int64),
        "indices": _padded([k.indices for k in kps], np.int64),
        "weights": _padded([k.weights for k in kps]),
        "n_seg": np.array([k.seg_starts.size for k in kps], dtype=np.int64),
        "seg_starts": _padded([k.seg_starts for k in kps]),
        "n_jerk": np.array([k.ljt.size for k in kps], dtype=np.int64),
        "ljt": _padded([np.append(k.ljt, 0.0) for k in kps]),
        "ljv": _padded([np.append(k.ljv, 0.0) for k in kps]),
        "n_ref": np.array([k.ref_t.size for k in kps], dtype=np.int64),
        "ref_t": _padded([k.ref_t for k in kps]),
        "ref_v": _padded([k.ref_v for k in kps]),
        "ref_par": np.array([[k.ref_amp, k.ref_omega, k.ref_start, k.ref_kv, k.ref_ka,
                              float(k.tracking)] for k in kps], dtype=float),
        "dkind": np.array([k.dkind for k in kps], dtype=np.int64),
        "dpar": _padded([k.dpar for k in kps]),
        "n_table": np.array([k.dtimes.size for k in kps], dtype=np.int64),
        "dtimes": _padded([k.dtimes for k in kps]),
        "dvals": _padded([k.dvals for k in kps]),
        "tau_max": np.array([k.tau_max for k in kps], dtype=float),
        "t_end": np.array([p.scenario.duration for p in problems], dtype=float),
        "tols": np.array([[s.rtol, s.atol, s.initial_step, s.max_step] for s in solver]),
        "n_bp": np.array([p.breakpoints.size for p in problems], dtype=np.int64),
        "breakpoints": _padded([np.append(p.breakpoints, 0.0) for p in problems]),
        "n_out": np.array([t.size for t in t_outs], dtype=np.int64),
        "t_out": _padded(t_outs),
        "div": np.array([divergence_thresholds(p) for p in problems], dtype=float),
    }


def _linear_result(problem: Problem, t_out: FloatArray, Y: FloatArray, U: FloatArray,
                   info: FloatArray) -> SimulationResult:
    """Turn one lane's (x, v, a) samples back into the nonlinear model's (x, v, ξ) and the
    throttle α of eq. (10), and build the result as the nonlinear kernel's is built."""
    n = problem.n_vehicles
    filled, status, t_stop, n_steps, n_rej, n_iter = info
    filled = int(filled)
    Y = Y[:filled, :3 * n].copy()
    U = U[:filled, :n]
    speed, accel = Y[:, n:2 * n], Y[:, 2 * n:3 * n].copy()
    alpha = np.empty_like(U)
    for j in range(n):
        Y[:, 2 * n + j] += _resistance(problem.vehicles[j], speed[:, j])
        alpha[:, j] = throttle_for_jerk(problem.nominal[j], speed[:, j], accel[:, j], U[:, j])
    s = problem.scenario.solver
    stats = SolverStats(LINEAR_METHOD, int(n_steps), int(n_rej), int(n_iter),
                        int(problem.breakpoints.size), s.rtol, s.atol)
    return finalize(problem, t_out[:filled], Y, U, alpha, int(status), float(t_stop), stats)


BATCH_MEMORY = 256 * 2**20
"""Bytes of sample arrays one call of the batch kernel may allocate (lanes beyond it go to the
next call)."""


def _groups(lanes: list[int], problems: Sequence[Problem], t_outs: Sequence[FloatArray]
            ) -> list[list[int]]:
    """Lanes ordered by size (so that padding is small) and cut into calls whose padded sample
    arrays (Y with 3n and U with n columns, float64) stay within :data:`BATCH_MEMORY`."""
    groups: list[list[int]] = []
    n_max = out_max = 0
    for b in sorted(lanes, key=lambda b: (problems[b].n_vehicles, t_outs[b].size)):
        n, out = max(n_max, problems[b].n_vehicles), max(out_max, t_outs[b].size)
        if groups and 8 * 4 * n * out * (len(groups[-1]) + 1) <= BATCH_MEMORY:
            groups[-1].append(b)
            n_max, out_max = n, out
        else:
            groups.append([b])
            n_max, out_max = problems[b].n_vehicles, t_outs[b].size
    return groups


def _run_group(group: list[int], problems: Sequence[Problem], t_outs: Sequence[FloatArray]
               ) -> dict[int, SimulationResult]:
    """One call of the batch kernel for the lanes ``group``."""
    from platoonlab.simulation._batch_kernel import integrate_batch

    arrays = _pack([problems[b] for b in group], [t_outs[b] for b in group])
    n_max = int(arrays["n"].max())
    n_out = arrays["t_out"].shape[1]
    # rows past a lane's n_filled (a run stopped early) are never read
    Y = np.empty((len(group), n_out, 3 * n_max))
    U = np.empty((len(group), n_out, n_max))
    info = np.zeros((len(group), 6))
    integrate_batch(**arrays, max_steps=MAX_STEPS, Y=Y, U=U, info=info)
    return {b: _linear_result(problems[b], t_outs[b], Y[q], U[q], info[q])
            for q, b in enumerate(group)}


def run_linear(problems: Sequence[Problem], t_outs: Sequence[FloatArray]
               ) -> list[SimulationResult]:
    """Integrate problems of the exactly linearised class (:func:`linear_reason` is None) with
    the batched kernel; one result per problem, in order, sampled at ``t_outs``."""
    results: dict[int, SimulationResult] = {}
    for group in _groups(list(range(len(problems))), problems, t_outs):
        results.update(_run_group(group, problems, t_outs))
    return [results[b] for b in range(len(problems))]
