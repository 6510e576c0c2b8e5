"""``platoonlab`` command line: scenarios, simulate, certify, compare, design, sweep, sumo,
reproduce.

Exit codes: 0 success, 1 the run ended in collision or divergence (``design``: no design
meets the requirements), 2 bad input (one line on
stderr naming the file, the key and the reason), 130 interrupted.

Results (summaries, JSON, the paths written) go to stdout; notes on what is being done go to
the ``platoonlab`` logger, on stderr: INFO by default, DEBUG with ``-v``, warnings only with
``-q``. Python's warnings are shown there too, one line each (``platoonlab: warning: ...``),
each distinct message once. A failure to write stdout (a closed pipe, a full disk) is one
line and exit code 2, like a file that cannot be written, saying whether ``--out`` was
already complete.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import shutil
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import platoonlab
from platoonlab._args import first_repeated
from platoonlab._io import write_json
from platoonlab._outdir import (
    RUN_MARKER,
    InPlaceFiles,
    claim_output,
    output_lock,
    resolve_out,
)
from platoonlab.cli._console import (
    StdoutError,
    ascii_safe_streams,
    guarded_stdout,
    warnings_as_lines,
)
from platoonlab.cli._signals import EXIT_TERMINATED, Termination, terminate_as_interrupt
from platoonlab.errors import ClusterStartError, PlatoonlabInputError

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

DEFAULT_OUT = {"simulate": "results/simulate", "sweep": "results/sweep",
               "reproduce": "results/reproduce"}
"""Each command's default ``--out``: its own directory, none inside another's (a command
replaces only what it wrote, ``docs/reliability.md``); ``sumo``'s is
:data:`platoonlab.sumo._cli.DEFAULT_OUT` (``results/sumo``)."""

PLOT_FORMATS = ("png", "pdf", "svg")
"""Values of ``--plot-format`` (``simulate``, ``certify``, ``design``, ``sweep``,
``reproduce``)."""
FONTS = ("sans-serif", "serif")
"""Values of ``--font`` (``platoonlab.plotting.FONTS``)."""
SIGNAL_FILES = {"position": "positions.png", "gap": "gaps.png", "speed": "speeds.png",
                "acceleration": "accelerations.png", "spacing_error": "spacing_errors.png"}
"""The figures of ``simulate --plot``, by signal (their extension set by ``--plot-format``)."""
MAX_COLLISIONS_LISTED = 5
"""``simulate`` lists this many collisions, then says how many more there are."""

DESCRIPTION = ("Vehicle platoons under communication delay: simulate scenarios, certify "
               "delay margins, run parameter sweeps and SUMO co-simulations, and reproduce "
               "the seed paper (Yang, Tang, Yan & Zhu, IJCAS 2019).")
"""The top-level help's description (plain text)."""

EPILOG = ("Run 'platoonlab COMMAND --help' for a command's options. Exit codes: 0 success, "
          "1 the run ended in collision or divergence (design: no design meets the "
          "requirements), 2 bad input, 130 interrupted.")

log = logging.getLogger("platoonlab")

CRITERION_NAMES = ("jensen", "wirtinger", "bessel-legendre", "theorem2")
"""Values of ``certify --criterion`` (``platoonlab.stability.CRITERIA``)."""
SWITCHING_CRITERIA = ("jensen", "wirtinger", "theorem2")
"""The criteria that ``--criterion`` also passes to the common test of a switching topology."""
SOLVER_HELP = "SDP solver of the LMIs: CLARABEL (default), SCS or MOSEK, if installed"
"""The help of ``certify/design --solver`` (checked by :func:`_sdp_solver`)."""
DEFAULT_TIME_LIMIT = 45.0
"""Default ``certify/design --time-limit`` (s): the LMI stage's budget
(``platoonlab.stability._scenario_certificate.DEFAULT_TIME_LIMIT``)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"platoonlab: error: {message}\n")


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from platoonlab.scenarios import builtin_description

    if args.show is not None:
        scenario = platoonlab.load_scenario(args.show)
        if args.show in platoonlab.builtin_names():
            print(f"# platoonlab scenarios --show {args.show}: "
                  f"{builtin_description(args.show)}")
        print(scenario.to_toml(), end="")
        return EXIT_OK
    for name in platoonlab.builtin_names():
        print(f"{name:24s} {builtin_description(name)}")
    return EXIT_OK


def _load(name_or_path: str, run: bool = False) -> platoonlab.Scenario:
    """The scenario (and, for a run, its limits) checked; nothing is said about it yet."""
    scenario = platoonlab.load_scenario(name_or_path)
    if run:  # refuse a run too large for the limits before saying anything about it
        from platoonlab.scenarios._budget import check_run

        check_run(scenario)
    return scenario


def _announce(scenario: platoonlab.Scenario) -> None:
    """The note that work starts, once every argument has been checked."""
    log.info("scenario %s: %d followers, %g s", scenario.name, scenario.n_followers,
             scenario.duration)


def _cmd_simulate(args: argparse.Namespace) -> int:
    with claim_output(args.out, "simulate") as output:  # --out is refused before the run
        scenario = _load(args.scenario, run=True)
        _announce(scenario)
        start = time.perf_counter()
        with _run_bar(args, f"{scenario.name}"):
            result = platoonlab.simulate(scenario)
        log.debug("simulated in %.2f s (%s, %d steps)", time.perf_counter() - start,
                  result.stats.method, result.stats.n_steps)
        with output.staged() as stage:
            write_json(stage / "summary.json", result.summary())
            result.to_csv(stage / "trajectories.csv")
            if args.netcdf:
                result.to_netcdf(stage / "trajectories.nc")
            if args.mat:
                result.to_mat(stage / "trajectories.mat")
            figures = []
            if args.plot or args.plot_format is not None:
                from platoonlab.plotting import save_signal_figures

                with _figure_style(args):
                    figures = save_signal_figures(result, stage, names=SIGNAL_FILES,
                                                  titles=args.titles,
                                                  signals=tuple(SIGNAL_FILES),
                                                  plot_format=args.plot_format or "png")
    out = Path(args.out)
    for path in figures:
        log.info("wrote %s", out / Path(path).name)
    m = result.metrics
    print(f"{scenario.name}: {result.status}"
          + (f" ({result.divergence_reason} at t = {result.diverged_time:.3f} s)"
             if result.diverged_time is not None else ""))
    for c in result.collisions[:MAX_COLLISIONS_LISTED]:
        print(f"  collision: vehicles {c.front}-{c.rear} at t = {c.time:.3f} s "
              f"(gap down to {c.min_gap:.3f} m)")
    if len(result.collisions) > MAX_COLLISIONS_LISTED:
        print(f"  … {len(result.collisions) - MAX_COLLISIONS_LISTED} more collisions "
              f"({len(result.collisions)} in all, every one in summary.json)")
    for warning in result.plausibility.warnings():
        print(f"  warning: {warning}")
    print(f"  final max |spacing error| {m.final_max_abs_spacing_error:.3g} m, "
          f"min gap {m.min_gap:.3f} m (vehicles {m.min_gap_pair[0]}-{m.min_gap_pair[1]} "
          f"at {m.min_gap_time:.2f} s), settling time "
          + (f"{m.settling_time:.2f} s" if m.settling_time is not None else "not settled"))
    ttc = f"{m.min_ttc:.3g} s" if math.isfinite(m.min_ttc) else "never closing"
    print(f"  min time to collision {ttc}, peak jerk {m.max_abs_jerk:.3g} m/s³"
          + (f", longest time saturated {m.max_saturation_time:.2f} s"
             if m.max_saturation_time else ""))
    print(f"  string amplification of this run {m.max_string_amplification:.3g} "
          "(max_i ‖e_i‖∞ / ‖e_i−1‖∞ of the simulated spacing errors: set by the initial "
          "offsets and the leader's manoeuvre, not a property of the controller)")
    print(f"  {string_stability_line(scenario)}")
    if result.energy is not None:
        print(f"  fuel estimate {result.energy.platoon_fuel:.3f} L for the platoon "
              f"({result.energy.platoon_fuel_per_100km:.2f} L per 100 vehicle-km)")
    print(f"  wrote {out / 'summary.json'}, {out / 'trajectories.csv'}"
          + (f", {out / 'trajectories.nc'}" if args.netcdf else "")
          + (f", {out / 'trajectories.mat'}" if args.mat else "")
          + (" and figures" if args.plot or args.plot_format is not None else ""))
    return EXIT_OK if result.status == "ok" else EXIT_RUN_FAILED


STRING_LABEL = "frequency-domain string gain sup_ω |G(jω)| (the controller's)"


def string_stability_line(scenario: platoonlab.Scenario) -> str:
    """The controller's frequency-domain string-stability figure for ``scenario``:
    sup_ω |G(jω)| of the spacing-error transfer between neighbours (``stability.string_stability``,
    at the delay's largest value), or why it is not defined.

    It is printed after the run's output is written: a custom law that fails where its
    linearisation probes it (it ran in the simulation) makes the figure n/a, with the reason,
    and does not fail the command."""
    try:
        return _string_stability_line(scenario)
    except PlatoonlabInputError as exc:  # a ScenarioError names its reason
        return f"{STRING_LABEL}: n/a ({getattr(exc, 'reason', None) or exc})"


def _string_stability_line(scenario: platoonlab.Scenario) -> str:
    from platoonlab.design import Candidate, Settings
    from platoonlab.stability import delay_bounds

    label = STRING_LABEL
    if scenario.spacing_headway > 0:
        return f"{label}: n/a (computed for constant spacing)"
    tau, _h, constant, _note = delay_bounds(scenario)
    at = f"τ = {tau:.6g} s" + ("" if constant else " (the delay's maximum, held constant)")
    ss = Candidate(scenario, Settings()).string  # the certificate's (lag, model mismatch)
    if not ss.applicable or ss.string_stable is None:
        return f"{label}: n/a ({ss.note})"
    verdict = "string stable" if ss.string_stable else "string UNSTABLE"
    return f"{label}: {ss.peak_gain:.4g} at {ss.peak_frequency:.4g} rad/s, {at}: {verdict}"


def _stage_list(text: str) -> tuple[str, ...]:
    """An argparse type: comma-separated stages of ``certify --criteria``."""
    from platoonlab.stability._certificate import STAGES

    stages = tuple(s.strip() for s in text.split(","))
    bad = [s for s in stages if s not in STAGES]
    if bad:
        empty = " (an empty item)" if "" in bad else ""
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of {', '.join(STAGES)}"
                                         f", got {text[:80]!r}{empty}")
    repeated = first_repeated(stages)
    if repeated is not None:
        raise argparse.ArgumentTypeError(f"{repeated!r} is given twice, got {text[:80]!r}")
    return stages


def _seconds(text: str) -> float:
    """An argparse type: a number of seconds > 0 (``inf``: no limit)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text[:80]!r}"
                                         ) from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value


def _sdp_solver(text: str) -> str:
    """An argparse type: an installed SDP solver of the LMIs, any case
    (``platoonlab.stability._lmi.solver_refusal``)."""
    from platoonlab.stability._lmi import solver_refusal

    refusal = solver_refusal(text)
    if refusal is not None:
        raise argparse.ArgumentTypeError(refusal)
    return text.upper()


def _cmd_certify(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from platoonlab._io import json_safe
    from platoonlab.scenarios._budget import large_platoons
    from platoonlab.stability import certify

    if (args.plot or args.plot_format is not None) and args.out is None:
        raise PlatoonlabInputError("certify --plot: give --out DIR, the directory the figure "
                                   "and certificate.json are written to")
    # --out is checked (and locked) before any work
    with claim_output(args.out, "certify") if args.out is not None else nullcontext() as output:
        with large_platoons():  # a builder topology is certified from its closed-form spectrum
            scenario = _load(args.scenario)
        chosen = args.criterion
        options: dict[str, object] = {}
        if scenario.controller.kind == "consensus":
            switching = next((c for c in chosen or () if c in SWITCHING_CRITERIA), "jensen")
            options = {"criteria": chosen, "criterion": switching}
        elif chosen:  # a classic law's certificate has no LMI criteria: refuse, do not ignore
            raise PlatoonlabInputError(
                f"--criterion {chosen[0]}: the LMI criteria certify the consensus law; "
                f"{scenario.source}: controller.kind = {scenario.controller.kind!r} is "
                "certified by its exact delay margin and string stability only (drop "
                "--criterion)")
        _announce(scenario)
        run = None
        if args.simulate:
            log.info("simulating %s (to report whether the run saturates)", scenario.name)
            run = platoonlab.simulate(scenario)
        limit = None if math.isinf(args.time_limit) else args.time_limit
        cert = certify(scenario, solver=args.solver, stages=args.criteria, time_limit=limit,
                       run=run, **options)
        written = [] if output is None else _certify_outputs(args, scenario, cert, output)
    if args.json:
        print(json.dumps(json_safe(cert.to_dict()), indent=2, allow_nan=False))
    else:
        print("\n".join(cert.summary_lines()))
    for path in written:
        log.info("wrote %s", path)
    return EXIT_OK


def _certify_outputs(args: argparse.Namespace, scenario: platoonlab.Scenario,
                     cert: object, output: object) -> list[Path]:
    """``certificate.json`` and, with ``--plot``, the string-transfer figure |Γ_i(jω)| of
    every follower with its peak, into the claimed ``--out`` (staged: complete or not at
    all)."""
    from platoonlab._io import json_safe
    from platoonlab._outdir import OutputDir

    assert isinstance(output, OutputDir)
    out = Path(args.out)
    written = []
    with output.staged() as stage:
        write_json(stage / "certificate.json", json_safe(cert.to_dict()))  # type: ignore[attr-defined]
        written.append(out / "certificate.json")
        if args.plot or args.plot_format is not None:
            from platoonlab import plotting
            from platoonlab.stability import string_response

            response = string_response(scenario)
            with _figure_style(args):
                ax = plotting.plot_string_response(
                    response, title=f"{scenario.name}: string transfer" if args.titles else None)
                path = plotting.save_figure(ax.figure, stage / "string_transfer.png",
                                            plot_format=args.plot_format or "png")
            written.append(out / path.name)
    return written


def _cmd_compare(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from platoonlab._io import json_safe
    from platoonlab.compare import compare_controllers

    # --out is checked (and locked) before the runs
    with claim_output(args.out, "compare") if args.out is not None else nullcontext() as output:
        scenario = _load(args.scenario, run=True)
        comparison = compare_controllers(scenario, args.kinds)
        if args.json:
            print(json.dumps(json_safe(comparison.to_dict()), indent=2, allow_nan=False))
        else:
            print("\n".join(comparison.summary_lines()))
        if output is None:
            return EXIT_OK
        with output.staged() as stage:  # written whole, replacing only an earlier comparison
            write_json(stage / "comparison.json", comparison.to_dict())
            import pandas as pd

            pd.DataFrame(comparison.rows()).to_csv(stage / "comparison.csv", index=False)
            with _figure_style(args):
                from platoonlab import plotting

                ax = comparison.plot(title=f"{scenario.name}: controllers compared"
                                     if args.titles else None)
                figure = plotting.save_figure(ax.figure, stage / "spacing_errors.png",
                                              plot_format=args.plot_format or "png")
    out = Path(args.out)
    for name in ("comparison.json", "comparison.csv", figure.name):
        log.info("wrote %s", out / name)
    return EXIT_OK


def _cmd_design(args: argparse.Namespace) -> int:
    from contextlib import nullcontext

    from platoonlab.design import parse_vary

    bounds = [parse_vary(text) for text in args.vary]  # the same key twice: design refuses
    # --out is checked (and locked) before any work; the search announces itself once its
    # arguments are valid (the platoonlab.design logger)
    with claim_output(args.out, "design") if args.out is not None else nullcontext() as output:
        result = platoonlab.design(
            _load(args.scenario), vary=bounds, objective=args.objective,
            constraints=args.constraint, min_margin=args.min_margin, rate=args.rate,
            criterion=args.criterion, solver=args.solver, grid=args.grid, seed=args.seed,
            time_limit=None if math.isinf(args.time_limit) else args.time_limit)
        written: list[Path] = []
        if output is not None:
            with output.staged() as stage, _figure_style(args):  # nothing left of a rerun
                written = result.write(stage, plot_format=args.plot_format or "png",
                                       titles=args.titles)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, allow_nan=False))
    else:
        print("\n".join(result.summary_lines()))
    for path in written:
        log.info("wrote %s", Path(args.out) / path.name)
    if not result.feasible:
        assert result.binding is not None
        print(f"platoonlab: no feasible design: {result.binding.message()}", file=sys.stderr)
        return EXIT_RUN_FAILED
    return EXIT_OK


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from platoonlab.reproduce import reproduce

    out = Path(args.out)
    with claim_output(out, "reproduce") as output:
        # a fixed staging directory: an interrupted reproduce leaves it (with the finished
        # parts cached) and the next one goes on from there; it replaces --out only when
        # complete
        stage = output.sibling("reproduce-partial")
        if stage.is_symlink() or (stage.exists() and not stage.is_dir()):
            raise PlatoonlabInputError(f"{stage}: reproduce's staging directory for --out "
                                       f"{args.out} is taken by a file that is not its own; "
                                       "move it away (it is kept) and run again")
        with output.writing(stage), _figure_style(args):
            report = reproduce(stage, quick=args.quick, progress=_progress_bar(args),
                               plot_format=args.plot_format, cache_dir=stage / ".cache",
                               titles=args.titles)
            shutil.rmtree(stage / ".cache", ignore_errors=True)
            output.swap_in(stage)
    print(f"report: {out / 'report.html'} and {out / 'report.md'}")
    for line in report.headline():
        print(line)
    print(f"{len(report.discrepancies)} discrepancies in the seed documented")
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from platoonlab import stability

    # the child that may draw the map's margin curves loads its LMI modules meanwhile
    with stability.BetaCurvesJob() as idle:
        from platoonlab import sweep

        spec = sweep.load_sweep(args.sweep)
        out = Path(args.out)
        platoon = _curve_platoon(spec)
        with output_lock(resolve_out(args.out), "sweep", args.out):  # the figures too
            job = None
            if platoon is not None:
                job = sweep.start_margin_curve(platoon, dict(spec.grid)["controller.beta"],
                                               cache=out / "margin_curve.json", job=idle)
            else:
                idle.close()
            results, summary = sweep.run_with_summary(
                spec, args.out, scheduler=args.scheduler, workers=args.workers,
                resume=args.resume, progress=_progress_bar(args))
            print("\n".join(summary.lines()))
            with _figure_style(args):
                paths = _sweep_figures(spec, results, out, args.plot_format, args.titles,
                                       platoon, job)
            for path in paths:
                print(f"figure: {path}")
    return EXIT_OK


def _map_axes(spec: object) -> tuple[str, str] | None:
    """The first two numeric grid keys of ``spec`` with more than one value (the axes of the
    sweep's figures), or None."""
    from platoonlab import sweep

    assert isinstance(spec, sweep.SweepSpec)
    numeric = [k for k, values in spec.grid
               if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
               and len(values) > 1]
    return (numeric[0], numeric[1]) if len(numeric) >= 2 else None


def _curve_platoon(spec: object) -> platoonlab.Scenario | None:
    """The platoon whose margin curves the stability map carries (a β × τ map of points that
    share one platoon, every state delayed: :func:`sweep.curve_scenario`), or None."""
    from platoonlab import sweep

    assert isinstance(spec, sweep.SweepSpec)
    if _map_axes(spec) != ("controller.beta", "delay.value"):
        return None
    platoon = sweep.curve_scenario(spec)
    if platoon is None:
        log.info("%s: the map's points are of different platoons (topology, gains or delayed "
                 "states): no margin curves drawn", spec.source)
        return None
    from platoonlab.stability import seed_model_reason

    reason = seed_model_reason(platoon)
    if reason is not None:  # the curves are the seed model's: they would not be this loop's
        log.info("%s: %s: the margin curves are for the seed's model; none drawn (certify "
                 "the loop's margin with 'platoonlab certify')", spec.source, reason)
        return None
    if platoon.topology.schedule:  # the curves are of one topology: not of the schedule
        log.info("%s: the topology follows a schedule: the margin curves would be those of "
                 "t = 0 alone; none drawn (certify gives the schedule's margin)", spec.source)
        return None
    return platoon if platoon.delay.states == "all" else None


def _sweep_figures(spec: object, results: object, out: Path, plot_format: str = "png",
                   titles: bool = False, platoon: platoonlab.Scenario | None = None,
                   job: object = None) -> list[Path]:
    """The stability map (and a heatmap) over the first two numeric grid keys (titled with
    ``titles``); on the map the margin curves of ``platoon`` (:func:`_curve_platoon`), from
    ``job`` if given (:func:`sweep.start_margin_curve`)."""
    import pandas as pd

    from platoonlab import plotting, stability, sweep

    assert isinstance(spec, sweep.SweepSpec) and isinstance(results, pd.DataFrame)
    assert job is None or isinstance(job, stability.BetaCurvesJob)
    axes = _map_axes(spec)
    if axes is None or results.empty:
        return []
    x, y = axes
    owned = InPlaceFiles(out)  # only files this command wrote are replaced or removed
    for stem in SWEEP_FIGURES:  # a rerun in another --plot-format leaves no stale figure
        for fmt in PLOT_FORMATS:
            if fmt != plot_format:
                owned.remove(f"{stem}.{fmt}")
    name = spec.base.name
    heatmap = plotting.figure_path(out / "heatmap_final_spacing_error.png", plot_format)
    stability_map = plotting.figure_path(out / "stability_map.png", plot_format)
    written = []
    if owned.writable(heatmap.name):  # drawn while the curves compute
        ax = plotting.plot_heatmap(results, x, y, "final_max_abs_spacing_error", log=True,
                                   title=f"{name}: final max |spacing error|" if titles else None)
        written.append(_save_owned(ax.figure, heatmap, owned))
    curves = None
    if platoon is not None:
        cache = out / "margin_curve.json"
        ours = owned.writable(cache.name)
        curves = sweep.margin_curve(platoon, results[x].unique(),
                                    cache=cache if ours else None, job=job)
        if ours:  # a user's file of that name is neither written nor recorded as this run's
            owned.wrote(cache)
        if owned.writable("margin_curve.csv"):
            curves.to_csv(out / "margin_curve.csv", index=False)
            owned.wrote(out / "margin_curve.csv")
    if owned.writable(stability_map.name):
        ax = plotting.plot_stability_map(
            results, x, y, curves=curves,
            title=f"{name}: simulated stability map" if titles else None)
        written.insert(0, _save_owned(ax.figure, stability_map, owned))
    return written


def _save_owned(fig: object, path: Path, owned: InPlaceFiles) -> Path:
    """Save ``fig`` at ``path`` and record it as this command's
    (:class:`~platoonlab._outdir.InPlaceFiles`)."""
    from platoonlab import plotting

    plotting.save_figure(fig, path)
    owned.wrote(path)
    return path


SWEEP_FIGURES = ("stability_map", "heatmap_final_spacing_error")
"""The figures ``sweep`` writes into its ``--out`` (one per ``--plot-format``)."""


def _positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text[:80]!r}"
                                         ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


class _TopFormatter(argparse.HelpFormatter):
    """One line per command: the help column starts after the longest command name.

    (argparse measures the commands at the indent of their group, two columns short of where
    it writes them, and so wraps the longest names onto their own lines.)
    """

    def add_argument(self, action: argparse.Action) -> None:
        super().add_argument(action)
        if isinstance(action, argparse._SubParsersAction):
            self._action_max_length += 2


def _add_verbosity(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """``-v`` / ``-q``, on every command and before it (``platoonlab -v sweep …``; the top
    level's are kept under their own names, ``top_verbose`` and ``top_quiet``, which a
    command's defaults would otherwise overwrite)."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("-v", "--verbose", dest=f"{prefix}verbose", action="count", default=0,
                       help="more notes on stderr (debug detail)")
    group.add_argument("-q", "--quiet", dest=f"{prefix}quiet", action="store_true",
                       help="only warnings and errors on stderr")


def _add_plot_format(p: argparse.ArgumentParser, implies: str = "") -> None:
    p.add_argument("--plot-format", choices=PLOT_FORMATS, default=None,
                   help=f"file format of every figure (default: png){implies}")
    p.add_argument("--titles", action="store_true",
                   help="draw a title into every figure (default: none, as a journal wants; "
                        "the caption is the paper's text)")
    p.add_argument("--font", choices=FONTS, default="sans-serif",
                   help="font of the figures' text and mathematics (default: sans-serif; "
                        "serif: a Times-like STIX)")


def _figure_style(args: argparse.Namespace) -> contextlib.AbstractContextManager[object]:
    """The figures' style for ``--font`` (matplotlib imported only when figures are made)."""
    from platoonlab.plotting import paper_style

    return paper_style(font=args.font)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = _Parser(prog="platoonlab", description=DESCRIPTION, epilog=EPILOG,
                     formatter_class=_TopFormatter)
    parser.add_argument("--version", action="version", version=platoonlab.__version__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                title="commands", metavar="COMMAND")

    def add(name: str, summary: str) -> argparse.ArgumentParser:
        p: argparse.ArgumentParser = sub.add_parser(
            name, help=summary, description=f"{summary[0].upper()}{summary[1:]}.")
        return p

    p = add("scenarios", "list the built-in scenarios, or print one as a TOML template")
    p.add_argument("--show", metavar="NAME", default=None,
                   help="print the built-in scenario NAME as a TOML file to start from")
    p.set_defaults(func=_cmd_scenarios)

    p = add("simulate", "simulate a scenario: summary, trajectories, figures")
    p.add_argument("scenario", help="built-in scenario name or path of a TOML scenario file")
    p.add_argument("--out", default=DEFAULT_OUT["simulate"],
                   help=f"output directory (default: {DEFAULT_OUT['simulate']})")
    p.add_argument("--plot", action="store_true",
                   help="also write figures (positions, gaps, speeds, accelerations, spacing "
                        "errors)")
    _add_plot_format(p, "; implies --plot")
    p.add_argument("--netcdf", action="store_true", help="also write trajectories.nc")
    p.add_argument("--mat", action="store_true",
                   help="also write trajectories.mat (MATLAB; docs/simulation.md)")
    p.set_defaults(func=_cmd_simulate)

    p = add("certify", "delay margins and stability certificates of a scenario")
    p.add_argument("scenario", help="built-in scenario name or path of a TOML scenario file")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--solver", default="CLARABEL", type=_sdp_solver, help=SOLVER_HELP)
    p.add_argument("--criterion", action="append", choices=CRITERION_NAMES, metavar="NAME",
                   help="LMI criterion to bound the delay with, repeatable: "
                        + ", ".join(CRITERION_NAMES) + " (default: jensen and wirtinger "
                        "for a time-varying delay, none beyond Theorem 2 for a constant one; "
                        "the first of jensen, wirtinger, theorem2 also runs the common test "
                        "of a switching topology, default jensen)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write certificate.json (and with --plot the figure) here")
    p.add_argument("--plot", action="store_true",
                   help="also draw |Γ_i(jω)|, the string transfer of every follower, with its "
                        "peak (string_transfer.png in --out)")
    _add_plot_format(p, "; implies --plot")
    p.add_argument("--criteria", type=_stage_list, default=None, metavar="LIST",
                   help="stages to run, comma-separated: exact (exact margins, stable delay "
                        "intervals), string, lmi (Theorems 1-2, LMI criteria, sampled links, "
                        "switching); default all, e.g. --criteria exact,string")
    p.add_argument("--time-limit", type=_seconds, default=DEFAULT_TIME_LIMIT, metavar="S",
                   help=f"seconds the LMI stage may take (default {DEFAULT_TIME_LIMIT:g}; inf: "
                        "none); past it no LMI is solved and each bound is the largest delay "
                        "verified before")
    p.add_argument("--simulate", action="store_true",
                   help="also simulate the scenario and report whether the run saturated")
    p.set_defaults(func=_cmd_certify)

    p = add("compare", "run a scenario's controller (e.g. your own law) beside the built-in "
                       "ones: simulated and certified")
    p.add_argument("scenario", help="built-in scenario name or path of a TOML scenario file")
    p.add_argument("--with", dest="kinds", action="append", default=None, metavar="KIND",
                   help="a built-in controller kind to compare with (repeatable; default: "
                        "consensus, acc, path-cacc, ploeg, plexe-consensus, flatbed)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write comparison.json, comparison.csv and spacing_errors.png here")
    _add_plot_format(p)
    p.set_defaults(func=_cmd_compare)

    p = add("design", "choose scenario parameters (gains, headway) that maximise a certified "
                      "delay margin or another objective")
    p.add_argument("scenario", help="built-in scenario name or path of a TOML scenario file")
    p.add_argument("--vary", action="append", required=True, metavar="KEY=LO:HI",
                   help="a real-valued dotted scenario key and its range (repeatable), "
                        "e.g. controller.beta=0.5:8")
    p.add_argument("--objective", default="delay-margin",
                   help="delay-margin (default), tv-delay, decay-rate, string-gain or "
                        "settling-time")
    p.add_argument("--min-margin", type=float, default=None, metavar="SECONDS",
                   help="exact delay margin the design must reach (s)")
    p.add_argument("--constraint", action="append", default=[], metavar="EXPR",
                   help="a requirement (repeatable): string_stable, decay_rate>=0.2, "
                        "peak_acceleration<=2.5, ...")
    p.add_argument("--rate", type=float, default=None,
                   help="rate bound h of the time-varying delay for tv-delay (default: the "
                        "scenario's own)")
    p.add_argument("--criterion", default="jensen",
                   help="LMI criterion for tv-delay: jensen (default), wirtinger, theorem2")
    p.add_argument("--solver", default="CLARABEL", type=_sdp_solver, help=SOLVER_HELP)
    p.add_argument("--grid", type=int, default=None, help="grid points per parameter")
    p.add_argument("--seed", type=int, default=0, help="seed of the differential evolution")
    p.add_argument("--time-limit", type=_seconds, default=DEFAULT_TIME_LIMIT, metavar="S",
                   help=f"seconds the final re-certification's LMI stage may take (default "
                        f"{DEFAULT_TIME_LIMIT:g}; inf: none)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--out", default=None,
                   help="write the designed scenario.toml, certificate.json, design.json and "
                        "a figure of the objective here")
    _add_plot_format(p)
    p.set_defaults(func=_cmd_design)

    p = add("sweep", "run a parameter sweep or Monte Carlo study on dask")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--out", default=DEFAULT_OUT["sweep"],
                   help=f"output directory (default: {DEFAULT_OUT['sweep']})")
    p.add_argument("--scheduler", default=None, help="address of a running dask scheduler")
    p.add_argument("--workers", type=_positive_int, default=None,
                   help="LocalCluster worker processes (a positive integer)")
    p.add_argument("--resume", action="store_true", help="run only the missing points")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (nor with -q)")
    _add_plot_format(p)
    p.set_defaults(func=_cmd_sweep)

    from platoonlab.sumo import add_sumo_parser

    add_sumo_parser(sub).description = "Run a scenario in SUMO (co-simulation)."

    p = add("reproduce", "reproduce the seed paper's experiments as a report")
    p.add_argument("--out", default=DEFAULT_OUT["reproduce"],
                   help=f"output directory (default: {DEFAULT_OUT['reproduce']})")
    p.add_argument("--quick", action="store_true", help="shorter runs (for tests)")
    p.add_argument("--no-progress", action="store_true", help="no progress display (nor with -q)")
    _add_plot_format(p)
    p.set_defaults(func=_cmd_reproduce)

    for command in sub.choices.values():
        _add_verbosity(command)
    _add_verbosity(parser, prefix="top_")
    return parser


RUN_BAR_DELAY = 2.0
"""Seconds a run goes on before ``simulate`` shows its progress bar (a short run shows none)."""


@contextlib.contextmanager
def _run_bar(args: argparse.Namespace, label: str) -> Iterator[None]:
    """A progress bar on stderr of the simulated time of a run that takes more than
    :data:`RUN_BAR_DELAY` s (not with ``-q``)."""
    if _verbosity(args)[1]:
        yield
        return
    from tqdm import tqdm

    from platoonlab.simulation._progress import reporting_progress

    with tqdm(total=1000, desc=label, unit="‰", delay=RUN_BAR_DELAY, leave=False,
              bar_format="{desc}: {percentage:3.0f}% of the run |{bar}| {elapsed}<{remaining}"
              ) as bar:
        def report(fraction: float) -> None:
            bar.update(max(0, round(1000 * fraction) - bar.n))

        with reporting_progress(report):
            yield


def _progress_bar(args: argparse.Namespace) -> bool:
    """Whether a command shows its progress bar: not with ``--no-progress`` nor ``-q`` (only
    warnings and errors on stderr)."""
    return not (args.no_progress or _verbosity(args)[1])


def _verbosity(args: argparse.Namespace) -> tuple[int, bool]:
    """(-v count, -q) given before the command or after it."""
    verbose = getattr(args, "verbose", 0) + getattr(args, "top_verbose", 0)
    quiet = bool(getattr(args, "quiet", False) or getattr(args, "top_quiet", False))
    return verbose, quiet


def _configure_logging(args: argparse.Namespace) -> logging.Handler:
    verbose, quiet = _verbosity(args)
    level = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("platoonlab: %(message)s"))
    log.addHandler(handler)
    log.setLevel(level)
    return handler


_KEPT = "finished files are kept, none is half-written"
_SWEEP_KEPT = "the finished points are intact in parts/"
_UNCHANGED = "--out is unchanged (the run is written only when complete)"
_INTERRUPTED = {
    "simulate": _UNCHANGED, "design": _UNCHANGED, "sumo": _UNCHANGED,
    "reproduce": "--out is unchanged; the parts finished are kept and the next reproduce "
                 "goes on from them",
    "sweep": "the finished points are kept; --resume runs the rest",
}
"""What an interrupted command leaves (``docs/reliability.md``)."""
_WRITE_FAILED = {
    "simulate": "--out is unchanged: the earlier output is intact",
    "design": "--out is unchanged: the earlier output is intact",
    "sumo": "--out is unchanged: the earlier output is intact",
    "reproduce": "--out is unchanged: the earlier output is intact; the parts finished are "
                 "kept and the next reproduce goes on from them",
    "sweep": f"{_SWEEP_KEPT}; free space and --resume",
}
"""What a command that cannot write (a full disk) leaves."""
_STDOUT_FAILED = {**_WRITE_FAILED, "sweep": f"{_SWEEP_KEPT}; --resume runs the rest"}
"""What a command that cannot write stdout leaves, if it had not completed ``--out``."""
COMPLETION_FILE = {"sweep": "results.parquet"}
"""The file a command's complete ``--out`` is marked by when written anew (default the run
marker, the last file of a staged output)."""


def _one_line(text: str) -> str:
    """An error message on one line (a reason quoting a file may hold line breaks), with every
    other control character shown as an escape (``\\x1b``): a key or a value quoted from a
    file cannot drive the terminal."""
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" if ord(c) < 256
                   else f"\\u{ord(c):04x}" for c in " ".join(text.splitlines()))


def _completion_stamp(args: argparse.Namespace) -> tuple[int, int] | None:
    """(inode, mtime in ns) of the file marking ``--out`` complete (:data:`COMPLETION_FILE`),
    or None (no ``--out``, or not complete)."""
    if getattr(args, "out", None) is None:
        return None
    try:
        marker = resolve_out(args.out) / COMPLETION_FILE.get(args.command, RUN_MARKER)
        stat = marker.stat()
    except (OSError, PlatoonlabInputError):
        return None
    return stat.st_ino, stat.st_mtime_ns


def _sweep_not_started(args: argparse.Namespace) -> str | None:
    """What a sweep stopped before its first finished part leaves (``None`` if a part was
    written, or ``--out`` cannot be read)."""
    from platoonlab.sweep._store import MANIFEST, _part_files

    try:
        out = resolve_out(args.out)
        if _part_files(out):
            return None
        started = (out / MANIFEST).is_file()
    except (OSError, PlatoonlabInputError, TypeError):
        return None
    return ("no point had finished; --resume runs them all" if started
            else "no point had finished: nothing was written")


def _what_is_left(args: argparse.Namespace, before: tuple[int, int] | None,
                  left: str | None) -> str | None:
    """``left`` (what a failed or interrupted command leaves in ``--out``) as it is for this
    run: an ``--out`` that held no earlier output was not written (not "the earlier output is
    intact"); one this run completed before the failure holds its complete output."""
    if args.command == "sweep" and left is not None:
        return _sweep_not_started(args) or left
    if left is None or not left.startswith("--out is unchanged"):
        return left
    rest = left.split(";", 1)[1] if ";" in left else ""
    if _completion_stamp(args) not in (None, before):
        return "--out holds this run's complete output" + (f";{rest}" if rest else "")
    if before is None:
        return "--out was not written" + (f";{rest}" if rest else "")
    return left


def _stdout_failed(args: argparse.Namespace, exc: StdoutError,
                   before: tuple[int, int] | None) -> str:
    """The error line of a command whose stdout failed: what ``--out`` holds, complete if
    this run wrote it (its marker replaced since ``before``)."""
    line = f"cannot write to stdout: {_one_line(str(exc.strerror or exc))}"
    if getattr(args, "out", None) is None:
        return line
    if _completion_stamp(args) not in (None, before):
        where = Path(args.out) / COMPLETION_FILE.get(args.command, "")
        return f"{line}; the output in {where} is complete"
    left = _STDOUT_FAILED.get(args.command)
    return f"{line}; {left}" if left else line


def _parse(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace:
    """``parser.parse_args(argv)``; the text of ``--help`` and ``--version`` that cannot be
    written (stdout a full disk, a closed pipe) is one error line and exit 2, not a silent
    exit 0 (argparse drops a failed write)."""
    import io

    shown = io.StringIO()
    try:
        with contextlib.redirect_stdout(shown):
            return parser.parse_args(argv)
    except SystemExit:
        if shown.getvalue():
            try:
                with guarded_stdout():
                    sys.stdout.write(shown.getvalue())
            except StdoutError as exc:
                print("platoonlab: error: cannot write to stdout: "
                      f"{_one_line(str(exc.strerror or exc))}", file=sys.stderr)
                raise SystemExit(EXIT_BAD_INPUT) from None
        raise


def _failed(args: argparse.Namespace, before: tuple[int, int] | None, message: str) -> int:
    """The one error line of a command that failed part way (a file it could not write, a
    cluster that did not start), with what it leaves in ``--out``; exit code 2."""
    left = _what_is_left(args, before, _WRITE_FAILED.get(args.command))
    print(f"platoonlab: error: {message}" + (f"; {left}" if left else ""), file=sys.stderr)
    return EXIT_BAD_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = _parse(parser, argv)
    if all(_verbosity(args)):
        parser.error("argument -q/--quiet: not allowed with argument -v/--verbose")
    func: Callable[[argparse.Namespace], int] = args.func
    if getattr(args, "plot_format", None) is None and args.command in ("sweep", "reproduce"):
        args.plot_format = "png"
    ascii_safe_streams()  # LANG=C: "m/s³" is written as "m/s^3", not a UnicodeEncodeError
    handler = _configure_logging(args)
    before = _completion_stamp(args)
    termination = Termination()
    try:
        with terminate_as_interrupt() as termination, guarded_stdout(), warnings_as_lines(log):
            return func(args)
    except PlatoonlabInputError as exc:
        print(f"platoonlab: error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except StdoutError as exc:
        print(f"platoonlab: error: {_stdout_failed(args, exc, before)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ClusterStartError as exc:
        return _failed(args, before, _one_line(str(exc)))
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        return _failed(args, before,
                       f"cannot write{where}: {_one_line(str(exc.strerror or exc))}")
    except KeyboardInterrupt:
        left = (_what_is_left(args, before, _INTERRUPTED.get(args.command, _KEPT))
                if getattr(args, "out", "") is not None
                else "nothing was written")  # design without --out
        if termination.received:
            print(f"platoonlab: terminated (SIGTERM); {left}", file=sys.stderr)
            return EXIT_TERMINATED
        print(f"platoonlab: interrupted; {left}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        log.removeHandler(handler)
        log.setLevel(logging.NOTSET)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
