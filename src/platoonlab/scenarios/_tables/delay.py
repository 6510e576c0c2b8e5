"""``[delay]``: the communication delay τ(t) and which states it affects.

The delay itself, its validation and its parameters live in :mod:`platoonlab.delays`; this
module reads the table into that form (an error of the form names its ``delay.<parameter>``)
and writes it back.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from platoonlab.delays import DELAY_FORMS, DELAY_KINDS, ConstantDelay, Delay, DelayError, DelayForm
from platoonlab.delays._delay import RandomDelayForm
from platoonlab.scenarios._reader import Reader
from platoonlab.scenarios._tables._base import Fields, ReadContext, as_data, reset_kind

if TYPE_CHECKING:
    from platoonlab.scenarios._scenario import Scenario

DELAY_STATES = ("all", "received")
"""Values of ``delay.states``."""

_PARAMETERS = {kind: cls.PARAMETERS for kind, cls in DELAY_FORMS.items()}


@dataclass(frozen=True)
class DelaySpec:
    """The communication delay τ(t) (s) and which states it affects (``[delay]``).

    Attributes
    ----------
    form : Delay or RandomDelayForm
        The validated delay (:mod:`platoonlab.delays`); a random delay is drawn by
        :meth:`build` for a run's duration and seed.
    states : {"all", "received"}
        ``"all"``: every state in eq. (13) is delayed, the vehicle's own included (the seed).
        ``"received"``: own states are measured instantly; only received ones are late.
    """

    form: DelayForm = field(default_factory=ConstantDelay)
    states: str = "all"

    def __post_init__(self) -> None:
        if self.states not in DELAY_STATES:
            raise DelayError("states", f"must be one of {', '.join(DELAY_STATES)}; "
                                       f"got {self.states!r}")

    @property
    def kind(self) -> str:
        """The form's ``delay.kind``: constant, sine, sawtooth, random or table."""
        return self.form.kind

    @property
    def params(self) -> tuple[tuple[str, Any], ...]:
        """The form's parameters as (name, value) pairs (a random ``seed`` may be ``None``)."""
        return tuple(self.form.parameters().items())

    def param(self, name: str) -> Any:
        """A parameter of the delay form, by its ``[delay]`` name."""
        return self.form.parameters()[name]

    def build(self, duration: float, seed: int = 0) -> Delay:
        """The :class:`~platoonlab.delays.Delay` of a run of ``duration`` s (``seed``: the
        default of a random delay without its own)."""
        return self.form.realise(duration, seed)


_PARAMETER_READERS: dict[str, Callable[[Reader], tuple[Any, ...]]] = {
    "constant": lambda r: (r.number("value", 0.0),),
    "sine": lambda r: (r.number("amplitude"), r.number("omega", 1.0)),
    "sawtooth": lambda r: (r.number("amplitude"), r.number("period")),
    "random": lambda r: (r.number("low", 0.0), r.number("high"), r.number("interval"),
                         r.optional_integer("seed")),
    "table": lambda r: (r.numbers("times"), r.numbers("values"),
                        r.string("interpolation", "linear")),
}
"""How each kind's parameters are read, with the file's defaults, in the order of its
``PARAMETERS``; the form (:data:`~platoonlab.delays.DELAY_FORMS`) then checks them."""


def read(r: Reader, ctx: ReadContext) -> Fields:
    """Read ``[delay]`` (format in ``docs/scenarios.md``)."""
    kind = r.string("kind", "constant", choices=DELAY_KINDS)
    try:
        form = DELAY_FORMS[kind](*_PARAMETER_READERS[kind](r))
        if isinstance(form, RandomDelayForm):  # refused here, naming the file, not when drawn
            form.check_draws(ctx.duration)
        spec = DelaySpec(form, r.string("states", "all"))
    except DelayError as exc:
        raise r.error(exc.parameter, exc.reason) from None
    r.finish_kind(kind, _PARAMETERS)
    return {"delay": spec}


def write(s: Scenario) -> dict[str, Any]:
    """``[delay]``: kind, states and the kind's parameters (an absent random seed left out)."""
    out: dict[str, Any] = {"kind": s.delay.kind, "states": s.delay.states}
    out.update({k: as_data(v) for k, v in s.delay.params if v is not None})
    return out


def prepare(data: dict[str, Any], dotted: Mapping[str, Any]) -> None:
    """Replace rules: a new kind keeps ``states`` only."""
    reset_kind(data, dotted, "delay", ("states",))
