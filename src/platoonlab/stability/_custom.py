"""Certificates of a custom law (``kind = "custom"``), as for the classic kinds.

The law's gains are probed from its Python function about the platoon's equilibrium
(:func:`~platoonlab.stability._custom_loop.custom_law_gains`: exact for an affine law, local
otherwise, and labelled so) and composed with the model's own vehicles, lag and mismatch
(:func:`~platoonlab.stability._linearised.linear_loop`); then every stage of
:func:`~platoonlab.stability.certify_classic` runs on that loop: the exact delay margin
w.r.t. the communication delay (``null`` with a note when the delay enters feed-forward
only), the string-stability peak at the scenario's delay, the LMI bound of a time-varying
delay, sampled or lossy links, switching modes and, for a law that names its
``headway_parameter``, the smallest string-stable headway (the parameter varied, and
``[spacing] headway`` with it when the two are equal).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

from platoonlab.stability._classic import ClassicCertificate, certify_classic
from platoonlab.stability._classic_loop import ClassicLoop
from platoonlab.stability._custom_loop import Linearisation, custom_law_gains
from platoonlab.stability._linearised import linear_loop, loop_model
from platoonlab.stability._progress import Budget

__all__ = ["CustomCertificate", "certify_custom", "custom_loop", "linearise_custom"]


@dataclass(frozen=True)
class CustomCertificate(ClassicCertificate):
    """A :class:`~platoonlab.stability.ClassicCertificate` of a custom law, with how its law
    was linearised.

    Attributes
    ----------
    law : str
        The law (``file.py:function`` as written in the scenario, resolved).
    linearisation : Linearisation or None
        Exact (affine law) or local; always set by :func:`certify_custom`.
    """

    law: str = ""
    linearisation: Linearisation | None = None
    states: str = "received"

    def to_dict(self) -> dict[str, Any]:
        """The classic certificate's keys plus ``law``, ``linearisation`` (``"exact"`` or
        ``"local"``), ``linearisation_note`` and ``equilibrium_speed`` (m/s)."""
        out = super().to_dict()
        lin = self.linearisation
        assert lin is not None
        out.update({"law": str(self.law), "linearisation": lin.kind,
                    "linearisation_note": lin.note, "equilibrium_speed": lin.speed,
                    "states": self.states})
        return out

    def summary_lines(self) -> list[str]:
        """The classic certificate's lines, the law and its linearisation first."""
        lin = self.linearisation
        assert lin is not None
        lines = super().summary_lines()
        if self.states == "all":
            lines[1] = lines[1].replace("only received signals are delayed",
                                        "received signals and the own states are delayed")
        return [lines[0] + f" ({self.law})",
                f"linearisation: {lin.kind} ({lin.note})", *lines[1:]]


def linearise_custom(scenario: Any) -> tuple[ClassicLoop, Linearisation]:
    """The linear closed loop of the scenario's custom law, and how exact it is.

    Parameters
    ----------
    scenario : Scenario
        With ``[controller] kind = "custom"``.

    Returns
    -------
    ClassicLoop
        As :func:`~platoonlab.stability._linearised.linear_loop` (the model's coordinates).
    Linearisation
    """
    return linear_loop(scenario), custom_law_gains(loop_model(scenario))[1]


def custom_loop(scenario: Any) -> ClassicLoop:
    """The linear closed loop of the scenario's custom law (:func:`linearise_custom`)."""
    return linear_loop(scenario)  # type: ignore[no-any-return]


def certify_custom(scenario: Any, solver: str = "CLARABEL", *,
                   stages: Sequence[str] | None = None, budget: Budget | None = None,
                   run: Any = None) -> CustomCertificate:
    """Certificates of a scenario whose followers run a custom law (its own states delayed
    too under ``[delay] states = "all"``, as the simulator feeds them).

    Parameters
    ----------
    scenario : Scenario
        ``[controller] kind = "custom"``.
    solver, stages, budget, run
        As for :func:`~platoonlab.stability.certify_classic`.

    Returns
    -------
    CustomCertificate
        Its ``to_dict()`` has the classic certificate's keys (``exact_margin``: ``null`` with
        ``margin_note`` when the delay enters feed-forward only) and the linearisation's.
    """
    lin = custom_law_gains(loop_model(scenario))[1]
    base = certify_classic(scenario, solver, stages=stages, budget=budget, run=run)
    notes = list(base.notes)
    if not lin.exact:
        notes.append("the law is nonlinear or depends on time: the margin and the string peak "
                     "are those of its linearisation at the equilibrium, at t = 0 (a local "
                     "result)")
    values = {f.name: getattr(base, f.name) for f in fields(ClassicCertificate)}
    values["notes"] = tuple(notes)
    from platoonlab.stability._interchange import remember_scenario

    cert = CustomCertificate(**values, law=str(scenario.controller.law), linearisation=lin,
                             states=scenario.delay.states)
    return remember_scenario(cert, scenario)  # type: ignore[no-any-return]
