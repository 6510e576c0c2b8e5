"""Delay forms τ(t) ≥ 0, in seconds.

Each form knows its value, its largest value, a bound on its rate τ̇ (the ``h`` of the seed's
Theorem 2), and its *breakpoints*: instants where τ jumps (order 1: the state's first derivative
jumps there) or has a kink (order 2). The integrator steps exactly onto them and onto their
propagations (see :mod:`platoonlab.simulation`). Values are right-continuous at jumps.
No form evaluates user text: every form is a closed formula or a table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from platoonlab.errors import PlatoonlabInputError

FloatArray = npt.NDArray[np.float64]

# Codes of the forms for their compiled twin (platoonlab.delays._compiled).
CODE_CONSTANT, CODE_SINE, CODE_SAWTOOTH, CODE_TABLE_LINEAR, CODE_TABLE_STEP = range(5)


def _nonneg(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise PlatoonlabInputError(f"delay: {name} must be a finite number >= 0, got {value}")
    return value


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise PlatoonlabInputError(f"delay: {name} must be a finite number > 0, got {value}")
    return value


@dataclass(frozen=True)
class Delay:
    """Base class of the delay forms."""

    kind: ClassVar[str] = ""

    def value(self, t: Any) -> Any:
        """τ(t) in s (vectorised over ``t``)."""
        raise NotImplementedError

    def left_limit(self, t: float) -> float:
        """τ(t⁻), s: differs from :meth:`value` only at a jump (values are right-continuous)."""
        return float(self.value(t))

    @property
    def max_value(self) -> float:
        """sup τ(t), s."""
        raise NotImplementedError

    @property
    def rate_bound(self) -> float:
        """sup τ̇(t) (dimensionless) over the pieces where τ is differentiable."""
        raise NotImplementedError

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

    def kernel_code(self) -> tuple[int, FloatArray, FloatArray, FloatArray]:
        """(code, params, table times, table values) for the compiled kernel."""
        raise NotImplementedError


@dataclass(frozen=True)
class ConstantDelay(Delay):
    """τ(t) = ``value`` (s), seed eq. (15)."""

    value_s: float = 0.0
    kind: ClassVar[str] = "constant"

    def __post_init__(self) -> None:
        object.__setattr__(self, "value_s", _nonneg("value", self.value_s))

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

    Its rate bound is ``amplitude·omega`` and it has kinks where sin(ω t) = 0.
    """

    amplitude: float = 0.085
    omega: float = 1.0
    kind: ClassVar[str] = "sine"

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _nonneg("amplitude", self.amplitude))
        object.__setattr__(self, "omega", _positive("omega", self.omega))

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _nonneg("amplitude", self.amplitude))
        object.__setattr__(self, "period", _positive("period", self.period))
        if self.amplitude >= self.period:
            raise PlatoonlabInputError(
                "delay: amplitude must be < period for a sawtooth (τ̇ = amplitude/period < 1)")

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

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float).reshape(-1)
        values = np.array(self.values, dtype=float).reshape(-1)
        if times.size == 0 or times.size != values.size:
            raise PlatoonlabInputError("delay: times and values must be non-empty, equal length")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise PlatoonlabInputError("delay: table entries must be finite")
        if np.any(np.diff(times) <= 0):
            raise PlatoonlabInputError("delay: table times must increase strictly")
        if np.any(values < 0):
            raise PlatoonlabInputError("delay: table values must be >= 0 s")
        if self.interpolation not in ("linear", "step"):
            raise PlatoonlabInputError(
                f"delay: interpolation must be 'linear' or 'step', got {self.interpolation!r}")
        if self.interpolation == "linear" and times.size > 1:
            slopes = np.diff(values) / np.diff(times)
            if np.any(slopes >= 1):
                raise PlatoonlabInputError("delay: table slope dτ/dt must stay below 1")
        times.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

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


def RandomDelay(low: float, high: float, interval: float, duration: float,
                seed: int = 0) -> TableDelay:
    """Piecewise-constant random delay: a new value, uniform in [low, high] s, every ``interval`` s.

    Seeded (``numpy.random.default_rng(seed)``), so a run is repeatable. Returns a step
    :class:`TableDelay` covering [0, duration].
    """
    low = _nonneg("low", low)
    high = _nonneg("high", high)
    interval = _positive("interval", interval)
    if high < low:
        raise PlatoonlabInputError("delay: high must be >= low")
    count = int(math.ceil(max(duration, interval) / interval)) + 1
    rng = np.random.default_rng(seed)
    times = np.arange(count) * interval
    values = np.asarray(rng.uniform(low, high, size=count), dtype=np.float64)
    return TableDelay(times.astype(np.float64), values, interpolation="step")


DELAY_KINDS: tuple[str, ...] = ("constant", "sine", "sawtooth", "random", "table")
