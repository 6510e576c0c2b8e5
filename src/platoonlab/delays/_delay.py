"""Delay forms τ(t) ≥ 0, in seconds.

This module is the one home of the delay: its forms, their validation, their parameters as
named in a scenario's ``[delay]`` table (:meth:`Delay.parameters`) and the codes the compiled
kernels use for them (``CODE_*``). Each form knows its value, its largest value, a bound on
its rate τ̇ (the ``h`` of the seed's Theorem 2), and its *breakpoints*: instants where τ
jumps (order 1: the state's first derivative jumps there) or has a kink (order 2). The
integrator steps exactly onto them and onto their propagations (see
:mod:`platoonlab.simulation`). Values are right-continuous at jumps.
No form evaluates user text: every form is a closed formula or a table.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, TypeAlias

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError

FloatArray = npt.NDArray[np.float64]

CODE_CONSTANT = 0
"""Kernel code of :class:`ConstantDelay` (params: value, 0)."""
CODE_SINE = 1
"""Kernel code of :class:`SineDelay` (params: amplitude, omega)."""
CODE_SAWTOOTH = 2
"""Kernel code of :class:`SawtoothDelay` (params: amplitude, period)."""
CODE_TABLE_LINEAR = 3
"""Kernel code of a linear :class:`TableDelay` (and its table)."""
CODE_TABLE_STEP = 4
"""Kernel code of a step :class:`TableDelay` (a realised random delay)."""


class DelayError(PlatoonlabInputError):
    """An invalid parameter of a delay form.

    Parameters
    ----------
    parameter : str
        The parameter's name as in a scenario's ``[delay]`` table (``"amplitude"``).
    reason : str
        What is wrong, in a few words (``"must be >= 0, got -0.1"``).
    """

    def __init__(self, parameter: str, reason: str) -> None:
        self.parameter = parameter
        self.reason = reason
        super().__init__(f"delay: {parameter} {reason}")


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise DelayError(name, f"must be finite, got {value}")
    return value


MAX_DELAY = 3600.0
"""Largest delay a form takes, s (an hour: far beyond any communication delay; a larger one
overflows the frequency-domain certificates, e^{-jωτ} at the frequencies they scan)."""

MAX_RANDOM_DRAWS = 10_000_000
"""Most values a random delay draws over a run (80 MB of table)."""


def _nonneg(name: str, value: float) -> float:
    """A delay in s: finite, in [0, :data:`MAX_DELAY`]."""
    value = _finite(name, value)
    if value < 0:
        raise DelayError(name, f"must be >= 0, got {value}")
    if value > MAX_DELAY:
        raise DelayError(name, f"must be <= {MAX_DELAY:g} s (an hour), got {value:g}")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0:
        raise DelayError(name, f"must be > 0, got {value}")
    return value


def _check(form: Any, nonneg: tuple[str, ...] = (), positive: tuple[str, ...] = ()) -> None:
    """Replace the fields ``nonneg`` (>= 0) and ``positive`` (> 0) of a frozen ``form`` by
    their checked floats."""
    for names, check in ((nonneg, _nonneg), (positive, _positive)):
        for name in names:
            object.__setattr__(form, name, check(name, getattr(form, name)))


@dataclass(frozen=True)
class Delay(ABC):
    """Base class of the delay forms.

    ``kind`` names the form as ``delay.kind`` does in a scenario, ``PARAMETERS`` its
    parameters as the ``[delay]`` table names them (see :meth:`parameters`).
    """

    kind: ClassVar[str] = ""
    PARAMETERS: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def value(self, t: Any) -> Any:
        """τ(t) in s (vectorised over ``t``)."""

    def left_limit(self, t: float) -> float:
        """τ(t⁻), s: differs from :meth:`value` only at a jump (values are right-continuous)."""
        return float(self.value(t))

    @property
    @abstractmethod
    def max_value(self) -> float:
        """sup τ(t), s."""

    @property
    @abstractmethod
    def rate_bound(self) -> float:
        """sup τ̇(t) (dimensionless) over the pieces where τ is differentiable."""

    @property
    def is_constant(self) -> bool:
        """Whether τ is constant in time."""
        return False

    @property
    def is_continuous(self) -> bool:
        """Whether τ is continuous (the seed's Theorem 2 assumes it continuously differentiable)."""
        return True

    def breakpoints(self, t_end: float) -> list[tuple[float, int]]:
        """Own discontinuities of τ in (0, t_end]: (time s, order) with order 1 (jump) or 2 (kink)."""
        return []

    @abstractmethod
    def kernel_code(self) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        """(code, params, table times, table values) for the compiled kernel."""

    def parameters(self) -> dict[str, Any]:
        """The form's parameters by their ``[delay]`` names, in the order of ``PARAMETERS``.

        Returns
        -------
        dict
            Floats (tuples of floats for a table's ``times`` and ``values``) and strings.
        """
        return {name: getattr(self, name) for name in self.PARAMETERS}

    def realise(self, duration: float, seed: int = 0) -> Delay:
        """The delay of a run of ``duration`` s with default seed ``seed``: the form itself
        (only a :class:`RandomDelayForm` is drawn anew)."""
        return self


@dataclass(frozen=True)
class ConstantDelay(Delay):
    """τ(t) = ``value`` (s), seed eq. (15)."""

    value_s: float = 0.0
    kind: ClassVar[str] = "constant"
    PARAMETERS: ClassVar[tuple[str, ...]] = ("value",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value_s", _nonneg("value", self.value_s))

    def parameters(self) -> dict[str, Any]:
        return {"value": self.value_s}

    def value(self, t: Any) -> Any:
        return self.value_s + 0.0 * np.asarray(t, dtype=float)

    @property
    def max_value(self) -> float:
        return self.value_s

    @property
    def rate_bound(self) -> float:
        return 0.0

    @property
    def is_constant(self) -> bool:
        return True

    def kernel_code(self) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        return CODE_CONSTANT, np.array([self.value_s, 0.0]), np.zeros(1), np.zeros(1)


@dataclass(frozen=True)
class SineDelay(Delay):
    """τ(t) = ``amplitude`` · |sin(``omega`` t)| (s), the seed's §5.2 form of eq. (33).

    Its rate bound is ``amplitude·omega``, which must be < 1 (so that t − τ(t) increases),
    and it has kinks where sin(ω t) = 0.
    """

    amplitude: float = 0.085
    omega: float = 1.0
    kind: ClassVar[str] = "sine"
    PARAMETERS: ClassVar[tuple[str, ...]] = ("amplitude", "omega")

    def __post_init__(self) -> None:
        _check(self, nonneg=("amplitude",), positive=("omega",))
        if self.amplitude * self.omega >= 1:
            raise DelayError("amplitude", "amplitude·omega (the rate bound of τ) must be < 1")

    def value(self, t: Any) -> Any:
        return self.amplitude * np.abs(np.sin(self.omega * np.asarray(t, dtype=float)))

    @property
    def max_value(self) -> float:
        return self.amplitude

    @property
    def rate_bound(self) -> float:
        return self.amplitude * self.omega

    def breakpoints(self, t_end: float) -> list[tuple[float, int]]:
        if self.amplitude == 0:
            return []
        k = np.arange(1, int(math.floor(t_end * self.omega / math.pi)) + 1)
        return [(float(t), 2) for t in k * math.pi / self.omega if t <= t_end]

    def kernel_code(self) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        return CODE_SINE, np.array([self.amplitude, self.omega]), np.zeros(1), np.zeros(1)


@dataclass(frozen=True)
class SawtoothDelay(Delay):
    """τ(t) = ``amplitude`` · frac(t / ``period``): grows at rate amplitude/period, then drops to 0.

    Models a buffer flushed every ``period`` s (a message is held up to ``amplitude``).
    """

    amplitude: float = 0.1
    period: float = 1.0
    kind: ClassVar[str] = "sawtooth"
    PARAMETERS: ClassVar[tuple[str, ...]] = ("amplitude", "period")

    def __post_init__(self) -> None:
        _check(self, nonneg=("amplitude",), positive=("period",))
        if self.amplitude >= self.period:
            raise DelayError("amplitude", "must be < period (τ̇ = amplitude/period < 1)")

    def value(self, t: Any) -> Any:
        q = np.asarray(t, dtype=float) / self.period
        frac = q - np.floor(q)
        at_drop = np.abs(q - np.round(q)) <= 1e-12 * np.maximum(1.0, np.abs(q))
        return self.amplitude * np.where(at_drop, 0.0, frac)

    def left_limit(self, t: float) -> float:
        q = t / self.period
        if q > 0.5 and abs(q - round(q)) <= 1e-12 * max(1.0, abs(q)):
            return self.amplitude
        return float(self.value(t))

    @property
    def max_value(self) -> float:
        return self.amplitude

    @property
    def rate_bound(self) -> float:
        return self.amplitude / self.period

    @property
    def is_continuous(self) -> bool:
        return self.amplitude == 0

    def breakpoints(self, t_end: float) -> list[tuple[float, int]]:
        if self.amplitude == 0:
            return []
        k = np.arange(1, int(math.floor(t_end / self.period)) + 1)
        return [(float(t), 1) for t in k * self.period if t <= t_end]

    def kernel_code(self) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        return CODE_SAWTOOTH, np.array([self.amplitude, self.period]), np.zeros(1), np.zeros(1)


@dataclass(frozen=True, eq=False)
class TableDelay(Delay):
    """τ(t) sampled at ``times`` (s, increasing) with ``values`` (s); held beyond the ends.

    Two tables are equal when their samples and interpolation are.

    Parameters
    ----------
    times, values : array_like
        The samples.
    interpolation : {"linear", "step"}
        Linear between samples (kinks at the samples) or piecewise constant, right-continuous
        (jumps at the samples).
    """

    times: FloatArray
    values: FloatArray
    interpolation: str = "linear"
    kind: ClassVar[str] = "table"
    PARAMETERS: ClassVar[tuple[str, ...]] = ("times", "values", "interpolation")
    INTERPOLATIONS: ClassVar[tuple[str, ...]] = ("linear", "step")

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float).reshape(-1)
        values = np.array(self.values, dtype=float).reshape(-1)
        if times.size == 0:
            raise DelayError("times", "needs at least one entry")
        if values.size != times.size:
            raise DelayError("values", f"must have as many entries as times ({times.size}), "
                                       f"got {values.size}")
        for name, array in (("times", times), ("values", values)):
            if not np.all(np.isfinite(array)):
                raise DelayError(name, "entries must be finite")
        if np.any(np.diff(times) <= 0):
            raise DelayError("times", "must increase strictly")
        if np.any(values < 0):
            raise DelayError("values", "entries must be >= 0 s")
        if np.any(values > MAX_DELAY):
            raise DelayError("values", f"entries must be <= {MAX_DELAY:g} s (an hour)")
        if self.interpolation not in self.INTERPOLATIONS:
            raise DelayError("interpolation", f"must be one of {', '.join(self.INTERPOLATIONS)}; "
                                              f"got {self.interpolation!r}")
        if self.interpolation == "linear" and times.size > 1:
            slopes = np.diff(values) / np.diff(times)
            if np.any(slopes >= 1):
                raise DelayError("values", "the slope dτ/dt of the table must stay below 1")
        times.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TableDelay):
            return NotImplemented
        return (self.interpolation == other.interpolation
                and np.array_equal(self.times, other.times)
                and np.array_equal(self.values, other.values))

    def __hash__(self) -> int:
        return hash((self.interpolation, self.times.tobytes(), self.values.tobytes()))

    def parameters(self) -> dict[str, Any]:
        return {"times": tuple(float(t) for t in self.times),
                "values": tuple(float(v) for v in self.values),
                "interpolation": self.interpolation}

    def value(self, t: Any) -> Any:
        t = np.asarray(t, dtype=float)
        if self.interpolation == "linear":
            return np.interp(t, self.times, self.values)
        idx = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 1)
        return self.values[idx]

    def left_limit(self, t: float) -> float:
        if self.interpolation == "step":
            k = int(np.searchsorted(self.times, t, side="right")) - 1
            if k > 0 and t - self.times[k] <= 1e-12 * max(1.0, abs(t)):
                return float(self.values[k - 1])
        return float(self.value(t))

    @property
    def max_value(self) -> float:
        return float(self.values.max())

    @property
    def rate_bound(self) -> float:
        if self.interpolation == "step" or self.times.size == 1:
            return 0.0
        return float(max(0.0, np.max(np.diff(self.values) / np.diff(self.times))))

    @property
    def is_continuous(self) -> bool:
        return self.interpolation == "linear" or bool(np.all(self.values == self.values[0]))

    def breakpoints(self, t_end: float) -> list[tuple[float, int]]:
        order = 2 if self.interpolation == "linear" else 1
        return [(float(t), order) for t in self.times if 0 < t <= t_end]

    def kernel_code(self) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        code = CODE_TABLE_LINEAR if self.interpolation == "linear" else CODE_TABLE_STEP
        return code, np.zeros(2), np.asarray(self.times), np.asarray(self.values)


@dataclass(frozen=True)
class RandomDelayForm:
    """The random delay before a run fixes it: a new value, uniform in [``low``, ``high``] s,
    every ``interval`` s, from ``seed`` (``None``: the run's seed).

    It is not a :class:`Delay` yet (its table depends on the run's duration and seed):
    :meth:`realise` draws it.
    """

    low: float = 0.0
    high: float = 0.0
    interval: float = 1.0
    seed: int | None = None
    kind: ClassVar[str] = "random"
    PARAMETERS: ClassVar[tuple[str, ...]] = ("low", "high", "interval", "seed")

    def __post_init__(self) -> None:
        _check(self, nonneg=("low", "high"), positive=("interval",))
        if self.high < self.low:
            raise DelayError("high", f"must be >= low ({self.low}), got {self.high}")
        if self.seed is not None:
            if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
                raise DelayError("seed", f"must be an integer >= 0, got {self.seed!r}")
            object.__setattr__(self, "seed", int(self.seed))

    def parameters(self) -> dict[str, Any]:
        """The form's parameters by their ``[delay]`` names (``seed`` may be ``None``)."""
        return {name: getattr(self, name) for name in self.PARAMETERS}

    def check_draws(self, duration: float) -> int:
        """How many values :meth:`realise` draws over ``duration`` s; more than
        :data:`MAX_RANDOM_DRAWS` is a :class:`DelayError` on ``interval``."""
        count = math.ceil(max(duration, self.interval) / self.interval) + 1
        if count > MAX_RANDOM_DRAWS:
            raise DelayError("interval", f"draws {count:,} values over the run's {duration:g} "
                                         f"s; at most {MAX_RANDOM_DRAWS:,}: give an interval "
                                         f">= {duration / MAX_RANDOM_DRAWS:.3g} s")
        return int(count)

    def realise(self, duration: float, seed: int = 0) -> TableDelay:
        """The step :class:`TableDelay` covering [0, ``duration``] s, drawn with
        ``numpy.random.default_rng(self.seed)``, or ``seed`` if the form has none.

        Raises
        ------
        DelayError
            On ``interval``, for more than :data:`MAX_RANDOM_DRAWS` values.
        """
        own = seed if self.seed is None else self.seed
        count = self.check_draws(duration)
        rng = np.random.default_rng(int(own))
        times = np.arange(count) * self.interval
        values = np.asarray(rng.uniform(self.low, self.high, size=count), dtype=np.float64)
        return TableDelay(times.astype(np.float64), values, interpolation="step")


def RandomDelay(low: float, high: float, interval: float, duration: float,
                seed: int = 0) -> TableDelay:
    """Piecewise-constant random delay: a new value, uniform in [low, high] s, every ``interval`` s.

    Seeded (``numpy.random.default_rng(seed)``), so a run is repeatable. Returns a step
    :class:`TableDelay` covering [0, duration] (``RandomDelayForm(...).realise(duration)``).
    """
    return RandomDelayForm(low, high, interval, seed).realise(duration)


DelayForm: TypeAlias = Delay | RandomDelayForm
"""What a scenario's ``[delay]`` describes: a delay, or a random one still to be drawn."""

DELAY_FORMS: dict[str, type[ConstantDelay | SineDelay | SawtoothDelay | RandomDelayForm
                         | TableDelay]] = {
    cls.kind: cls for cls in (ConstantDelay, SineDelay, SawtoothDelay, RandomDelayForm,
                              TableDelay)}
"""The class of each ``delay.kind``."""

DELAY_KINDS: tuple[str, ...] = tuple(DELAY_FORMS)
"""Values of ``delay.kind``: constant, sine, sawtooth, random, table."""
