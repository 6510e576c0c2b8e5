"""The followers' control laws as the closed loop calls them.

A *control law* here is a function ``law(parts, t, left, y, ws, sig, dy)`` that writes every
follower's command ``sig[0, i]`` (the jerk u_i, m/s³; vehicle 0 is the leader, whose command
is already in ``sig[0, 0]``) from

- ``parts``: what it reads of the platoon (:class:`~platoonlab.model.LawParts`),
- ``t`` (s) and ``left`` (left limits at a switch),
- ``y``: the current state (the radar's gaps and the own speeds are measured now),
- ``ws``: the workspace gathered by the closed loop (row 0 every vehicle's acceleration now,
  rows 2–4 the own (x, v, a) the controllers use, rows 5–7 what was received),

and, for a law with controller states, their rates into ``dy``. Each built-in law is written
once, in :mod:`platoonlab.model._consensus` (the seed's eq. 13) and
:mod:`platoonlab.model._classic`; :data:`LAWS` names them by kind code. A custom law
(``kind = "custom"``) is a law function made from the user's function
(:func:`platoonlab.model._custom.custom_law`), passed as ``law``. After the law, the fallback
(:mod:`platoonlab.model._fallback`) replaces the command of any follower whose packets are
missing.

The readable path calls a law as Python (:func:`follower_commands`); compiled, every law is
a part of its own (:mod:`platoonlab.simulation._parts`), compiled once and called through
its address, so that a model's right-hand side does not carry every law.
"""

from __future__ import annotations

from typing import Any

from numba.extending import overload

from platoonlab._abi import call_rhs
from platoonlab.model._classic import (
    KIND_ACC,
    KIND_CONSENSUS,
    KIND_FLATBED,
    KIND_PATH_CACC,
    KIND_PLEXE_CONSENSUS,
    KIND_PLOEG,
    acc_law,
    flatbed_law,
    path_cacc_law,
    plexe_consensus_law,
    ploeg_law,
)
from platoonlab.model._consensus import consensus_law
from platoonlab.model._custom import parameter_record
from platoonlab.model._fallback import fallback_commands
from platoonlab.model._records import LawParts

LAWS = {KIND_CONSENSUS: consensus_law, KIND_ACC: acc_law, KIND_PATH_CACC: path_cacc_law,
        KIND_PLOEG: ploeg_law, KIND_PLEXE_CONSENSUS: plexe_consensus_law,
        KIND_FLATBED: flatbed_law}
"""Kind code (:data:`~platoonlab.model.KIND_CODES`) → the built-in control law."""


def chosen_law(P: Any, law: Any = None) -> Any:
    """The law function model ``P`` runs: ``law``, or the built-in law of ``P.law.kind``."""
    if law is not None:
        return law
    if P.law.kind not in LAWS:
        raise ValueError("a custom law (kind = \"custom\") must be passed as law=")
    return LAWS[P.law.kind]


def law_parts(P: Any, law: Any = None) -> LawParts:
    """What the control law ``law`` (default: the built-in one) of model ``P`` reads of it
    (:class:`LawParts`; a custom law's parameters by the names it carries)."""
    names = getattr(law, "parameter_names", ())
    return LawParts(P.n, P.law, P.links, P.delay, P.packets.sampled,
                    parameter_record(names, P.law.gains))


def follower_commands(P: Any, law: Any, t: float, left: bool, y: Any, ws: Any, sig: Any,
                      dy: Any) -> None:
    """Every follower's command ``sig[0, 1:]`` (m/s³) of model ``P`` from the gathered signals
    ``ws``, by its control law ``law`` and then the fallback: as Python, a law function
    (module docstring), or None for the built-in law of ``P.law.kind``; compiled, the law
    part's (address, context address) (:mod:`platoonlab.simulation._parts`)."""
    run = chosen_law(P, law)
    run(law_parts(P, run), t, left, y, ws, sig, dy)
    fallback_commands(P.n, P.law, t, left, y, ws, sig)


@overload(follower_commands, inline="always")
def _follower_commands_compiled(P, law, t, left, y, ws, sig, dy):  # type: ignore[no-untyped-def]
    def through_address(P, law, t, left, y, ws, sig, dy):  # type: ignore[no-untyped-def]
        call_rhs(law[0], law[1], t, left, y, y, dy)
        fallback_commands(P.n, P.law, t, left, y, ws, sig)

    return through_address
