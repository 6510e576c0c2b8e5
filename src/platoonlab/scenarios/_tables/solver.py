"""``[solver]``: integration settings."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from platoonlab.errors import ScenarioError
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

SOLVER_METHODS = ("dopri5", "dopri5-nonlinear", "reference")
"""Values of ``solver.method``."""


@dataclass(frozen=True)
class SolverSpec:
    """Integration settings.

    ``rtol``/``atol``: tolerances of the error control (positions weighed relative to the
    leader, in m); ``max_step`` s; ``output_step`` s between stored samples; ``method``
    ``"dopri5"`` (compiled, default: the linear closed loop's kernel when the feedback
    linearisation is exact, otherwise the nonlinear model's), ``"dopri5-nonlinear"`` (the
    nonlinear model's kernel always) or ``"reference"`` (slow readable RK4, fixed step
    ``reference_step`` s).
    """

    method: str = "dopri5"
    rtol: float = 1e-9
    atol: float = 1e-9
    max_step: float = 0.5
    initial_step: float = 1e-3
    output_step: float = 0.01
    reference_step: float = 1e-3


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[solver]``: every step > 0, ``rtol`` in (0, 1), ``output_step`` <= duration."""
    d = SolverSpec()
    method = r.string("method", d.method, choices=SOLVER_METHODS)
    rtol = r.number("rtol", d.rtol, positive=True, below=1.0)
    steps = {key: r.number(key, getattr(d, key), positive=True)
             for key in ("atol", "max_step", "initial_step", "output_step", "reference_step")}
    solver = SolverSpec(method=method, rtol=rtol, **steps)
    if solver.output_step > ctx.duration:
        raise r.error("output_step", _output_step_reason(ctx.duration))
    return {"solver": solver}


def _output_step_reason(duration: float) -> str:
    return f"must be <= duration ({duration} s)"


def check_output_step(s: Scenario, output_step: float, key: str) -> None:
    """Refuse a sample spacing longer than the run, as ``[solver]`` refuses its own
    ``output_step`` (for a sweep's ``options.output_step``, at each point's duration).

    Raises
    ------
    ScenarioError
        Naming ``s.source`` and ``key``.
    """
    if output_step > s.duration:
        raise ScenarioError(s.source, key, _output_step_reason(s.duration))


def write(s: Scenario) -> dict[str, Any]:
    """``[solver]`` with every key."""
    return asdict(s.solver)
