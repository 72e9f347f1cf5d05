"""The evaluation report over finished runs: tables with 95 % intervals and PNG figures.

A run directory ``OUT/<name>/`` holds ``run.json`` (``{"name", "agent", "detector",
"settings"}``) and ``episodes.jsonl`` (``hsgnav.report.write_results``). From all of them
:func:`write_eval_report` writes ``OUT/report.md`` with

* Table 1: n, SR, SPL, SoftSPL, DTG and the share of wrong stops per run, over all
  episodes and over d0 > 10 m;
* paired differences of every ``hsg`` run against every baseline (the registry's:
  greedy-semantic, vlfm, apexnav, fbe)
  on the episodes both have, with a paired bootstrap 95 % interval;
* the same per d0 bin and per house family (:mod:`hsgnav.breakdown`), with the paired
  differences per bin and family and ``breakdown.png`` (SR and SPL against d0);
* Table 3: the ``hsg`` runs that differ from the first ``hsg`` run (the ablations; a run
  that differs in ``levels`` and ``horizon`` together is the curve's), on d0 > 10 m, with
  their paired difference to it there and over all episodes;
* the level × horizon curve (Fig. 4) when ``hsg`` runs differ only in ``horizon`` and
  ``levels``;
* failure categories (``hsgnav.metrics.failure_category``) per run, and per episode in
  ``failures.csv``;
* the irregular events the services counted during each run (``service_counters`` of
  ``run.json``, :data:`IRREGULAR`): a bounded wait that ran out, a message dropped,
  rejected or answered with an error. In a quiet lockstep run there are none; where there
  are, the run's results may depend on the machine's load (the same seed need not give
  the same episodes again) or a service misbehaved;

and ``table1.png``, ``breakdown.png``, ``failures.png`` and (when it applies) ``curve.png``
beside it (:mod:`hsgnav.eval_figures`).
``python -m hsgnav.eval_report OUT`` rewrites all of it from the run directories;
``--with RUN_DIR`` adds a run from elsewhere (a baseline of the main evaluation), cut to
the episodes of OUT's runs, so that an ablation set is compared with the baselines on the
same episodes.
"""

from __future__ import annotations

import argparse
import csv
import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hsgnav import breakdown as bd
from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.eval_figures import plot_breakdown, plot_curve, plot_failures, plot_table1, sort_key
from hsgnav.eval_pairs import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    paired_by_group,
    paired_differences,
    verdict,
)
from hsgnav.eval_runs import (
    Run,
    curve_runs,
    defaults_run,
    load_run,
    load_runs,
    restrict,
    settings_diff,
    settings_text,
)
from hsgnav.metrics import (
    CATEGORIES,
    LONG_EPISODE_D0_M,
    SUBSETS,
    UNIT_RANGE,
    failure_category,
    failure_counts,
    mean_ci95,
    summarize,
    wilson_ci95,
)
from hsgnav.report import (
    WRONG_STOP_COLUMN,
    breakdown_header,
    breakdown_row,
    format_stat,
    markdown_table,
)
from services.planner.registry import baselines

BASELINE_AGENTS = baselines()  # the registry's: paired against the method


def _long(items: Sequence[EpisodeMetrics]) -> list[EpisodeMetrics]:
    return [m for m in items if m.d0_m > LONG_EPISODE_D0_M]



# --- the report --------------------------------------------------------------------------

TABLE1_HEADER = ("run", "agent", "detector", "n", "errors", "SR %", "SPL", "SoftSPL", "DTG m",
                 WRONG_STOP_COLUMN)


WRONG_INSTANCE_COLUMN = "wrong instance % of episodes"   # EpisodeMetrics.wrong_instance


def has_textnav(runs: Sequence[Run]) -> bool:
    """Whether any run has a TextNav episode (Table 1 then shows the wrong-instance stops)."""
    return any(ep.get("task") == "textnav" for r in runs for ep in r.episodes.values())


def _table1(runs: Sequence[Run], summaries: Sequence[dict]) -> list[str]:
    textnav = has_textnav(runs)
    header = (*TABLE1_HEADER, WRONG_INSTANCE_COLUMN) if textnav else TABLE1_HEADER
    lines = []
    for subset, key in SUBSETS:
        rows = []
        for r, s in zip(runs, summaries, strict=True):
            b = s[key]
            row = (r.name, r.agent, r.detector, str(b["count"]),
                   str(r.errors) if key == "overall" else "",
                   format_stat(b["SR"], 100, 1), format_stat(b["SPL"]),
                   format_stat(b["SoftSPL"]), format_stat(b["DTG_m"], 1, 2),
                   format_stat(b["wrong_stop"], 100, 1))
            rows.append((*row, format_stat(b["wrong_instance"], 100, 1)) if textnav else row)
        lines += [f"### Episodes: {subset}", "", markdown_table(header, rows), ""]
    return lines


def _paired_section(runs: Sequence[Run]) -> list[str]:
    hsg = [r for r in runs if r.agent == "hsg"]
    base = [r for r in runs if r.agent in BASELINE_AGENTS]
    lines = ["## Paired differences (hsg − baseline)", ""]
    if not hsg or not base:
        return lines + ["No pair of an hsg run and a baseline run "
                        f"({', '.join(BASELINE_AGENTS)}).", ""]
    lines += [f"Mean per-episode difference on the episodes both runs finished, with a "
              f"95 % paired bootstrap interval ({BOOTSTRAP_RESAMPLES} resamples of the "
              f"episodes, seed {BOOTSTRAP_SEED}). SR in percentage points.", ""]
    rows = []
    for a in hsg:
        for b in base:
            diffs = paired_differences(a, b)
            for subset, key in SUBSETS:
                d = diffs[key]
                rows.append((a.name, b.name, subset, str(d["n"]), format_stat(d["SR_pp"], 1, 1),
                             format_stat(d["SPL"]), verdict(d)))
    header = ("hsg run", "baseline run", "subset", "n common", "ΔSR pp", "ΔSPL", "verdict")
    return lines + [markdown_table(header, rows), ""]


def _breakdown_section(out_dir: Path, runs: Sequence[Run]) -> list[str]:
    """Per run, the figures of Table 1 in each d0 bin and house family, the figure of SR
    and SPL against d0 (``breakdown.png``), and the paired differences per bin and
    family."""
    cells = [bd.breakdown(r.metrics, r.families()) for r in runs]
    plot_breakdown(out_dir / "breakdown.png", runs, cells)
    return ["## By start distance and house family", "",
            f"d0: the geodesic start distance (`metrics.d0_m`), in the bins "
            f"{', '.join(bd.d0_bin_labels())} m; family: the house family the episode "
            f"records (`custom` for a line from before episodes recorded it). Intervals "
            f"and wrong stops as in Table 1.", "",
            "### By d0", "", _breakdown_table(runs, cells, "d0_m"), "",
            "![SR and SPL against d0 per run](breakdown.png)", "",
            "### By house family", "", _breakdown_table(runs, cells, "family"), "",
            *_paired_by_group_table(runs)]


def _breakdown_table(runs: Sequence[Run], cells: Sequence[dict], by: str) -> str:
    """One row per group and run, the runs of a group together."""
    labels = list(dict.fromkeys(label for c in cells for label in c[by]))
    rows = [breakdown_row(label, r.name, c[by][label]) for label in labels
            for r, c in zip(runs, cells, strict=True) if label in c[by]]
    return markdown_table(breakdown_header(by, "run"), rows)


def _paired_by_group_table(runs: Sequence[Run]) -> list[str]:
    hsg = [r for r in runs if r.agent == "hsg"]
    base = [r for r in runs if r.agent in BASELINE_AGENTS]
    if not hsg or not base:
        return []
    rows = []
    for a, b in itertools.product(hsg, base):
        for by, cells in paired_by_group(a, b).items():
            rows += [(a.name, b.name, f"{by.removesuffix('_m')} {label}", str(d["n"]),
                      format_stat(d["SR_pp"], 1, 1), format_stat(d["SPL"]), verdict(d))
                     for label, d in cells.items()]
    header = ("hsg run", "baseline run", "group", "n common", "ΔSR pp", "ΔSPL", "verdict")
    return ["### Paired differences by d0 and family (hsg − baseline)", "",
            "As in the paired differences above, on the common episodes of each d0 bin "
            "and family (the hsg run's).", "", markdown_table(header, rows), ""]


def _table3(runs: Sequence[Run], reference: str | None = None) -> list[str]:
    hsg = [r for r in runs if r.agent == "hsg"]
    lines = [f"## Table 3: ablations (hsg, d0 > {LONG_EPISODE_D0_M:g} m)", ""]
    if not hsg:
        return lines + ["No hsg run.", ""]
    ref = next((r for r in hsg if r.name == reference), None) or defaults_run(hsg)
    ablations = [r for r in hsg
                 if r is ref or (r.detector == ref.detector
                                 and not _curve_point(settings_diff(r, ref)))]
    left_out = len(hsg) - len(ablations)
    lines += [f"Runs that differ from the reference hsg run, `{ref.name}` "
              f"({ref.detector} detector; {settings_text(ref.settings)}). Δ: that run "
              f"minus the reference on their common episodes with d0 > "
              f"{LONG_EPISODE_D0_M:g} m, then on all of them, with a 95 % paired bootstrap "
              f"interval; SR in percentage points."
              + (f" {left_out} hsg run(s) that differ in levels and horizon together, or "
                 f"in the detector, are left out (see the curve)." if left_out else ""), ""]
    rows = []
    for r in ablations:
        b = summarize(list(r.metrics))["long_d0_gt_10m"]
        if r is ref:
            diff, deltas = "(reference)", ("", "", "", "")
        else:
            diff = settings_diff(r, ref) or "(same)"
            d = paired_differences(r, ref)
            deltas = tuple(text for key in ("long_d0_gt_10m", "overall")
                           for text in (format_stat(d[key]["SR_pp"], 1, 1),
                                        format_stat(d[key]["SPL"])))
        rows.append((r.name, diff, str(b["count"]), format_stat(b["SR"], 100, 1),
                     format_stat(b["SPL"]), format_stat(b["SoftSPL"]),
                     format_stat(b["DTG_m"], 1, 2), *deltas))
    header = ("run", "differs in", "n", "SR %", "SPL", "SoftSPL", "DTG m", "ΔSR pp",
              "ΔSPL", "ΔSR pp, all", "ΔSPL, all")
    return lines + [markdown_table(header, rows), ""]


def _curve_point(diff: str) -> bool:
    """A run of the level × horizon curve: it differs from the reference in ``levels``
    and ``horizon``, and in nothing else."""
    return {part.split("=")[0] for part in diff.split(", ")} == {"levels", "horizon"}


def _long_point(r: Run, level: Any, horizon: Any) -> dict[str, Any]:
    long_items = _long(r.metrics)
    return {"run": r.name, "H": horizon, "L": level, "n": len(long_items),
            "SR": wilson_ci95(float(m.success) for m in long_items),
            "SPL": mean_ci95((m.spl for m in long_items), UNIT_RANGE)}


def _curve_points(group: Sequence[Run]) -> list[dict[str, Any]]:
    points = [_long_point(r, r.settings.get("levels", "-"), r.settings.get("horizon"))
              for r in group]
    points.sort(key=lambda p: (sort_key(p["L"]), sort_key(p["H"])))
    return points


def curve_baselines(runs: Sequence[Run], group: Sequence[Run]) -> list[dict[str, Any]]:
    """The long-episode SR and SPL of the baseline runs (:data:`BASELINE_AGENTS`) with the
    curve's detector: the level against which the curve's points are read."""
    if not group:
        return []
    return [_long_point(r, "baseline", "-") for r in runs
            if r.agent in BASELINE_AGENTS and r.detector == group[0].detector]


def _curve_section(points: Sequence[dict[str, Any]], png: str | None,
                   baselines: Sequence[dict[str, Any]] = ()) -> list[str]:
    lines = [f"## Level × horizon (Fig. 4; hsg, d0 > {LONG_EPISODE_D0_M:g} m)", ""]
    if not points:
        return lines + ["No hsg runs that differ only in horizon and levels.", ""]
    if baselines:
        lines += ["The baseline runs with the same detector follow the points (L "
                  "`baseline`; dashed lines in the figure). Their episodes may differ from "
                  "the points': compare the n.", ""]
    rows = [(str(p["L"]), str(p["H"]), p["run"], str(p["n"]), format_stat(p["SR"], 100, 1),
             format_stat(p["SPL"])) for p in [*points, *baselines]]
    lines += [markdown_table(("L", "H", "run", "n", "SR %", "SPL"), rows), ""]
    if png:
        lines += [f"![SR and SPL against the horizon]({png})", ""]
    return lines


FAILURE_COLUMNS = (*CATEGORIES, "budget_exhausted")


def _failure_section(runs: Sequence[Run]) -> list[str]:
    lines = ["## Failure categories", "",
             "One category per episode, the first that holds: success; wrong_stop (stop "
             "called, not a success); unknown (metrics from before the failure fields); "
             "stuck (not stopped, the last >= 100 steps within 1 m of one point); "
             "seen_not_reached (a goal object was in view); never_seen. budget_exhausted "
             "(the step budget ran out) overlaps them. Per episode: `failures.csv`.", ""]
    rows = []
    for r in runs:
        for subset, key in SUBSETS:
            items = list(r.metrics) if key == "overall" else _long(r.metrics)
            counts = failure_counts(items)
            rows.append((r.name, subset, str(len(items)),
                         *(str(counts[c]) for c in FAILURE_COLUMNS),
                         str(r.errors) if key == "overall" else ""))
    header = ("run", "subset", "n", *FAILURE_COLUMNS, "errors")
    return lines + [markdown_table(header, rows), ""]


def write_failures_csv(path: Path, runs: Sequence[Run]) -> None:
    """One row per episode (of any run): id, scene, target, d0 and each run's category
    (``error`` for an episode without metrics, empty where the run lacks it)."""
    order: list[str] = []
    info: dict[str, tuple[str, str, str]] = {}
    for r in runs:
        by_id = r.by_episode()
        for e in r.episode_ids:
            if e not in info:
                order.append(e)
                info[e] = ("", "", "")
            if not info[e][2] and e in by_id:
                m = by_id[e]
                info[e] = (m.scene_id, m.object_category, f"{m.d0_m:.2f}")
            elif not info[e][0]:
                ep = r.episodes.get(e, {})
                info[e] = (str(ep.get("scene_id", "")), str(ep.get("object_category", "")),
                           "")
    cats = []
    for r in runs:
        by_id = r.by_episode()
        errs = {e for e, _ in r.error_list}
        cats.append({e: failure_category(m) for e, m in by_id.items()}
                    | {e: "error" for e in errs if e not in by_id})
    with path.open("w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode", "scene", "target", "d0_m", *(r.name for r in runs)])
        for e in order:
            w.writerow([e, *info[e], *(c.get(e, "") for c in cats)])


def _errors_section(runs: Sequence[Run]) -> list[str]:
    failed = [r for r in runs if r.errors]
    if not failed:
        return []
    lines = ["## Errors", "", "Episodes without metrics (left out of every table):", ""]
    for r in failed:
        shown = "; ".join(f"{e}: {msg}" for e, msg in r.error_list[:5])
        more = f" (and {r.errors - 5} more)" if r.errors > 5 else ""
        lines.append(f"- `{r.name}`: {r.errors} — {shown}{more}")
    return lines + [""]


def _environment_section(runs: Sequence[Run]) -> list[str]:
    """The packages whose versions differ between the runs that recorded them (nothing
    when they agree): such runs are not the same experiment even at one commit."""
    recorded = [r for r in runs if r.environment is not None]
    names = sorted({k for r in recorded for k in r.environment})
    differ = [k for k in names if len({r.environment.get(k, "-") for r in recorded}) > 1]
    missing = [r.name for r in runs if r.environment is None]
    if not differ:
        return []
    lines = ["## Environments differ", "",
             "These runs were made with different package versions or on different CPUs "
             "(`environment` in `run.json`), so a difference between them may come from "
             "the environment, not from the agents."
             + (f" Not recorded: {', '.join(missing)}." if missing else ""),
             ""]
    rows = [(r.name, *(r.environment.get(k, "-") for k in differ)) for r in recorded]
    return lines + [markdown_table(("run", *differ), rows), ""]


def _irregular_section(runs: Sequence[Run]) -> list[str]:
    lines = ["## Irregular service events", "",
             "What the services counted besides their normal traffic, summed over each "
             "run's pipelines (`service_counters` in `run.json`; for a `--resume`d run, the "
             "last invocation's). A quiet lockstep run has none; a run that has some may "
             "depend on the machine's load.", ""]
    rows = []
    for r in runs:
        if r.service_counters is None:
            rows.append((r.name, "not recorded", ""))
            continue
        events = r.irregular()
        rows += [(r.name, k, str(n)) for k, n in events.items()] or [(r.name, "none", "")]
    return lines + [markdown_table(("run", "event", "count"), rows), ""]


def _commit_text(run: Run) -> str:
    """The run's commit, or each commit with its episodes when a ``--resume`` at other code
    mixed them (such a run is not one experiment unless the agents' code is the same)."""
    if len(run.episode_commits) > 1:
        return ", ".join(f"{c} ({n})" for c, n in run.episode_commits.items())
    return run.commit or "-"


def write_eval_report(out_dir: Path, runs: list[Run] | None = None,
                      reference: str | None = None) -> Path:
    """``out_dir/report.md`` (+ ``failures.csv`` and the PNGs) over ``runs``, by default
    every run directory under ``out_dir`` (:func:`load_runs`); Table 3 compares with the
    hsg run named ``reference`` (default: :func:`defaults_run`). Returns the report path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if runs is None:
        runs = load_runs(out_dir)
    if reference is not None and reference not in {r.name for r in runs}:
        raise ValueError(f"reference run {reference!r} is not among the runs")
    summaries = [summarize(list(r.metrics)) for r in runs]
    lines = ["# Evaluation report", ""]
    if not runs:
        lines += ["No runs (no `<name>/run.json` here).", ""]
        path = out_dir / "report.md"
        path.write_text("\n".join(lines), encoding="utf-8")
        return path
    run_rows = [(r.name, r.agent, r.detector, settings_text(r.settings),
                 str(len(r.episode_ids)), str(r.errors), _commit_text(r)) for r in runs]
    lines += ["## Runs", "", markdown_table(("run", "agent", "detector", "settings",
                                             "episodes", "errors", "commit"), run_rows), ""]
    lines += ["## Table 1: results", "",
              "Means with 95 % intervals (Wilson score for SR and the wrong stops, the normal "
              "approximation clipped to each metric's range for the others), episodes with "
              "metrics only. Wrong stops: the share of all episodes in which the agent "
              "called stop and did not succeed; wrong instance (TextNav sets): those in "
              "which it stopped where a success would have been had another instance of "
              "the category, one the description does not name, been the goal.",
              ""]
    lines += _table1(runs, summaries)
    plot_table1(out_dir / "table1.png", runs, summaries)
    lines += ["![SR and SPL per run](table1.png)", ""]
    lines += _paired_section(runs)
    lines += _breakdown_section(out_dir, runs)
    lines += _table3(runs, reference)
    group = curve_runs(runs)
    points = _curve_points(group) if group else []
    baselines = [b for b in curve_baselines(runs, group) if b["n"]]
    png = None
    if points and any(p["n"] for p in points):
        plot_curve(out_dir / "curve.png", points, baselines)
        png = "curve.png"
    lines += _curve_section(points, png, baselines)
    lines += _failure_section(runs)
    write_failures_csv(out_dir / "failures.csv", runs)
    plot_failures(out_dir / "failures.png", runs)
    lines += ["![Failure categories per run](failures.png)", ""]
    lines += _irregular_section(runs)
    lines += _environment_section(runs)
    lines += _errors_section(runs)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hsgnav.eval_report",
        description="Rewrite OUT/report.md (tables, failures.csv, PNGs) from the run "
                    "directories OUT/<name>/{run.json,episodes.jsonl}.")
    parser.add_argument("out", type=Path, help="the evaluation's output folder")
    parser.add_argument("--with", dest="extra", type=Path, action="append", default=[],
                        metavar="RUN_DIR",
                        help="also a run directory from elsewhere (e.g. a baseline of the "
                             "main evaluation), cut to the episodes of OUT's runs; "
                             "repeatable")
    parser.add_argument("--reference", metavar="RUN",
                        help="the hsg run Table 3 compares with (default: the first)")
    args = parser.parse_args(argv)
    if not args.out.is_dir():
        parser.error(f"{args.out} is not a folder")
    runs = load_runs(args.out)
    ids = {e for r in runs for e in r.episode_ids}
    for d in args.extra:
        if not (d / "run.json").is_file():
            parser.error(f"--with {d}: no run.json there (not a run directory)")
        extra = load_run(d)
        if extra.name in {r.name for r in runs}:
            parser.error(f"--with {d}: a run named {extra.name!r} is already in {args.out}")
        runs.append(restrict(extra, ids) if ids else extra)
    if args.reference is not None and args.reference not in {r.name for r in runs}:
        parser.error(f"--reference {args.reference}: no such run in {args.out}")
    print(write_eval_report(args.out, runs, args.reference))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
