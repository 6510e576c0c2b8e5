"""Sweep files: a base scenario and the parameters to vary (a grid and/or seeded draws)."""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab._args import require_path
from platoonlab._files import input_problem, read_input_text, require_file_name
from platoonlab.errors import PlatoonlabInputError, ScenarioError, show_value
from platoonlab.scenarios import Scenario, load_scenario
from platoonlab.scenarios._budget import check_run
from platoonlab.scenarios._load import parse_toml
from platoonlab.scenarios._overrides import apply_overrides
from platoonlab.scenarios._reader import INT64_MAX, INT64_MIN, Reader
from platoonlab.scenarios._tables.solver import check_output_step
from platoonlab.sweep._cost import IN_PROCESS_MAX_COST, todo_cost
from platoonlab.sweep._forked import result_meanwhile

_DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers", "choice")
DESIGNS = ("random", "sobol", "lhs")
"""Values of ``[random] design``: seeded pseudo-random draws (the default), a scrambled Sobol'
sequence, or a Latin hypercube (both from :mod:`scipy.stats.qmc`)."""
_RANDOM_OPTIONS = ("samples", "seed", "draw_seed", "design")
"""The keys of ``[random]`` that are options, not varied scenario keys (``seed`` only when
it is a number: ``seed = { integers = [...] }`` varies the scenario's own ``seed``)."""


def _draw_seed(rr: Reader) -> tuple[int, set[str]]:
    """The draws' seed and the option keys of ``[random]``.

    ``draw_seed`` seeds the draws; so does ``seed`` when it is a number (as before). A
    ``seed`` given as a distribution is the scenario's own key, drawn like any other — it
    no longer collides with the draws' seed.
    """
    varied = rr.has("seed") and isinstance(rr.raw("seed"), dict)
    options = set(_RANDOM_OPTIONS) - ({"seed"} if varied else set())
    if rr.has("draw_seed"):
        if rr.has("seed") and not varied:
            raise rr.error("draw_seed", "and seed both seed the draws: give one")
        return rr.integer("draw_seed", 0, minimum=0), options
    return (0 if varied else rr.integer("seed", 0, minimum=0)), options


DIGEST_CHARS = 16
"""Hexadecimal digits of a hash of :func:`_hash` (a sweep's digest among them)."""


def _hash(data: Any) -> str:
    """A short SHA-256 of ``data`` as canonical JSON."""
    text = json.dumps(data, sort_keys=True, default=str, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:DIGEST_CHARS]


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index and the values of the varied dotted keys."""

    index: int
    params: tuple[tuple[str, Any], ...]

    def as_dict(self) -> dict[str, Any]:
        """Parameters as a mapping."""
        return dict(self.params)


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep.

    Attributes
    ----------
    source : str
        The sweep file.
    text : str
        Its text (recorded in the manifest).
    base : Scenario
        The scenario every point modifies.
    grid : tuple of (key, values)
        The Cartesian product of these.
    random : tuple of (key, distribution, arguments)
        Seeded draws, crossed with the grid.
    samples, seed : int
        Number of draws and their seed.
    batch_size : int
        Points per task.
    output_step : float
        Sample spacing of each run, s (metrics only: coarser is faster).
    design : {"random", "sobol", "lhs"}
        How the draws are made (:data:`DESIGNS`).
    """

    source: str
    text: str
    base: Scenario
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    random: tuple[tuple[str, str, tuple[Any, ...]], ...]
    samples: int
    seed: int
    batch_size: int
    output_step: float
    design: str = "random"
    _checked: dict[int, Scenario] = field(default_factory=dict, init=False, repr=False)
    """The scenarios :func:`load_sweep` built when it checked every point (at most
    :data:`KEEP_VEHICLES` vehicles in all), by point index, until :meth:`task_scenarios` hands
    them to their task."""

    @property
    def parameter_names(self) -> list[str]:
        """Dotted keys varied by the sweep, grid first."""
        return [k for k, _ in self.grid] + [k for k, _, _ in self.random]

    @cached_property
    def identity(self) -> dict[str, str]:
        """What the sweep's rows depend on, each part hashed: the base scenario as resolved,
        the grid values, the draws (their specification and the values drawn) and
        ``options.output_step``, and a custom law's source (an edited law file is another
        sweep). ``batch_size`` is not part of it: a point's row does not depend on its batch.

        Returns
        -------
        dict of str to str
            ``{"base", "grid", "random", "options.output_step"}`` to a hash (or the value),
            ``"law"`` to the law's source digest for a custom law, and, when a grid key takes
            text values (a file such as ``leader.profile.file`` or ``controller.law``, a
            kind), ``"grid.contents"`` to a hash of what each such value makes of the base
            (:attr:`_text_value_contents`): a file edited between two runs is another sweep.
        """
        law = getattr(self.base.controller, "law", None)
        contents = self._text_value_contents
        return {"base": _hash(self.base.to_dict()),
                "grid": _hash([[k, list(v)] for k, v in self.grid]),
                **({"grid.contents": _hash(contents)} if contents else {}),
                "random": _hash({"keys": [[k, d, list(a)] for k, d, a in self.random],
                                 "samples": self.samples, "seed": self.seed,
                                 "design": self.design, "draws": self._draw_columns}),
                "options.output_step": repr(float(self.output_step)),
                **({"law": str(law.digest)} if law is not None else {})}

    @property
    def digest(self) -> str:
        """The sweep's identity: a hash of :attr:`identity` (in the manifest and in every
        part; ``--resume`` refuses a manifest or a part with another)."""
        return _hash(self.identity)

    @property
    def n_points(self) -> int:
        """Number of points: the grid's combinations times the draws."""
        return math.prod(len(v) for _, v in self.grid) * self.samples

    def point(self, index: int) -> Point:
        """Point ``index`` (0 ≤ index < :attr:`n_points`): the grid combination
        ``index // samples`` (the last grid key varying fastest), draw ``index % samples``."""
        if not 0 <= index < self.n_points:
            raise IndexError(f"point {index} of a sweep of {self.n_points} points")
        combo, draw = divmod(int(index), self.samples)
        values: list[tuple[str, Any]] = []
        for key, grid_values in reversed(self.grid):
            combo, k = divmod(combo, len(grid_values))
            values.append((key, grid_values[k]))
        values.reverse()
        drawn = tuple((key, column[draw]) for (key, _, _), column
                      in zip(self.random, self._draw_columns, strict=True))
        return Point(int(index), tuple(values) + drawn)

    def iter_points(self, indices: Iterable[int] | None = None) -> Iterator[Point]:
        """The points ``indices`` (default: all, in order), made one at a time."""
        for index in range(self.n_points) if indices is None else indices:
            yield self.point(index)

    def points(self) -> list[Point]:
        """Every point, in a fixed order (grid outer, draws inner)."""
        return list(self.iter_points())

    def points_json(self) -> list[dict[str, Any]]:
        """Points as plain data."""
        return [{"index": p.index, **p.as_dict()} for p in self.iter_points()]

    @property
    def checked_upfront(self) -> bool:
        """Whether :func:`load_sweep` checked every point (at most :data:`CHECK_ALL_POINTS`);
        otherwise it checked a cover of the values and each point is checked again just
        before it runs (:meth:`check`)."""
        return self.n_points <= CHECK_ALL_POINTS

    def check(self, points: Iterable[Point]) -> list[Scenario]:
        """Build each point's scenario and estimate its run (the limits of
        :mod:`platoonlab.scenarios._budget`).

        Returns
        -------
        list of Scenario
            The points' scenarios, in the order of ``points``.

        Raises
        ------
        ScenarioError
            Naming the sweep file, the varied key at fault and the point.
        """
        return list(self._iter_checked(points))

    def _iter_checked(self, points: Iterable[Point]) -> Iterator[Scenario]:
        """:meth:`check`, one scenario at a time."""
        section = {k: "grid" for k, _ in self.grid} | {k: "random" for k, _, _ in self.random}
        for point in points:
            try:
                scenario = self.scenario(point)
                check_output_step(scenario, self.output_step, "options.output_step")
                check_run(scenario, self.output_step, "options.output_step")
            except PlatoonlabInputError as exc:
                raise _point_error(self, point, section, exc) from None
            yield scenario

    def task_scenarios(self, points: list[Point]) -> list[Scenario]:
        """The checked scenarios of a task's ``points``: those :func:`load_sweep` kept when
        it checked every point (each handed out once, then let go), the others built and
        checked now (:meth:`check`). A task's worker then runs them as they are, without
        building them a second time."""
        kept = [self._checked.pop(p.index, None) for p in points]
        built = iter(self.check([p for p, sc in zip(points, kept, strict=True) if sc is None]))
        return [sc if sc is not None else next(built) for sc in kept]

    @cached_property
    def _text_value_contents(self) -> list[list[Any]]:
        """For each grid key with a text value, what each of its values makes of the base
        scenario: the hash of the scenario with only that key changed (self-contained: a CSV
        profile carries its table) and its custom law's source digest, or the value itself
        if it does not apply to the base alone."""
        out: list[list[Any]] = []
        for key, values in self.grid:
            if not any(isinstance(v, str) for v in values):
                continue
            row: list[Any] = [key]
            for value in values:
                try:
                    changed = apply_overrides(self.base, {key: value})
                except PlatoonlabInputError:
                    row.append(["value", value])
                    continue
                law = getattr(changed.controller, "law", None)
                row.append([_hash(changed.to_dict()), str(law.digest) if law is not None else ""])
            out.append(row)
        return out

    @cached_property
    def _draw_columns(self) -> tuple[tuple[Any, ...], ...]:
        """The drawn values, one column per ``[random]`` key (``samples`` each; none without
        ``[random]`` keys)."""
        if not self.random:
            return ()
        columns = self._columns() if self.design == "random" else self._design_columns()
        return tuple(tuple(c) for c in columns)

    def _columns(self) -> list[list[Any]]:
        """Seeded pseudo-random draws, one column per key."""
        rng = np.random.default_rng(self.seed)
        columns = []
        for _key, dist, args in self.random:
            if dist == "uniform":
                col = rng.uniform(args[0], args[1], self.samples).tolist()
            elif dist == "loguniform":
                col = np.exp(rng.uniform(np.log(args[0]), np.log(args[1]), self.samples)).tolist()
            elif dist == "normal":
                col = rng.normal(args[0], args[1], self.samples).tolist()
            elif dist == "integers":
                col = rng.integers(int(args[0]), int(args[1]), self.samples,
                                   endpoint=True).tolist()
            else:
                col = [args[i] for i in rng.integers(0, len(args), self.samples)]
            columns.append(col)
        return columns

    def unit_cube(self) -> np.ndarray:
        """The quasi-random design in the unit cube, before mapping to the distributions.

        Returns
        -------
        ndarray
            Shape (``samples``, number of ``[random]`` keys), values in [0, 1): a scrambled
            Sobol' sequence (``design = "sobol"``, ``samples`` a power of 2) or a Latin
            hypercube (``"lhs"``), seeded with ``seed``.

        Raises
        ------
        ValueError
            For ``design = "random"``, which draws without a unit cube.
        """
        from scipy.stats import qmc

        d = len(self.random)
        engine: qmc.QMCEngine
        if self.design == "sobol":
            engine = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(self.seed))
        elif self.design == "lhs":
            engine = qmc.LatinHypercube(d, rng=np.random.default_rng(self.seed))
        else:
            raise ValueError(f"design {self.design!r} has no unit cube")
        return np.asarray(engine.random(self.samples), dtype=float)

    def _design_columns(self) -> list[list[Any]]:
        """Draws mapped from :meth:`unit_cube`, one column per key (inverse distribution
        functions: affine for ``uniform``, affine in log for ``loguniform``, the normal
        quantile for ``normal``, equal bins for ``integers`` and ``choice``)."""
        from scipy.stats import norm

        cube = self.unit_cube()
        columns = []
        for k, (_key, dist, args) in enumerate(self.random):
            u = cube[:, k]
            if dist == "uniform":
                col = (args[0] + u * (args[1] - args[0])).tolist()
            elif dist == "loguniform":
                lo, hi = np.log(args[0]), np.log(args[1])
                col = np.exp(lo + u * (hi - lo)).tolist()
            elif dist == "normal":
                col = (args[0] + args[1] * norm.ppf(u)).tolist()
            elif dist == "integers":
                span = int(args[1]) - int(args[0]) + 1
                col = (int(args[0]) + np.minimum((u * span).astype(int), span - 1)).tolist()
            else:
                picks = np.minimum((u * len(args)).astype(int), len(args) - 1)
                col = [args[i] for i in picks]
            columns.append(col)
        return columns

    def scenario(self, point: Point) -> Scenario:
        """The scenario of one point (every key validated as in a scenario file)."""
        return apply_overrides(self.base, point.as_dict())


MAX_POINTS = 1_000_000
"""Most points a sweep may have."""

CHECK_ALL_POINTS = 5_000
"""Most points :func:`load_sweep` checks one by one (about 0.3 ms each for the seed's platoon:
a point's scenario reads again only the tables its keys change and those that depend on them,
:func:`~platoonlab.scenarios._scenario.with_keys`; 2,000 points in about 0.6 s). A larger
sweep gets a cover checked at once (every grid value, the extreme draws) and every point
checked again just before its task runs, so that a sweep of :data:`MAX_POINTS` starts in
seconds rather than after an hour of checks."""


def _check_count(r: Reader, key: str, count: float) -> None:
    """Refuse a number of values or points above :data:`MAX_POINTS` before making them."""
    if count > MAX_POINTS:
        raise r.error(key, f"gives {_count_text(count)} points, more than the limit of "
                           f"{MAX_POINTS:,} points in a sweep")


def _count_text(count: float) -> str:
    """A number of points as an exact integer (``1,001,000``), or ``1e+20`` when it is too
    large to be one (``inf`` for a range whose span overflows)."""
    if not math.isfinite(count) or count >= 1e15:
        return f"{count:.3g}"
    return f"{math.floor(count):,}"


def _grid_values(r: Reader, key: str) -> tuple[Any, ...]:
    """The values of ``[grid]`` key ``key``, each given once (a repeated value would make
    the grid's coordinate ambiguous)."""
    values = _listed_values(r, key)
    if all(type(v) is float for v in values) and len(set(values)) == len(values):
        return values  # a range (up to MAX_POINTS values): distinct floats, checked at C speed
    seen: set[str] = set()
    for value in values:
        _check_storable(r, key, value)
        label = _value_label(value)
        if label in seen:
            raise r.error(key, f"gives the value {show_value(value)} twice: each grid value "
                               "must be distinct (it is a coordinate of the results)")
        seen.add(label)
    return values


def _check_storable(r: Reader, key: str, value: Any) -> None:
    """Refuse an integer (in ``value``, lists and tables included) beyond the 64-bit integers
    that a sweep's Parquet columns hold: a varied value is a column of its results."""
    if isinstance(value, list | tuple):
        for item in value:
            _check_storable(r, key, item)
    elif isinstance(value, dict):
        for item in value.values():
            _check_storable(r, key, item)
    elif (isinstance(value, int) and not isinstance(value, bool)
          and not INT64_MIN <= value <= INT64_MAX):
        raise r.error(key, f"value {show_value(value)} is outside the 64-bit integers "
                           "(-2**63 … 2**63 − 1) a sweep stores; write a larger number as a "
                           "float (1e20)")


def _value_label(value: Any) -> str:
    """``value`` as canonical text, equal numbers alike (``1`` and ``1.0``), lists and tables
    as JSON: what makes two grid values the same coordinate."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        return repr(value)
    return json.dumps(value, sort_keys=True, default=str)


def _listed_values(r: Reader, key: str) -> tuple[Any, ...]:
    raw = r.raw(key)
    if isinstance(raw, list):
        if not raw:
            raise r.error(key, "needs at least one value")
        return tuple(raw)
    if isinstance(raw, dict):
        if not {"start", "stop"} & set(raw) and all(isinstance(v, list | dict)
                                                    for v in raw.values()):
            # controller.beta = [...] unquoted: TOML reads a table "controller" of keys
            inner = next(iter(raw), "KEY")
            raise r.error(key, f"is a table ({key}.{inner} = …), not values: a dotted "
                               f"scenario key is written in quotes, \"{key}.{inner}\" = …")
        sub = Reader(r.source, raw, r.key(f'"{key}"'))
        start = sub.number("start")
        stop = sub.number("stop")
        if sub.has("num"):
            num = sub.integer("num", minimum=1)
            sub.finish()
            _check_count(sub, "num", num)
            return decimal_range(start, stop, num=num)
        step = sub.number("step", positive=True)
        sub.finish()
        if stop < start:  # with num the values run downwards; a step is a distance upwards
            raise sub.error("stop", f"must be >= start ({start:g}) with a step (the values "
                                    f"start, start + step, … up to stop), got {stop:g}; for "
                                    "values running downwards give num")
        span = (stop - start) / step  # inf for start = -1e308, stop = 1e308
        _check_count(sub, "step", span + 1 if math.isfinite(span) else math.inf)
        count = math.floor(span + 1e-9) + 1
        return decimal_range(start, stop, step=step, count=max(count, 1))
    return (raw,)


def decimal_range(start: float, stop: float, *, num: int | None = None,
                  step: float | None = None, count: int = 0) -> tuple[float, ...]:
    """Grid values as their decimal text says: ``start + k (stop − start)/(num − 1)`` (or
    ``start + k step``) computed in decimal arithmetic from the numbers as written, then
    rounded once to the nearest float. So ``{ start = 0.5, stop = 1.0, num = 6 }`` gives
    0.8, not ``np.linspace``'s 0.7999999999999999, and ``load_grid(...).sel(beta=0.8)``
    finds it.

    Parameters
    ----------
    start, stop : float
        The ends (``stop`` is the last value with ``num``).
    num : int, optional
        Number of values, ends included.
    step : float, optional
        Spacing of ``count`` values from ``start`` (when ``num`` is not given).
    count : int
        Number of values with ``step``.

    Returns
    -------
    tuple of float
    """
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 40
        lo = Decimal(repr(float(start)))
        if num is not None:
            if num == 1:
                return (float(lo),)
            width = (Decimal(repr(float(stop))) - lo) / (num - 1)
            return tuple(float(lo + k * width) for k in range(num - 1)) + (float(stop),)
        inc = Decimal(repr(float(step or 0.0)))
        return tuple(float(lo + k * inc) for k in range(count))


def _random_spec(r: Reader, key: str) -> tuple[str, tuple[Any, ...]]:
    raw = r.raw(key)
    if not isinstance(raw, dict) or len(raw) != 1:
        raise r.error(key, f"must be one of {{ {' | '.join(f'{d} = [...]' for d in _DISTRIBUTIONS)} }}")
    (dist, args), = raw.items()
    if dist not in _DISTRIBUTIONS:
        raise r.error(key, f"unknown distribution {dist!r}; expected one of {', '.join(_DISTRIBUTIONS)}")
    if not isinstance(args, list) or (dist != "choice" and len(args) != 2) or not args:
        raise r.error(key, f"{dist} needs a list of {'values' if dist == 'choice' else 'two numbers'}")
    if dist == "choice":
        _check_storable(r, key, args)
    else:
        if not all(isinstance(a, int | float) and not isinstance(a, bool) for a in args):
            raise r.error(key, f"{dist} bounds must be numbers")
        if not all(math.isfinite(a) for a in args) or not math.isfinite(args[1] - args[0]):
            raise r.error(key, f"{dist} needs finite numbers whose difference is finite, got "
                               f"{show_value(args)}")
        if dist == "integers":
            _integer_bounds(r, key, args)
        if dist in ("uniform", "loguniform", "integers") and args[1] < args[0]:
            raise r.error(key, f"{dist} needs low <= high")
        if dist == "loguniform" and args[0] <= 0:
            raise r.error(key, "loguniform needs positive bounds")
        if dist == "normal" and args[1] < 0:
            raise r.error(key, "normal needs a standard deviation >= 0")
    return dist, tuple(args)


INTEGER_BOUND = 2**53
"""Largest magnitude of an ``integers`` bound (every integer up to it is exact as a float,
and NumPy draws it as an int64)."""


def _integer_bounds(r: Reader, key: str, args: Sequence[Any]) -> None:
    """Refuse ``integers`` bounds that are not whole numbers of at most :data:`INTEGER_BOUND`."""
    for a in args:
        if not float(a).is_integer():
            raise r.error(key, f"integers needs whole-number bounds, got {show_value(a)}")
        if abs(a) > INTEGER_BOUND:
            raise r.error(key, f"integers bound {show_value(a)} is beyond ±2**53 (the largest "
                               "whole numbers drawn exactly)")


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (every point is checked against the scenario rules;
    above :data:`CHECK_ALL_POINTS` points, a cover now and each point before it runs).

    Parameters
    ----------
    path : str or path
        The sweep TOML file.

    Raises
    ------
    ScenarioError
        Naming the file, the key and the reason.
    PlatoonlabInputError
        ``path`` is not a path (``None``, a number).
    """
    require_path(path, "load_sweep", "path")
    source = str(path)
    require_file_name(source, "sweep file")
    p = Path(path)
    if input_problem(p) == "no such file":
        raise ScenarioError(source, "", "no such sweep file")
    text = read_input_text(p, source)
    data = parse_toml(text, source)
    top = Reader(source, data)
    base_name = top.path("base")
    base_path = Path(base_name)
    if not base_path.is_absolute() and (p.parent / base_path).is_file():
        base_name = str(p.parent / base_path)
    try:
        base = load_scenario(base_name)
    except ScenarioError as exc:
        raise ScenarioError(source, "base", str(exc)) from None

    gr = top.table("grid")
    grid = tuple((key, _grid_values(gr, key)) for key in list(gr.data))
    rr = top.table("random")
    samples = rr.integer("samples", 0, minimum=0)
    seed, options = _draw_seed(rr)
    design = rr.string("design", "random", choices=DESIGNS)
    random = tuple((key, *_random_spec(rr, key)) for key in list(rr.data)
                   if key not in options)
    if random and samples == 0:
        raise rr.error("samples", "must be >= 1 when distributions are given")
    if random and design == "sobol" and samples & (samples - 1):
        raise rr.error("samples", f"must be a power of 2 for design = \"sobol\" (got {samples}; "
                                  f"a Sobol' design is balanced only then; or use \"lhs\")")
    if random:
        _check_count(rr, "samples", samples)
    total = math.prod(len(v) for _, v in grid) * (samples if random else 1)
    if grid:
        _check_count(gr, grid[0][0], total)
    opts = top.table("options")
    batch_size = opts.integer("batch_size", 64, minimum=1)
    output_step = opts.number("output_step", 0.05, positive=True)
    opts.finish()
    top.finish()
    keys = [k for k, _ in grid] + [k for k, _, _ in random]
    if len(set(keys)) != len(keys):
        raise ScenarioError(source, "grid", "a key is both in [grid] and [random]")
    if not keys:
        raise ScenarioError(source, "grid", "nothing to vary: give [grid] or [random] keys")
    spec = SweepSpec(source, text, base, grid, random, samples if random else 1, seed,
                     batch_size, output_step, design)
    _check_points(spec)
    return spec


def _check_points(spec: SweepSpec) -> None:
    """Build the points' scenarios and estimate their runs, so that a bad value or a run too
    large for the limits (:mod:`platoonlab.scenarios._budget`) is reported before any run:
    every point of a sweep of at most :data:`CHECK_ALL_POINTS`, else :func:`cover`. The
    warnings of the points' scenarios are given once each after every check passed (a
    refused sweep gets its one line of error only).

    A sweep that :func:`~platoonlab.sweep.run` would run on Dask by default is checked in a
    forked child while this process imports ``dask.distributed``
    (:func:`~platoonlab.sweep._forked.result_meanwhile`: the same scenarios, warnings and
    errors, on the second core)."""
    kept, caught = result_meanwhile(lambda: _checked_points(spec),
                                    meanwhile=lambda: _prepare_engine(spec))
    spec._checked.update(kept)
    for message in dict.fromkeys(str(w[0]) for w in caught):
        first = next(w for w in caught if str(w[0]) == message)
        warnings.warn_explicit(*first)


Caught = list[tuple[Warning, type[Warning], str, int]]
"""Recorded warnings: (message, category, file name, line), as ``warnings.warn_explicit``
takes them."""


def _checked_points(spec: SweepSpec) -> tuple[dict[int, Scenario], Caught]:
    """The checks of :func:`_check_points`: the scenarios kept for the tasks (by point index)
    and the warnings the checks gave."""
    kept: dict[int, Scenario] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if spec.checked_upfront:
            kept = _keep_checked(spec)
        else:
            spec.check(spec.iter_points(cover(spec)))
    return kept, [(w.message if isinstance(w.message, Warning) else w.category(w.message),
                   w.category, w.filename, w.lineno) for w in caught]


def _prepare_engine(spec: SweepSpec) -> None:
    """Import ``dask.distributed`` if :func:`~platoonlab.sweep.run` would run ``spec`` on Dask
    when given no scheduler and no workers (its points cost more than
    :data:`~platoonlab.sweep._cost.IN_PROCESS_MAX_COST`)."""
    if todo_cost(spec, range(spec.n_points), IN_PROCESS_MAX_COST) > IN_PROCESS_MAX_COST:
        import dask.distributed  # noqa: F401


KEEP_VEHICLES = 1_000_000
"""Most vehicles (leaders and followers, summed over the points) whose checked scenarios
:func:`load_sweep` keeps for the tasks (about 60 bytes of memory each: 60 MB); the scenarios
of the points beyond are let go and built again when their task is handed out."""


def _keep_checked(spec: SweepSpec) -> dict[int, Scenario]:
    """Check every point; the scenarios for the tasks, up to :data:`KEEP_VEHICLES`."""
    kept = {}
    room = KEEP_VEHICLES
    for index, scenario in enumerate(spec._iter_checked(spec.iter_points())):
        room -= scenario.n_followers + 1
        if room >= 0:
            kept[index] = scenario
    return kept


def cover(spec: SweepSpec, limit: int = CHECK_ALL_POINTS) -> list[int]:
    """Indices of points that take every grid value of every key (the other keys at their
    first value) and each ``[random]`` key's smallest and largest draw (or every ``choice``
    value), and the last point; at most ``limit`` of them, evenly spread."""
    lengths = [len(v) for _, v in spec.grid]
    strides = [math.prod(lengths[j + 1:]) * spec.samples for j in range(len(lengths))]
    chosen = {0, spec.n_points - 1}
    for stride, length in zip(strides, lengths, strict=True):
        chosen.update(k * stride for k in range(length))
    for (_key, dist, _args), column in zip(spec.random, spec._draw_columns, strict=True):
        if dist == "choice":
            first = {repr(v): i for i, v in reversed(list(enumerate(column)))}
            chosen.update(first.values())
        else:
            values = np.asarray(column, dtype=float)
            chosen.update((int(np.argmin(values)), int(np.argmax(values))))
    ordered = sorted(chosen)
    if len(ordered) > limit:
        picks = np.unique(np.linspace(0, len(ordered) - 1, limit).round().astype(int))
        ordered = [ordered[i] for i in picks]
    return ordered


def _point_error(spec: SweepSpec, point: Point, section: dict[str, str],
                 exc: PlatoonlabInputError) -> ScenarioError:
    """The sweep file's error for a point whose scenario or run is refused: it names the
    varied key at fault (the first varied key if the fault is elsewhere)."""
    bad = ", ".join(f"{k} = {show_value(v)}" for k, v in point.params)
    key, reason = ((exc.key, exc.reason) if isinstance(exc, ScenarioError)
                   else ("", str(exc)))
    if key == "options.output_step":
        return ScenarioError(spec.source, key, f"point {point.index} ({bad}): {reason}")
    named = key if key in section else point.params[0][0]
    also = f"{key}: " if key else ""
    return ScenarioError(spec.source, f'{section[named]}."{named}"',
                         f"point {point.index} ({bad}) is not a valid scenario: {also}{reason}")
