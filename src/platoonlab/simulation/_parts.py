"""The compiled parts of a run, each compiled once and on its own.

A run of the compiled integrator needs three kinds of compiled code:

- the integrator loop (:mod:`platoonlab.simulation._integrator`), the same for every model;
- the model's parts, one pair per model type (the nonlinear vehicle model, the exactly
  linearised one): its right-hand side (:func:`platoonlab.model.closed_loop_rhs`) and its
  vehicle function (a vehicle's acceleration and what it transmits);
- the followers' control law (:mod:`platoonlab.model._laws`), one part per law.

They call each other through their addresses (:mod:`platoonlab._abi`): the loop calls the
model's parts, the model's right-hand side calls the law's. So each is compiled (or loaded
from numba's cache) once per machine and type, a new law compiles only itself, and an edit of
the vehicle model recompiles only the model's parts (:mod:`platoonlab._jit_cache`).
:func:`prepare_run` builds a run's parts and contexts.
"""

from __future__ import annotations

import functools
from collections import namedtuple
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import _dispatcher, njit, typeof, types

from platoonlab._abi import (
    CompiledContext,
    call_rhs,
    call_vehicle,
    pack_context,
    part_address,
    rhs_arguments,
    vector_view,
    vehicle_arguments,
)
from platoonlab._jit_cache import compile_notice, defer_blas_probe, defer_cffi_setup
from platoonlab.model import (
    WORKSPACE_ROWS,
    LinearPlatoon,
    closed_loop_rhs,
    law_parts,
    state_acceleration,
)
from platoonlab.model._classic import transmitted_acceleration
from platoonlab.model._laws import chosen_law

PART_OPTIONS: dict[str, Any] = {"cache": True, "_nrt": False, "error_model": "numpy"}
"""numba options of the parts: cached; no reference counting (they allocate nothing); NumPy's
error model (a float division by zero gives inf or nan, which the loop sees as a blow-up,
instead of an exception that a C call could not carry)."""

ModelContext = namedtuple("ModelContext", ["model", "held", "mode", "workspace", "signals",
                                           "law", "dim"])
ModelContext.__doc__ = """What a model's compiled parts read: the model record, the held
packets, the standstill modes, the workspace and signals of
:func:`~platoonlab.model.closed_loop_rhs`, the law part's (address, context address) and the
length of the state vector."""

LawContext = namedtuple("LawContext", ["parts", "workspace", "signals", "dim"])
LawContext.__doc__ = """What a law's compiled part reads: :class:`~platoonlab.model.LawParts`,
the workspace and signals it shares with the model, and the length of the state vector."""

MODEL_COMPILE_SECONDS = {LinearPlatoon: 7.0}
"""CPU seconds a cold compile of a model's parts takes (measured; others: the default)."""
DEFAULT_MODEL_COMPILE_SECONDS = 8.0
LAW_COMPILE_SECONDS = 3.0
"""CPU seconds a cold compile of a control law's part takes (measured)."""

_TYPES: dict[bytes, types.Type] = {}


def record_type(value: Any) -> types.Type:
    """numba's type of the record ``value``, typed once per process and layout (numba's
    argument fingerprint is the key: computing it costs far less than typing the record)."""
    key = _dispatcher.compute_fingerprint(value)
    found = _TYPES.get(key)
    if found is None:
        found = _TYPES[key] = typeof(value)
    return found


@njit(**PART_OPTIONS)
def model_rhs(context, t, left, y, z, dy):  # type: ignore[no-untyped-def]
    """A model's right-hand side (:func:`~platoonlab.model.closed_loop_rhs`) as a part: the
    model and its buffers from the :class:`ModelContext` ``context`` points to (the model is
    passed on as a pointer: :mod:`platoonlab._abi`)."""
    dim = context.dim
    closed_loop_rhs(context.model, t, left, vector_view(y, dim), vector_view(z, dim),
                    context.held, context.mode, context.workspace, vector_view(dy, dim),
                    context.signals, context.law)


@njit(**PART_OPTIONS)
def model_vehicle(context, j, y, out):  # type: ignore[no-untyped-def]
    """Vehicle ``j``'s acceleration (m/s²) in the state ``y``, and in ``out`` the (x, v, a) it
    transmits, of the model the :class:`ModelContext` ``context`` points to."""
    P = context.model
    state = vector_view(y, context.dim)
    sent = vector_view(out, 3)
    acc = state_acceleration(P, j, state)
    sent[0] = state[j]
    sent[1] = state[P.n + j]
    sent[2] = transmitted_acceleration(P.law, P.n, j, state, acc)
    return acc


def _model_parts(context_type: Any) -> tuple[int, int]:
    model_class = context_type.types[0].instance_class
    name = "the linearised model" if model_class is LinearPlatoon else "the vehicle model"
    seconds = MODEL_COMPILE_SECONDS.get(model_class, DEFAULT_MODEL_COMPILE_SECONDS)
    with compile_notice(name, seconds):
        return (part_address(model_rhs, types.none, rhs_arguments(context_type)),
                part_address(model_vehicle, types.float64,
                             vehicle_arguments(context_type)))


@functools.cache
def law_commands(law: Any) -> Any:
    """The compiled part of the control law ``law`` (a law function,
    :mod:`platoonlab.model._laws`): numba caches it keyed on ``law`` (by reference for a
    module-level function) and on the type of its :class:`LawContext`."""
    @njit(**PART_OPTIONS)
    def commands(context, t, left, y, z, dy):  # type: ignore[no-untyped-def]
        dim = context.dim
        law(context.parts, t, left, vector_view(y, dim), context.workspace, context.signals,
            vector_view(dy, dim))

    return commands


def _law_part(law: Any, context_type: types.Type) -> int:
    with compile_notice(f"the control law {law.__name__}", LAW_COMPILE_SECONDS):
        return part_address(law_commands(law), types.none, rhs_arguments(context_type))


_ADDRESSES: dict[Any, Any] = {}


def model_parts(context: Any) -> tuple[int, int]:
    """Addresses of the compiled right-hand side and vehicle function of the model whose
    :class:`ModelContext` is ``context`` (compiled, or loaded from numba's cache, once per
    process and record type; looked up by the record's fingerprint, not by hashing its numba
    type, which costs more than the run of a small platoon's Python)."""
    key = ("model", _dispatcher.compute_fingerprint(context))
    found = _ADDRESSES.get(key)
    if found is None:
        found = _ADDRESSES[key] = _model_parts(record_type(context))
    return found  # type: ignore[no-any-return]


def law_part(law: Any, context: Any) -> int:
    """Address of the compiled part of the control law ``law`` for the :class:`LawContext`
    ``context`` (as :func:`model_parts`)."""
    key = (law, _dispatcher.compute_fingerprint(context))
    found = _ADDRESSES.get(key)
    if found is None:
        found = _ADDRESSES[key] = _law_part(law, record_type(context))
    return found  # type: ignore[no-any-return]


@dataclass(frozen=True, eq=False)
class RunParts:
    """A run of the compiled integrator, ready to start: its state, and the compiled parts it
    calls with their contexts.

    Attributes
    ----------
    ops : ndarray of int64
        Addresses of the model's right-hand side, its vehicle function and their context
        (:data:`~platoonlab.simulation._integrator.OPS_RHS` and the others).
    run : platoonlab.simulation._integrator.Run
        The integrator's state before the first step.
    contexts : tuple of CompiledContext
        The packed contexts the addresses point to (kept alive with the run).
    """

    ops: npt.NDArray[np.int64]
    run: Any
    contexts: tuple[CompiledContext, ...]

    @property
    def signals(self) -> npt.NDArray[np.float64]:
        """The signals of the last evaluation: rows u (m/s³), α (N), saturation flags."""
        return self.run.scratch.signals  # type: ignore[no-any-return]

    def rhs(self, t: float, left: bool, y: npt.NDArray[np.float64],
            z: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The compiled right-hand side at ``t`` (s) for the state ``y`` and the delayed state
        ``z`` (the signals in :attr:`signals`); for callers outside the loop (the
        co-simulation, tests)."""
        dy = np.empty_like(y)
        _evaluate_rhs(self.ops, float(t), bool(left), y, z, dy)
        return dy

    def vehicle(self, j: int, y: npt.NDArray[np.float64]) -> tuple[float, npt.NDArray[np.float64]]:
        """Vehicle ``j``'s acceleration (m/s²) in state ``y`` and the (x, v, a) it
        transmits, from the compiled vehicle function."""
        sent = np.zeros(3)
        return float(_evaluate_vehicle(self.ops, int(j), y, sent)), sent


@njit(**PART_OPTIONS)
def _evaluate_rhs(ops, t, left, y, z, dy):  # type: ignore[no-untyped-def]
    call_rhs(ops[0], ops[2], t, left, y, z, dy)


@njit(**PART_OPTIONS)
def _evaluate_vehicle(ops, j, y, sent):  # type: ignore[no-untyped-def]
    return call_vehicle(ops[1], ops[2], j, y, sent)


def prepare_run(P: Any, t_out: npt.NDArray[np.float64], modes: Any,
                law: Any = None) -> RunParts:
    """The compiled parts and the initial :class:`~platoonlab.simulation._integrator.Run` of
    model ``P`` sampled at ``t_out`` (s), from the standstill ``modes``, with the control law
    ``law`` (default: the built-in law of ``P.law.kind``)."""
    # the loop's own module, imported here: the parts' compiled code does not depend on it
    # (numba's cache of the parts is stamped with the modules they import: _jit_cache)
    from platoonlab.simulation._integrator import new_run

    defer_blas_probe()  # before the process's first load of compiled code
    defer_cffi_setup()
    run = new_run(P, t_out, modes, WORKSPACE_ROWS, not isinstance(P, LinearPlatoon))
    workspace, signals = run.scratch.workspace, run.scratch.signals
    dim = int(run.y.size)
    run_law = chosen_law(P, law)
    law_context = pack_context(LawContext(law_parts(P, run_law), workspace, signals, dim))
    commands = law_part(run_law, law_context.value)
    model_context = pack_context(ModelContext(P, run.held, run.mode, workspace, signals,
                                              (commands, law_context.address), dim))
    rhs, vehicle = model_parts(model_context.value)
    ops = np.array([rhs, vehicle, model_context.address], dtype=np.int64)
    return RunParts(ops, run, (model_context, law_context))
