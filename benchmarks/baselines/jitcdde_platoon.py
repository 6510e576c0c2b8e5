"""The platoonlab closed loop written independently for jitcdde (baseline and cross-check).

The model is rebuilt here from the scenario's *physical* description (vehicle parameters,
gains, topology weights, initial state), not from platoonlab's compiled kernel arrays, so an
agreement with :func:`platoonlab.simulate` is a genuine cross-check of the equations:

* vehicle (Yang et al. 2019, eq. 8): ``ẋ = v``, ``a = ξ − g sinθ − d_m/m − (k_a/m)(v+w)|v+w|``,
  ``ξ̇ = −ξ/μ + α/(m μ)``;
* throttle (eq. 10, nominal parameters): ``α = m̂ μ̂ u + m̂ ξ̂ + 2 k̂_a μ̂ |v+ŵ| a`` with
  ``ξ̂ = a + ĝ sinθ̂ + d̂_m/m̂ + (k̂_a/m̂)(v+ŵ)|v+ŵ|``;
* consensus law (eq. 13/14): ``u_i = −Σ_j W_ij [k_x (X_i − X_j) + k_v (v_i − v_j) +
  k_a (a_i − a_j)]`` on the states at ``t − τ`` (own states too if ``delay.states = "all"``),
  ``X_j = x_j + s_j``, ``W = Topology.full_weights()`` (column 0 = pin to the leader); the
  leader has ``u = 0``.

History: constant, equal to the initial state (platoonlab's default ``leader_history =
"hold"``). jitcdde's first step would otherwise use the past's derivative (0) as ``k_1``; the
initial discontinuity is handled with :meth:`jitcdde.jitcdde.adjust_diff` (the history is then
constant except on ``[−ε, 0]``, ``ε = 1e-4·τ``) followed by steps that land on the propagated
discontinuities ``kτ`` (k = 1..5), as platoonlab does. (jitcdde 1.8.3's own
``step_on_discontinuities(propagations=p)`` lands on τ, 3τ, 6τ, … for p > 1 because it adds each
cumulative propagation to the *current* time, so it is not used.)

jitcdde integrates with the Bogacki–Shampine 3(2) pair and cubic Hermite history (order 3);
platoonlab with Dormand–Prince 5(4) and its order-4 continuous extension.

Complete graphs (and any graph whose follower columns are constant off the diagonal) are
written with shared sums as jitcdde *helpers*, ``Σ_j W_ij Z_j = S − c_i Z_i`` — the same
arithmetic a careful jitcdde user would write; other graphs are written edge by edge.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

GRAVITY = 9.81

DEFAULT_CACHE = os.path.join(tempfile.gettempdir(), "platoonlab-jitcdde-cache")


@dataclass
class PlatoonModel:
    """Numbers of the closed loop, extracted from a scenario (SI units)."""

    n: int  # vehicles incl. leader
    mass: np.ndarray
    aero: np.ndarray  # k_a = ρ A C_d / 2
    mech: np.ndarray
    sing: np.ndarray
    wind: np.ndarray
    mu: np.ndarray
    nmass: np.ndarray
    naero: np.ndarray
    nmech: np.ndarray
    nsing: np.ndarray
    nwind: np.ndarray
    nmu: np.ndarray
    weights: np.ndarray  # (n-1, n), column 0 the pins
    kx: float
    kv: float
    ka: float
    offsets: np.ndarray  # s_j
    y0: np.ndarray
    tau: float | None  # constant delay, or None for the vanishing τ(t) = amp |sin(ω t)|
    sine: tuple[float, float] | None = None  # (amplitude, ω) of a sine delay
    self_delayed: bool = True

    def key(self) -> str:
        """Content hash (cache key of the compiled module)."""
        h = hashlib.sha256()
        for name in ("mass", "aero", "mech", "sing", "wind", "mu", "nmass", "naero", "nmech",
                     "nsing", "nwind", "nmu", "weights", "offsets"):
            h.update(np.ascontiguousarray(getattr(self, name), dtype=float).tobytes())
        h.update(repr((self.n, self.kx, self.kv, self.ka, self.tau, self.sine,
                       self.self_delayed, VERSION)).encode())
        return h.hexdigest()[:16]


VERSION = 3  # bump when the generated equations change


def _vehicle_arrays(vehicles: Any) -> dict[str, np.ndarray]:
    out: dict[str, list[float]] = {k: [] for k in ("mass", "aero", "mech", "sing", "wind", "mu")}
    for p in vehicles:
        etc = p.engine_time_constant
        if len(etc.values) != 1:
            raise NotImplementedError("jitcdde baseline: speed-dependent μ(v) not implemented")
        out["mass"].append(p.mass)
        out["aero"].append(0.5 * p.air_density * p.frontal_area * p.drag_coefficient)
        out["mech"].append(p.mechanical_drag)
        out["sing"].append(math.sin(p.grade))
        out["wind"].append(p.wind_speed)
        out["mu"].append(etc.values[0])
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def model_from_scenario(sc: Any) -> PlatoonModel:
    """Extract the closed loop of ``sc`` (a :class:`platoonlab.Scenario`)."""
    if getattr(sc, "leader_history", "hold") != "hold":
        raise NotImplementedError("jitcdde baseline: only leader_history = 'hold'")
    if len(sc.leader.jerk_times):
        raise NotImplementedError("jitcdde baseline: leader jerk profiles not implemented")
    if sc.controller.kind != "consensus":
        raise NotImplementedError("jitcdde baseline: only the consensus controller")
    vehicles = (sc.vehicle, *sc.followers.vehicles)
    nominal = vehicles if sc.nominal is None else tuple(sc.nominal for _ in vehicles)
    tv = _vehicle_arrays(vehicles)
    nv = _vehicle_arrays(nominal)
    n = len(vehicles)
    lengths = np.array([p.length for p in vehicles])
    offsets = np.concatenate([[0.0], np.cumsum(sc.spacing_gap + lengths[:-1])])
    x0 = np.array([sc.leader.position, *sc.followers.positions], dtype=float)
    v0 = np.array([sc.leader.speed, *sc.followers.speeds], dtype=float)
    a0 = np.array([sc.leader.acceleration, *sc.followers.accelerations], dtype=float)
    rel = v0 + tv["wind"]
    xi0 = a0 + GRAVITY * tv["sing"] + tv["mech"] / tv["mass"] + tv["aero"] / tv["mass"] * rel * np.abs(rel)
    weights = np.asarray(sc.build_topology().full_weights(), dtype=float)
    delay = sc.delay
    tau: float | None = None
    sine = None
    if delay.kind == "constant":
        tau = float(delay.param("value"))
    elif delay.kind == "sine":
        sine = (float(delay.param("amplitude")), float(delay.param("omega")))
    else:
        raise NotImplementedError(f"jitcdde baseline: delay kind {delay.kind!r}")
    c = sc.controller
    return PlatoonModel(
        n=n, mass=tv["mass"], aero=tv["aero"], mech=tv["mech"], sing=tv["sing"],
        wind=tv["wind"], mu=tv["mu"], nmass=nv["mass"], naero=nv["aero"], nmech=nv["mech"],
        nsing=nv["sing"], nwind=nv["wind"], nmu=nv["mu"], weights=weights,
        kx=float(c.position_gain), kv=float(c.speed_gain), ka=float(c.acceleration_gain),
        offsets=offsets, y0=np.concatenate([x0, v0, xi0]), tau=tau, sine=sine,
        self_delayed=delay.states == "all",
    )


def _column_uniform(weights: np.ndarray) -> np.ndarray | None:
    """``c`` with W_ij = c_j for all followers i ≠ j and W_ii = 0, or None."""
    _nf, n = weights.shape
    c = np.zeros(n)
    for j in range(n):
        col = [weights[i - 1, j] for i in range(1, n) if i != j]
        if j >= 1 and weights[j - 1, j] != 0.0:
            return None
        if col and any(w != col[0] for w in col):
            return None
        c[j] = col[0] if col else 0.0
    return c


def equations(m: PlatoonModel, aggregate: str = "auto") -> tuple[list[Any], list[Any], Any]:
    """symengine right-hand side, helpers and the delay expression.

    ``aggregate``: "auto" (shared sums when the graph allows), "sums", or "edges".
    """
    import symengine
    from jitcdde import t, y

    n = m.n
    if m.tau is not None:
        tau = float(m.tau)
    else:
        amp, om = m.sine
        tau = amp * symengine.Abs(symengine.sin(om * t))

    def res(v: Any, j: int, nominal: bool) -> Any:
        if nominal:
            mass, aero, mech, sing, wind = m.nmass, m.naero, m.nmech, m.nsing, m.nwind
        else:
            mass, aero, mech, sing, wind = m.mass, m.aero, m.mech, m.sing, m.wind
        rel = v + float(wind[j])
        return (GRAVITY * float(sing[j]) + float(mech[j]) / float(mass[j])
                + float(aero[j]) / float(mass[j]) * rel * symengine.Abs(rel))

    # Only the three shared sums are jitcdde helpers: jitcxde_common's helper sorting is
    # recursive and quadratic (RecursionError beyond a few hundred helpers), so per-vehicle
    # quantities are inlined and left to the C compiler's common-subexpression elimination.
    helpers: list[tuple[Any, Any]] = []
    a_now = [y(2 * n + j) - res(y(n + j), j, False) for j in range(n)]
    xd = [y(j, t - tau) + float(m.offsets[j]) for j in range(n)]
    vd = [y(n + j, t - tau) for j in range(n)]
    ad = [y(2 * n + j, t - tau) - res(y(n + j, t - tau), j, False) for j in range(n)]

    W = m.weights
    cols = _column_uniform(W) if aggregate in ("auto", "sums") else None
    if aggregate == "sums" and cols is None:
        raise ValueError("aggregate='sums' needs column-uniform weights (e.g. complete graph)")
    if cols is not None:
        sx, sv, sa = (symengine.Symbol(s) for s in ("Sx", "Sv", "Sa"))
        nz = [j for j in range(n) if cols[j] != 0.0]
        helpers.append((sx, symengine.Add(*[float(cols[j]) * xd[j] for j in nz])))
        helpers.append((sv, symengine.Add(*[float(cols[j]) * vd[j] for j in nz])))
        helpers.append((sa, symengine.Add(*[float(cols[j]) * ad[j] for j in nz])))

    u: list[Any] = [symengine.Integer(0)]
    for i in range(1, n):
        if m.self_delayed:
            xi_, vi_, ai_ = xd[i], vd[i], ad[i]
        else:
            xi_, vi_, ai_ = y(i) + float(m.offsets[i]), y(n + i), a_now[i]
        row = W[i - 1]
        deg = float(row.sum())
        if cols is not None:
            ci = float(cols[i])
            ex = deg * xi_ - (sx - ci * xd[i])
            ev = deg * vi_ - (sv - ci * vd[i])
            ea = deg * ai_ - (sa - ci * ad[i])
            u.append(-(m.kx * ex + m.kv * ev + m.ka * ea))
        else:
            terms = []
            for j in np.flatnonzero(row):
                w = float(row[j])
                terms.append(w * (m.kx * (xi_ - xd[j]) + m.kv * (vi_ - vd[j])
                                  + m.ka * (ai_ - ad[j])))
            u.append(-symengine.Add(*terms))

    f: list[Any] = [y(n + j) for j in range(n)]
    f += [a_now[j] for j in range(n)]
    for j in range(n):
        v = y(n + j)
        mu_hat = float(m.nmu[j])
        xi_hat = a_now[j] + res(v, j, True)
        rel_hat = v + float(m.nwind[j])
        alpha = (float(m.nmass[j]) * mu_hat * u[j] + float(m.nmass[j]) * xi_hat
                 + 2.0 * float(m.naero[j]) * mu_hat * symengine.Abs(rel_hat) * a_now[j])
        mu = float(m.mu[j])
        f.append(-y(2 * n + j) / mu + alpha / (float(m.mass[j]) * mu))
    return f, helpers, tau


@dataclass
class Built:
    """A ready jitcdde integrator factory."""

    model: PlatoonModel
    path: str
    compile_seconds: float  # 0.0 when loaded from the cache
    load_seconds: float
    cached: bool
    aggregate: str
    extra: dict[str, Any] = field(default_factory=dict)

    def new(self) -> Any:
        """A fresh jitcdde instance using the compiled module."""
        from jitcdde import jitcdde

        m = self.model
        max_delay = m.tau if m.tau is not None else m.sine[0]
        delays = [0.0, m.tau] if m.tau is not None else None
        return jitcdde(n=3 * m.n, module_location=self.path, delays=delays,
                       max_delay=max_delay, verbose=False)


def build(sc_or_model: Any, *, cache_dir: str | None = DEFAULT_CACHE, force: bool = False,
          aggregate: str = "auto", omp: bool = False) -> Built:
    """Generate and compile (or load from ``cache_dir``) the jitcdde module of a scenario."""
    from jitcdde import jitcdde

    m = sc_or_model if isinstance(sc_or_model, PlatoonModel) else model_from_scenario(sc_or_model)
    cache_dir = cache_dir or tempfile.mkdtemp(prefix="platoonlab-jitcdde-")
    os.makedirs(cache_dir, exist_ok=True)
    name = f"platoon_n{m.n - 1}_{aggregate}_{m.key()}_mod"
    path = os.path.join(cache_dir, name + ".so")
    if os.path.exists(path) and not force:
        t0 = time.perf_counter()
        b = Built(m, path, 0.0, 0.0, True, aggregate)
        b.new()
        b.load_seconds = time.perf_counter() - t0
        return b
    t0 = time.perf_counter()
    f, helpers, tau = equations(m, aggregate)
    max_delay = m.tau if m.tau is not None else m.sine[0]
    delays = [0.0, m.tau] if m.tau is not None else [0.0, tau]
    dde = jitcdde(f, helpers=helpers, n=3 * m.n, delays=delays, max_delay=max_delay,
                  automatic_anchor_helpers=m.tau is not None, verbose=False)
    t_gen = time.perf_counter() - t0
    with warnings.catch_warnings():  # setuptools' notes about the caller's pyproject.toml
        warnings.simplefilter("ignore")
        dde.compile_C(simplify=False, do_cse=False, omp=omp, verbose=False, modulename=name)
    # jitcdde's save_compiled() would compile a second time when given a file name; copy the
    # module it just built instead (the file name must stay the module name).
    from jitcxde_common.modules import get_module_path

    source = get_module_path(dde._modulename, dde._tmpfile())
    staging = path + f".{os.getpid()}.tmp"
    shutil.copyfile(source, staging)
    os.replace(staging, path)  # atomic publish into the cache
    elapsed = time.perf_counter() - t0
    return Built(m, path, elapsed, 0.0, False, aggregate, {"symbolic_seconds": t_gen})


@dataclass
class JitcddeResult:
    time: np.ndarray
    position: np.ndarray  # (time, vehicle)
    speed: np.ndarray
    acceleration: np.ndarray
    n_steps: int
    seconds: float
    status: str = "ok"
    message: str = ""


def integrate(built: Built, t_out: np.ndarray, *, rtol: float = 1e-9, atol: float = 1e-9,
              n_breakpoints: int = 5, shift_ratio: float = 1e-4, min_step: float = 1e-10,
              max_step: float = 10.0, first_step: float = 1e-3) -> JitcddeResult:
    """Integrate from 0 to ``t_out[-1]`` and sample at ``t_out`` (s).

    Constant delay: steps land on kτ, k = 1..``n_breakpoints``. Sine delay: no breakpoints
    (jitcdde cannot determine them for a time-dependent delay).
    """
    m = built.model
    n = m.n
    t_start = time.perf_counter()
    dde = built.new()
    dde.constant_past(m.y0, time=0.0)
    dde.set_integration_parameters(atol=atol, rtol=rtol, first_step=first_step,
                                   min_step=min_step, max_step=max_step)
    dde.adjust_diff(shift_ratio=shift_ratio)
    D = dde.DDE
    t_end = float(t_out[-1])
    bps = [k * m.tau for k in range(1, n_breakpoints + 1)] if m.tau is not None else []
    bps = [b for b in bps if b < t_end] + [t_end]
    out = np.full((t_out.size, 3 * n), np.nan)
    k_out = 0
    while k_out < t_out.size and t_out[k_out] <= 0.0:
        out[k_out] = m.y0
        k_out += 1
    n_steps = 0
    t_now = 0.0
    status, message = "ok", ""
    try:
        for target in bps:
            while t_now < target - 1e-12 * max(1.0, target):
                h = dde.dt
                lands = t_now + h >= target - 1e-12 * max(1.0, target)
                if lands:
                    h = target - t_now
                if dde.try_single_step(h):
                    D.accept_step()
                    n_steps += 1
                    t_now = target if lands else D.get_t()
                    while k_out < t_out.size and t_out[k_out] <= t_now * (1 + 1e-14) + 1e-14:
                        out[k_out] = D.get_recent_state(float(t_out[k_out]))
                        k_out += 1
                    if n_steps % 64 == 0:
                        D.forget(dde.max_delay)
    except Exception as exc:  # UnsuccessfulIntegration and friends: report, don't hide
        status, message = type(exc).__name__, str(exc).strip().splitlines()[0]
    seconds = time.perf_counter() - t_start
    x, v, xi = out[:, :n], out[:, n:2 * n], out[:, 2 * n:]
    rel = v + m.wind
    acc = xi - (GRAVITY * m.sing + m.mech / m.mass + m.aero / m.mass * rel * np.abs(rel))
    return JitcddeResult(np.asarray(t_out, float), x, v, acc, n_steps, seconds, status, message)


def simulate(sc: Any, t_out: np.ndarray, *, rtol: float = 1e-9, atol: float = 1e-9,
             cache_dir: str | None = DEFAULT_CACHE, **kwargs: Any) -> JitcddeResult:
    """Convenience: build (cached) and integrate a scenario."""
    return integrate(build(sc, cache_dir=cache_dir), t_out, rtol=rtol, atol=atol, **kwargs)
