"""A custom control law (``[controller] kind = "custom"``) as a control law of the closed loop.

The user writes one follower's law as a function
``law(p, t, x, v, a, gap, v_ahead, pred, leader)`` (:mod:`platoonlab.controllers._custom`).
:func:`custom_law` wraps it into a control law of :mod:`platoonlab.model._laws`: a loop over
the followers that hands the function, for follower i,

- ``p``: the parameters by name (``p.kp``; a record of :func:`parameter_record`),
- ``t`` (s), and the own ``x, v, a`` as the follower's controller sees them (workspace rows
  2–4: now, or delayed or held under ``[delay] states = "all"``, as for the consensus law),
- ``gap`` = x_{i−1} − x_i − L_{i−1} and ``v_ahead`` = v_{i−1}: the radar's, now,
- ``pred``, ``leader``: the (x, v, a) received of vehicle i − 1 and of the leader
  (:func:`~platoonlab.model._classic.received_signal`: delayed by τ(t) or the held packet),
  zeros for a sender the law does not receive,

and turns its output into the jerk command: as it is (``output = "jerk"``), or a desired
acceleration through the lag, u = (a_des − a_i)/T_i
(:func:`~platoonlab.model._classic.classic_command`, as every classic law). The same lines run
as Python (the reference integrator) and compiled, as a part of their own
(:func:`platoonlab.simulation._parts.law_part`), which numba caches keyed on the function and
the digest of its source: an edited law is compiled again (seconds), nothing else is.

A law returning NaN is recorded in workspace row 1 (follower i's column: 1 + the first time
it did, s), a law raising an exception as −(1 + that time) with a NaN output (compiled code
cannot hand the exception on: numba would print it and go on with an undefined value), which
:func:`platoonlab.simulation._simulate` reports as an input error.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from numba.extending import overload, register_jitable

from platoonlab.model._classic import classic_command, received_signal

NAN_ROW = 1
"""Workspace row where a custom law's NaN outputs are recorded (1 + time, s; −(1 + time): it
raised an exception; 0: neither)."""
_PLACEHOLDER = ("none",)
_REGISTERED: set[int] = set()


_NO_PARAMETERS = np.zeros(1, dtype=np.dtype([(name, np.float64) for name in _PLACEHOLDER]))


def parameter_record(names: tuple[str, ...], values: Any) -> npt.NDArray[np.void]:
    """A custom law's parameters as a one-element structured array (field per name, float64);
    the built-in laws get one shared placeholder (field ``none``)."""
    if not names:
        return _NO_PARAMETERS
    out = np.zeros(1, dtype=np.dtype([(name, np.float64) for name in names]))
    for k, name in enumerate(names):
        out[name][0] = float(values[k])
    return out


def law_parameters(parts: Any) -> Any:
    """``p``, the parameters a custom law reads by name (``p.kp``), from
    ``parts.parameters``: as Python an ``np.record``, compiled a numba record."""
    return parts.parameters.view(np.recarray)[0]


@overload(law_parameters)
def _law_parameters_compiled(parts):  # type: ignore[no-untyped-def]
    def record(parts):  # type: ignore[no-untyped-def]
        return parts.parameters[0]

    return record


@register_jitable
def _received(links: Any, i: int, j: int, received: Any, by_link: bool
              ) -> tuple[float, float, float]:
    """(x m, v m/s, a m/s²) follower ``i`` has received of vehicle ``j``."""
    return (received_signal(links, i, j, 0, received, by_link),
            received_signal(links, i, j, 1, received, by_link),
            received_signal(links, i, j, 2, received, by_link))


def _registered(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function``, registered once with numba so that compiled code can call it."""
    if id(function) not in _REGISTERED:
        register_jitable(function)
        _REGISTERED.add(id(function))
    return function


@functools.cache
def custom_law(function: Callable[..., Any], output_jerk: bool, from_predecessor: bool,
               from_leader: bool, stamp: int, names: tuple[str, ...]) -> Callable[..., Any]:
    """The control law (:mod:`platoonlab.model._laws`) of the custom law ``function``.

    Parameters
    ----------
    function : callable
        ``law(p, t, x, v, a, gap, v_ahead, pred, leader)``.
    output_jerk : bool
        It returns the jerk command (m/s³); else a desired acceleration (m/s²).
    from_predecessor, from_leader : bool
        Whether it receives the predecessor's and the leader's (x, v, a).
    stamp : int
        The digest of its source (numba's cache of the compiled law is keyed on it).
    names : tuple of str
        Its parameters, in the order of ``law.gains`` (:func:`parameter_record`).
    """
    law_function = _registered(function)

    @register_jitable
    def custom_commands(parts: Any, t: float, left: bool, y: Any, ws: Any, sig: Any,
                        dy: Any) -> None:
        n = parts.n
        law = parts.law
        links = parts.links
        received = ws[5:8]
        p = law_parameters(parts)
        for i in range(1, n):
            gap = y[i - 1] - y[i] - law.lengths[i - 1]
            pred = (_received(links, i, i - 1, received, parts.sampled) if from_predecessor
                    else (0.0, 0.0, 0.0))
            lead = (_received(links, i, 0, received, parts.sampled) if from_leader
                    else (0.0, 0.0, 0.0))
            try:
                value = law_function(p, t, ws[2, i], ws[3, i], ws[4, i], gap, y[n + i - 1],
                                     pred, lead)
                mark = 1.0 + t
            except Exception:  # compiled code cannot hand it on: recorded, the run stops
                value = np.nan
                mark = -(1.0 + t)
            if value != value and ws[NAN_ROW, i] == 0.0 and stamp >= 0:
                ws[NAN_ROW, i] = mark
            sig[0, i] = value if output_jerk else classic_command(value, ws[0, i], law.lag[i])

    custom_commands.__name__ = custom_commands.__qualname__ = (
        f"custom_law_{getattr(function, '__name__', 'law')}")
    custom_commands.parameter_names = names  # type: ignore[attr-defined]
    return custom_commands


def law_of(spec: Any) -> Callable[..., Any]:
    """The control law of a :class:`~platoonlab.controllers.CustomLaw` specification."""
    return custom_law(spec.law.function(), spec.output == "jerk",
                      "predecessor" in spec.receives, "leader" in spec.receives,
                      spec.law.stamp, tuple(name for name, _v in spec.parameters))
