"""``reproduce``: run the seed's §5 chapter by chapter and the checks beyond it, then render.

Nothing in the report is typed in except what *the seed says* (quoted with its location);
every "we get" value is computed by this run. One module per chapter:

* §5.1 constant delay — :mod:`platoonlab.reproduce._constant_delay`
* §5.2 time-varying delay — :mod:`platoonlab.reproduce._varying_delay`
  (both simulated by :func:`platoonlab.reproduce._seed_runs.seed_case`)
* Theorems 1 and 2, Remarks 8 and 9, conservatism — :mod:`platoonlab.reproduce._certificates`
* §5.3 comparison of every controller — :mod:`platoonlab.reproduce._baselines`
* runs at the exact margin — :mod:`platoonlab.reproduce._margins`
* beyond the seed (§6, future work) — :mod:`platoonlab.reproduce._beyond`
* discrepancies — :mod:`platoonlab.reproduce._discrepancies`

Figures are drawn by :mod:`platoonlab.reproduce._figures`, the report by
:mod:`platoonlab.reproduce._report`.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata as md
import logging
import time
from collections.abc import Callable
from pathlib import Path

from tqdm import tqdm

import platoonlab
from platoonlab.errors import PlatoonlabInputError, shorten
from platoonlab.plotting._style import PLOT_FORMATS, current_font
from platoonlab.reproduce import _constant_delay, _varying_delay
from platoonlab.reproduce._baselines import baseline_section
from platoonlab.reproduce._beyond import compute_beyond
from platoonlab.reproduce._cache import StepCache, foreign_entries, run_key
from platoonlab.reproduce._certificates import (
    SeedCertificates,
    certificate_claims,
    certify_seed,
    conservatism,
)
from platoonlab.reproduce._discrepancies import find_discrepancies
from platoonlab.reproduce._figures import beyond_figures
from platoonlab.reproduce._margins import margin_runs
from platoonlab.reproduce._records import ReproductionReport
from platoonlab.reproduce._report import write_reports
from platoonlab.reproduce._seed_runs import seed_case
from platoonlab.scenarios import Scenario
from platoonlab.simulation import SimulationResult

QUICK_DURATION = 20.0
"""Duration (s) of the seed's runs in quick mode."""
SEED_DURATION = 60.0
"""Duration (s) of the seed's runs (its figures end at 60 s)."""

log = logging.getLogger(__name__)

_PACKAGES = ("numpy", "scipy", "numba", "cvxpy", "clarabel", "scs", "matplotlib", "xarray")


def _versions() -> dict[str, str]:
    out = {"platoonlab": platoonlab.__version__}
    for pkg in _PACKAGES:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def reproduce(out_dir: Path, quick: bool = False, progress: bool = True,
              plot_format: str = "png", cache_dir: Path | None = None,
              titles: bool = False) -> ReproductionReport:
    """Run the reproduction and write ``report.md``, ``report.html`` and the figures.

    Parameters
    ----------
    out_dir : Path
        Output directory (created). It must be new, empty or hold only what a reproduction
        writes (``figNN.<format>``, ``report.md``, ``report.html``; and ``cache_dir`` if it is
        inside): nothing else in it is replaced or removed.
    quick : bool
        Shorter runs (20 s instead of the seed's 60 s), for tests.
    progress : bool
        Show a progress bar on stderr.
    plot_format : {"png", "pdf", "svg"}
        File format of every figure (``figNN.<plot_format>``); ``report.html`` embeds PNG and
        SVG figures as images and PDF figures as objects.
    cache_dir : Path, optional
        Where each finished part is kept (:mod:`platoonlab.reproduce._cache`), so that a run
        interrupted and started again with the same ``out_dir`` goes on from the first part
        not finished. The cache is keyed by the scenarios' content, the options and the
        platoonlab version; a different key removes the earlier run's figures and reports
        from ``out_dir`` first (no mix of two runs).
    titles : bool
        Draw each figure's caption into the file as its title (default: the files carry no
        title; the captions are the reports' text).

    Raises
    ------
    PlatoonlabInputError
        ``out_dir`` holds a file or directory a reproduction did not write.

    Returns
    -------
    ReproductionReport
        Every row, figure and discrepancy, with the paths of the two reports; its
        :meth:`~platoonlab.reproduce._records.ReproductionReport.headline` counts the seed's
        claims and platoonlab's self-checks apart.
    """
    if plot_format not in PLOT_FORMATS:
        raise ValueError(f"plot_format {plot_format!r}: must be one of {', '.join(PLOT_FORMATS)}")
    out_dir = Path(out_dir)
    foreign = foreign_entries(out_dir, None if cache_dir is None else Path(cache_dir))
    if foreign:
        raise PlatoonlabInputError(
            f"{out_dir}: holds {shorten(', '.join(foreign), 80)}, which a reproduction did not "
            "write; reproduce writes (and replaces) only its figures and reports: give a new "
            "or empty directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    rep = ReproductionReport(out_dir=out_dir, quick=quick, versions=_versions(), titles=titles,
                             date=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"))
    duration = QUICK_DURATION if quick else SEED_DURATION

    def load(name: str) -> Scenario:
        return platoonlab.load_scenario(name).replace(duration=duration)

    sc51, sc52 = load(_constant_delay.CASE.scenario), load(_varying_delay.CASE.scenario)
    runs: dict[str, SimulationResult] = {}
    certs: list[SeedCertificates] = []

    def s51() -> None:
        runs["5.1"], figures, rows = seed_case(_constant_delay.CASE, sc51, out_dir, plot_format,
                                                    titles)
        rep.figures += figures
        rep.rows += rows

    def s52() -> None:
        runs["5.2"], figures, rows = seed_case(_varying_delay.CASE, sc52, out_dir, plot_format,
                                                    titles)
        rep.figures += figures
        rep.rows += [*rows, _varying_delay.settled_claim(runs["5.2"])]

    def certificates() -> None:
        certs.append(certify_seed(sc51, sc52))
        rep.rows += certificate_claims(certs[0])

    def baselines() -> None:
        rep.baselines, figures, rows = baseline_section(sc52, out_dir, plot_format, quick,
                                                               titles)
        rep.figures += figures
        rep.rows += rows

    def margins() -> None:
        c = certs[0]
        text, figures, rows = margin_runs(
            [("§5.1 (β = 4)", sc51, c.c51), ("§5.2 (β = 1.5)", sc52, c.c52)], out_dir, quick,
            plot_format, titles)
        rep.figures += figures
        table, bound_rows = conservatism(sc51, sc52, c)
        rep.rows += rows + bound_rows
        rep.margins = [text, table]

    def beyond() -> None:
        rep.beyond = compute_beyond()
        beyond_figures(rep.beyond, out_dir, plot_format, titles)

    def discrepancies() -> None:
        c = certs[0]
        rep.discrepancies = find_discrepancies(sc52, runs["5.1"], c.c51, c.c52)

    steps: list[tuple[str, Callable[[], None]]] = [
        ("§5.1 constant delay", s51), ("§5.2 time-varying delay", s52),
        ("certificates", certificates), ("§5.3 baselines", baselines),
        ("beyond the seed", margins), ("beyond: features", beyond),
        ("discrepancies", discrepancies)]
    cache = (None if cache_dir is None else
             StepCache(Path(cache_dir), out_dir,
                       run_key(quick, plot_format, sc51, sc52, titles=titles,
                               font=current_font())))
    state = {"rep": rep, "runs": runs, "certs": certs}
    bar = tqdm(steps, desc="reproduce", unit="part", disable=not progress)
    for k, (label, fn) in enumerate(bar):
        bar.set_postfix_str(label)
        if cache is not None and cache.restore(k, state):
            log.info("reproduce: %s (finished earlier: from the cache)", label)
            continue
        log.info("reproduce: %s", label)
        start = time.perf_counter()
        fn()
        log.debug("reproduce: %s took %.1f s", label, time.perf_counter() - start)
        if cache is not None:
            cache.store(k, state)
    rep.html_path, rep.markdown_path = write_reports(rep)
    log.debug("reproduce: wrote %s and %s", rep.html_path, rep.markdown_path)  # the CLI names
    # the final paths (it writes through a staging directory)
    return rep
