"""``platoonlab sumo SCENARIO [--out DIR] [--net straight|ring|FILE.net.xml] [--route EDGE …]
[--traffic FLOW] [--plot] [--netcdf] [--fcd] [--native] …``."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

log = logging.getLogger("platoonlab")

DEFAULT_OUT = "results/sumo"
"""``sumo``'s default ``--out`` (not ``simulate``'s: each command replaces only its own)."""

PROGRESS_STEPS = 10
"""The CLI notes the run's progress this many times (every tenth of the duration)."""


def add_sumo_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``sumo`` sub-command to ``subparsers`` (from ``add_subparsers``); returns it."""
    from platoonlab.cli._main import _add_plot_format

    p = subparsers.add_parser("sumo", help="run a scenario in SUMO (co-simulation)")
    p.add_argument("scenario", help="TOML path or built-in name")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT})")
    p.add_argument("--net", default="straight", metavar="NET",
                   help="the road: straight or ring (built in; default straight), or a SUMO "
                        ".net.xml file (with --route)")
    p.add_argument("--route", nargs="+", default=[], metavar="EDGE",
                   help="with --net FILE: the edges the platoon drives along, or one .rou.xml "
                        "whose first route it follows")
    p.add_argument("--ring-length", type=float, default=None, metavar="M",
                   help="length of the ring road, m (default 2000)")
    p.add_argument("--lanes", type=int, default=None,
                   help="lanes of the built-in road (default: 3 straight, 2 ring)")
    p.add_argument("--traffic", type=float, default=None, metavar="FLOW",
                   help="traffic on every lane but the platoon's, vehicles per hour per lane "
                        "(default: the scenario's [traffic] flow, else none)")
    p.add_argument("--gui", action="store_true", help="open sumo-gui (implies --traci)")
    p.add_argument("--traci", action="store_true",
                   help="TraCI connection on loopback to a sumo process instead of libsumo")
    p.add_argument("--step", type=float, default=0.01, help="SUMO step length, s (0.01)")
    p.add_argument("--seed", type=int, default=42, help="SUMO random seed (42)")
    p.add_argument("--native", action="store_true",
                   help="SUMO's own CC controller (Plexe's ACC/CACC/PLOEG/CONSENSUS/FLATBED) "
                        "computes the followers' law, fed platoonlab's received data")
    p.add_argument("--plot", action="store_true",
                   help="also write the figures of simulate --plot (positions, gaps, speeds, "
                        "accelerations, spacing errors)")
    _add_plot_format(p, "; implies --plot")
    p.add_argument("--netcdf", action="store_true", help="also write trajectories.nc")
    p.add_argument("--fcd", action="store_true",
                   help="also write SUMO's floating-car data of every vehicle (fcd.xml)")
    p.set_defaults(func=cli_sumo)
    return p


def _progress(duration: float) -> Any:
    """A progress callback noting every tenth of ``duration`` (s) on the logger."""
    marks = iter([duration * k / PROGRESS_STEPS for k in range(1, PROGRESS_STEPS)])
    state = {"next": next(marks, math.inf)}

    def note(t: float) -> None:
        if t >= state["next"]:
            log.info("sumo: %.0f of %.0f s simulated", t, duration)
            while t >= state["next"]:
                state["next"] = next(marks, math.inf)

    return note


def cli_sumo(args: argparse.Namespace) -> int:
    """Run the ``sumo`` sub-command; 0 ok, 1 a collision (with a platoon vehicle or a cut-in
    vehicle) or divergence. Input errors raise :class:`~platoonlab.errors.PlatoonlabInputError`
    (the CLI's exit code 2); nothing is left in ``--out`` unless the run completes."""
    import platoonlab
    from platoonlab._outdir import claim_output
    from platoonlab.sumo._run import run_sumo

    _check_options(args)
    out = Path(args.out)
    plot = args.plot or getattr(args, "plot_format", None) is not None
    figures: list[Path] = []
    with claim_output(args.out, "sumo") as output:  # --out is refused before the run
        scenario = platoonlab.load_scenario(args.scenario)
        backend = "traci" if (args.traci or args.gui) else "libsumo"
        with output.staged() as stage:  # written whole, replacing only an earlier sumo run
            run = run_sumo(scenario, step=args.step, traffic=args.traffic, lanes=args.lanes,
                           seed=args.seed, backend=backend, gui=args.gui, native=args.native,
                           network=_road(args), route=tuple(args.route),
                           fcd=stage / "fcd.xml" if args.fcd else None,
                           progress=_progress(scenario.duration))
            run.write(stage)
            if args.netcdf:
                run.result.to_netcdf(stage / "trajectories.nc")
            if plot:
                from platoonlab.cli._main import SIGNAL_FILES, _figure_style
                from platoonlab.plotting import save_signal_figures

                with _figure_style(args):
                    figures = save_signal_figures(run.result, stage, names=SIGNAL_FILES,
                                                  titles=args.titles,
                                                  signals=tuple(SIGNAL_FILES),
                                                  plot_format=args.plot_format or "png")
    for path in figures:
        log.info("wrote %s", out / Path(path).name)
    _report(scenario, run, args, out)
    result = run.result
    return 0 if result.status == "ok" and not run.collided_with_traffic else 1


SUMO_MAX_SEED = 2**31 - 1
"""Largest ``--seed`` SUMO takes (its option is a C ``int``)."""


def _check_options(args: argparse.Namespace) -> None:
    """Refuse, naming the option, a ``--step``, ``--traffic`` or ``--seed`` SUMO cannot take
    and a ``--route`` without a network file (it would be ignored)."""
    from platoonlab.scenarios._tables.traffic import MAX_TRAFFIC_FLOW
    from platoonlab.sumo._cosim import step_problem
    from platoonlab.sumo._errors import SumoError
    from platoonlab.sumo._network import MAX_LANES, NETWORKS

    problem = step_problem(args.step)
    if problem is not None:
        raise SumoError(f"sumo: --step {problem}, got {args.step!r}")
    if args.traffic is not None and not 0 <= args.traffic <= MAX_TRAFFIC_FLOW:
        raise SumoError(f"sumo: --traffic must be in 0..{MAX_TRAFFIC_FLOW:g} vehicles/h/lane, "
                        f"got {args.traffic!r}")
    if args.lanes is not None and not 1 <= args.lanes <= MAX_LANES:
        raise SumoError(f"sumo: --lanes must be in 1..{MAX_LANES}, got {args.lanes}")
    if not 0 <= args.seed <= SUMO_MAX_SEED:
        raise SumoError(f"sumo: --seed must be in 0..{SUMO_MAX_SEED} (SUMO's range), "
                        f"got {args.seed}")
    if args.route and args.net in NETWORKS:
        raise SumoError(f"sumo: --route applies to a network file (--net FILE.net.xml), not "
                        f"--net {args.net}")


def _road(args: argparse.Namespace) -> Any:
    """``--net`` with ``--ring-length``: the network argument of ``run_sumo``."""
    from platoonlab.sumo._network import RingRoad

    if args.ring_length is None:
        return args.net
    if args.net != "ring":
        from platoonlab.sumo._errors import SumoError

        raise SumoError(f"sumo: --ring-length applies to --net ring, not --net {args.net}")
    return RingRoad(args.ring_length)


def _report(scenario: Any, run: Any, args: argparse.Namespace, out: Path) -> None:
    """The run's summary lines on stdout."""
    result = run.result
    m = result.metrics
    info = run.info
    law = f", SUMO's {info['native']['controller']}" if args.native else ""
    print(f"{scenario.name} in SUMO ({info['backend']}{law}, {Path(info['network']).name} "
          f"road, step {args.step:g} s): {result.status}"
          + (f" ({result.divergence_reason})" if result.diverged_time is not None else ""))
    for c in result.collisions[:5]:
        print(f"  collision: vehicles {c.front}-{c.rear} at t = {c.time:.3f} s")
    print(f"  final max |spacing error| {m.final_max_abs_spacing_error:.3g} m, "
          f"min gap {m.min_gap:.3f} m; real-time factor {info['real_time_factor']:.0f}")
    traffic = info["traffic"]
    if traffic["flow_veh_per_h_per_lane"] or run.cut_ins:
        print(f"  traffic: {traffic['flow_veh_per_h_per_lane']:g} veh/h per lane "
              f"({traffic['model']}), {info['background_vehicles']} vehicles entered")
    for c in run.cut_ins:
        if c.entry_time is None:
            print(f"  cut-in {c.vehicle} behind vehicle {c.behind}: did not enter ({c.note})")
            continue
        ttc = f"{c.min_ttc:.2f} s" if c.min_ttc is not None and math.isfinite(c.min_ttc) \
            else "never closing"
        print(f"  cut-in {c.vehicle} ({c.model}) behind vehicle {c.behind} at "
              f"t = {c.entry_time:.2f} s: follower {c.follower}'s min radar gap "
              f"{c.min_gap_behind:.2f} m, min time to collision {ttc}, max deceleration "
              f"{c.max_follower_deceleration:.2f} m/s²"
              + (" — COLLISION" if c.collided else ""))
    e = run.emissions
    print(f"  platoon fuel {e['platoon_fuel_g']:.1f} g, CO2 {e['platoon_co2_g']:.1f} g "
          f"(SUMO {e['vehicles'][0]['emission_class']})")
    print(f"  wrote {out / 'summary.json'}, {out / 'trajectories.csv'}"
          + (f", {out / 'trajectories.nc'}" if args.netcdf else "")
          + (f", {out / 'fcd.xml'}" if args.fcd else ""))
