r"""The frequency response of a platoon per follower, and its export to python-control.

Every controller kind is written once as a law (:mod:`platoonlab.model`); its exact
linearisation is read off the model's own functions
(:func:`~platoonlab.stability._linearised.linear_loop`), giving

.. math::

    \dot X = A_0 X + A_1(τ) X(t-τ) + B_0 w + B_1(τ) w(t-τ),\qquad e = C X + D w,

with X the followers' states (x_i, v_i, then the others of
:class:`~platoonlab.stability._classic_loop.ClassicLoop`), w the leader's (x_0, v_0, q_0…)
(deviations; m, m/s, …) and e the spacing errors (m).

* :func:`~platoonlab.stability._string_response.string_response`:
  |Γ_i(jω)| = |E_i(jω)/E_{i−1}(jω)| for every follower i = 2..n at the scenario's delay (its
  maximum for a time-varying one, held constant), with the peak
  (:func:`~platoonlab.stability.string_peak`) — what ``platoonlab certify --plot`` draws.
* :func:`control_models`: the closed loop as a ``control.StateSpace`` (inputs w, outputs e),
  the delay e^{−sτ} replaced on every delayed channel by its Padé approximant of the order
  asked (``control.pade``); and, where the seed's law has one closed-form string transfer
  function (uniform predecessor or predecessor-leader following, ``stability/_string.py``),
  Γ(s) as a ``control.TransferFunction`` with the same Padé approximant.

python-control (``control``) is imported only here, when an export is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError
from platoonlab.stability._classic_loop import ClassicLoop
from platoonlab.stability._linearised import linear_loop

FloatArray = npt.NDArray[np.float64]

__all__ = ["ControlModels", "control_models"]

PADE_ORDER = 3
"""Default order of the Padé approximant of e^{−sτ} in :func:`control_models`."""


def _scenario_delay(scenario: Any) -> float:
    from platoonlab.stability._scenario_delay import delay_bounds

    return float(delay_bounds(scenario)[0])


@dataclass(frozen=True)
class ControlModels:
    """The platoon as python-control objects (:func:`control_models`).

    Attributes
    ----------
    closed_loop : control.StateSpace
        Inputs the leader's deviations (``x0`` m, ``v0`` m/s, ``a0`` m/s² [, ``u0`` m/s²,
        Ploeg's commanded acceleration]), outputs the spacing errors ``e1`` … ``en`` (m);
        the delay τ on every delayed channel replaced by its Padé approximant.
    string : control.TransferFunction or None
        Γ(s) = E_i(s)/E_{i−1}(s) (the same for every follower i >= 2) where the law has one
        closed form (the consensus law on a uniform predecessor or predecessor-leader
        graph), with the same Padé approximant; ``None`` otherwise (``note`` says why).
    tau : float
        The delay, s.
    pade_order : int
        Order of the Padé approximant (0: no delay, τ = 0).
    note : str
    """

    closed_loop: Any
    string: Any
    tau: float
    pade_order: int
    note: str = ""


def _pade_ss(tau: float, order: int, k: int) -> tuple[FloatArray, ...]:
    """(A, B, C, D) of ``k`` parallel Padé approximants of e^{−sτ} (one per channel)."""
    import control

    num, den = control.pade(tau, order)
    sys = control.tf2ss(control.tf(num, den))
    a, b, c, d = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C,
                                                                        sys.D))
    eye = np.eye(k)
    return np.kron(eye, a), np.kron(eye, b), np.kron(eye, c), np.kron(eye, d)


def _delayed_ss(loop: ClassicLoop, tau: float, order: int) -> Any:
    """The closed loop with every delayed channel through a Padé approximant."""
    import control

    A1, B1 = loop.delayed(tau)
    names_w = ["x0", "v0", *(f"q0_{k}" for k in range(1, loop.B0.shape[1] - 1))]
    outputs = [f"e{i}" for i in range(1, loop.n + 1)]
    if tau == 0.0:
        return control.ss(loop.A0 + A1, loop.B0 + B1, loop.C, loop.D, inputs=names_w,
                          outputs=outputs)
    sx = np.flatnonzero(np.any(A1 != 0.0, axis=0))  # states read delayed
    sw = np.flatnonzero(np.any(B1 != 0.0, axis=0))  # leader's signals read delayed
    nx, nw = loop.A0.shape[0], loop.B0.shape[1]
    Sx = np.eye(nx)[sx]
    Sw = np.eye(nw)[sw]
    ax, bx, cx, dx = _pade_ss(tau, order, sx.size)
    aw, bw, cw, dw = _pade_ss(tau, order, sw.size)
    A1d, B1d = A1[:, sx], B1[:, sw]
    n1, n2 = ax.shape[0], aw.shape[0]
    A = np.block([[loop.A0 + A1d @ dx @ Sx, A1d @ cx, B1d @ cw],
                  [bx @ Sx, ax, np.zeros((n1, n2))],
                  [np.zeros((n2, nx)), np.zeros((n2, n1)), aw]])
    B = np.vstack([loop.B0 + B1d @ dw @ Sw, np.zeros((n1, nw)), bw @ Sw])
    C = np.hstack([loop.C, np.zeros((loop.n, n1 + n2))])
    return control.ss(A, B, C, loop.D, inputs=names_w, outputs=outputs)


def _string_tf(scenario: Any, tau: float, order: int) -> tuple[Any, str]:
    """Γ(s) of the consensus law in closed form (``stability/_string.py``), or why none."""
    import control

    from platoonlab.stability._scenario_model import scenario_gains
    from platoonlab.stability._string import _uniform

    if scenario.controller.kind != "consensus":
        return None, (f"{scenario.controller.kind}: Γ(s) has no closed form here; the ratio "
                      "of two outputs of closed_loop gives it")
    top = scenario.build_topology()
    if top.kind not in ("predecessor", "predecessor-leader"):
        return None, (f"topology {top.kind!r}: no single rational Γ(s) (it is defined for "
                      "uniform predecessor and predecessor-leader following)")
    wp = _uniform(top)
    if wp is None:
        return None, "non-uniform weights: no single string transfer function"
    if scenario.spacing_headway > 0:
        return None, "time-headway spacing: Γ(s) is given for constant spacing"
    w, p = wp
    kx, kv, ka = scenario_gains(scenario)
    s = control.tf("s")
    q = ka * s**2 + kv * s + kx
    delay = control.tf(*control.pade(tau, order)) if tau > 0 else control.tf(1, 1)
    k = w + p if top.kind == "predecessor-leader" else w
    if scenario.delay.states == "all":  # Γ = w q P / (s³ + k q P)
        gamma = control.feedback(k * q * delay / s**3, 1) * (w / k)
    else:  # Γ = P · w q / (s³ + k q)
        gamma = delay * control.feedback(k * q / s**3, 1) * (w / k)
    return control.minreal(gamma, verbose=False), ""


def control_models(scenario: Any, pade_order: int = PADE_ORDER,
                   tau: float | None = None) -> ControlModels:
    """The scenario's platoon for python-control (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    pade_order : int
        Order N >= 1 of the Padé approximant of e^{−sτ}: accurate for ωτ well below N (the
        approximant has unit gain at every ω; its phase error grows as (ωτ)^{2N+1}).
    tau : float, optional
        Constant delay, s (default the scenario's: its maximum for a time-varying delay).

    Returns
    -------
    ControlModels

    Raises
    ------
    PlatoonlabInputError
        If ``pade_order`` < 1.
    """
    if int(pade_order) != pade_order or pade_order < 1:
        raise PlatoonlabInputError(f"pade_order must be an integer >= 1, got {pade_order!r}")
    tau = _scenario_delay(scenario) if tau is None else float(tau)
    loop = linear_loop(scenario)
    order = int(pade_order)
    string, note = _string_tf(scenario, tau, order)
    return ControlModels(_delayed_ss(loop, tau, order), string, tau, order if tau > 0 else 0,
                         note)


_SCENARIO = "_certified_scenario"
"""Where a certificate keeps the scenario it certified (:func:`remember_scenario`)."""


def remember_scenario(certificate: Any, scenario: Any) -> Any:
    """Keep ``scenario`` with ``certificate`` (not a field: ``to_dict`` and equality are
    unchanged), so that ``certificate.to_control()`` needs no argument. Returns it."""
    vars(certificate)[_SCENARIO] = scenario
    return certificate


def certificate_models(certificate: Any, scenario: Any = None,
                       pade_order: int = PADE_ORDER) -> ControlModels:
    """:func:`control_models` of the scenario ``certificate`` was computed for (or of
    ``scenario``), at the certificate's delay ``tau``."""
    sc = scenario if scenario is not None else vars(certificate).get(_SCENARIO)
    if sc is None:
        raise PlatoonlabInputError("to_control: this certificate does not know its scenario "
                                   "(it was not made by certify); pass scenario=")
    return control_models(sc, pade_order, tau=float(certificate.tau))
