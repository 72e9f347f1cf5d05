"""Issue 21's surprise curve: hsg minus greedy-semantic and minus fbe at each surprise level.

    python benchmarks/surprise_curve.py CURVE_DIR [--out FILE.md] [--png FILE.png]

CURVE_DIR holds one ``hsgnav eval`` output per level, ``surprise_P/`` (``hsgnav bench
make``'s ``curve/surprise_P`` sets: the same hallway houses with a share P of their objects,
target categories included, moved to rooms where they are atypical; run by
``benchmarks/bench_issue21.sh OUT curve``), each with the runs ``hsg``, ``greedy-semantic``
and ``fbe`` (run names; a level may lack one). Printed, and with ``--out`` written:

- per level and run, the episodes, SR and SPL with the report's intervals (Wilson for SR,
  the normal approximation clipped to [0, 1] for SPL);
- per level, hsg minus each baseline on their common episodes: ΔSR (percentage points)
  and ΔSPL with the report's paired bootstrap (:func:`hsgnav.eval_pairs.paired_differences`).

``--png`` draws ΔSR and ΔSPL against P, one line per baseline, with the intervals. The
curve asks whether hsg's lead over the greedy rule grows as the houses surprise the
prior more (the paper's evidence term exists for the prior being wrong).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.eval_pairs import paired_differences, verdict  # noqa: E402
from hsgnav.eval_runs import Run, load_run  # noqa: E402
from hsgnav.metrics import summary_block  # noqa: E402
from hsgnav.report import format_stat, markdown_table  # noqa: E402

LEVEL_DIR = re.compile(r"^surprise_(\d+(?:\.\d+)?)$")
REFERENCE = "hsg"
BASELINES = ("greedy-semantic", "fbe")


def levels(curve_dir: Path) -> list[tuple[float, dict[str, Run]]]:
    """Each ``surprise_P`` folder's level and its runs (those of :data:`REFERENCE` and
    :data:`BASELINES` that have an ``episodes.jsonl``), by level."""
    out = []
    for d in sorted(curve_dir.iterdir()):
        match = LEVEL_DIR.match(d.name)
        if not match or not d.is_dir():
            continue
        runs = {name: load_run(d / name) for name in (REFERENCE, *BASELINES)
                if (d / name / "episodes.jsonl").is_file()}
        out.append((float(match.group(1)), runs))
    return sorted(out, key=lambda level: level[0])


def curve(curve_dir: Path) -> tuple[list[dict], list[dict]]:
    """Per (level, run) the summary cells, and per (level, baseline) hsg's paired
    differences."""
    cells, diffs = [], []
    for p, runs in levels(curve_dir):
        for name, run in runs.items():
            cells.append({"P": p, "run": name, **summary_block(list(run.metrics))})
        if REFERENCE not in runs:
            continue
        for name in BASELINES:
            if name in runs:
                diff = paired_differences(runs[REFERENCE], runs[name])["overall"]
                diffs.append({"P": p, "baseline": name, **diff})
    return cells, diffs


def _pp(stat: dict, digits: int) -> str:
    return format_stat(stat, 1.0, digits)


def text(cells: list[dict], diffs: list[dict]) -> str:
    runs = markdown_table(("surprise P", "run", "n", "SR %", "SPL"), [
        (f"{c['P']:.2f}", c["run"], str(c["count"]), format_stat(c["SR"], 100, 1),
         format_stat(c["SPL"])) for c in cells])
    pairs = markdown_table(("surprise P", "hsg − baseline", "n common", "ΔSR pp", "ΔSPL",
                            "verdict"), [
        (f"{d['P']:.2f}", d["baseline"], str(d["n"]), _pp(d["SR_pp"], 1), _pp(d["SPL"], 3),
         verdict(d)) for d in diffs])
    return ("Runs per surprise level (SR: Wilson 95 % intervals; SPL: normal, clipped):\n\n"
            + runs + "\n\nhsg minus each baseline on their common episodes (95 % paired "
            "bootstrap, 2000 resamples, seed 0):\n\n" + pairs + "\n")


def plot(path: Path, diffs: list[dict]) -> None:
    from hsgnav.eval_figures import new_figure

    fig = new_figure(9.0, 3.6)
    axes = fig.subplots(1, 2)
    for ax, (key, label) in zip(axes, (("SR_pp", "ΔSR pp"), ("SPL", "ΔSPL")), strict=True):
        for name in BASELINES:
            pts = [d for d in diffs if d["baseline"] == name and d[key]["mean"] is not None]
            if not pts:
                continue
            xs, ys = [d["P"] for d in pts], [d[key]["mean"] for d in pts]
            lo = [y - (d[key]["ci95"] or [y, y])[0] for y, d in zip(ys, pts, strict=True)]
            hi = [(d[key]["ci95"] or [y, y])[1] - y for y, d in zip(ys, pts, strict=True)]
            ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=f"hsg − {name}")
        ax.axhline(0.0, color="0.5", linewidth=0.8)
        ax.set_xlabel("surprise P (share of objects in atypical rooms)")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("curve_dir", type=Path)
    parser.add_argument("--out", type=Path, help="also write the tables here (markdown)")
    parser.add_argument("--png", type=Path, help="draw ΔSR and ΔSPL against P here")
    args = parser.parse_args(argv)
    if not args.curve_dir.is_dir():
        print(f"surprise_curve: {args.curve_dir}: not a folder", file=sys.stderr)
        return 2
    cells, diffs = curve(args.curve_dir)
    if not cells:
        print(f"surprise_curve: {args.curve_dir}: no surprise_P folder with a finished "
              f"run of {', '.join((REFERENCE, *BASELINES))}", file=sys.stderr)
        return 2
    out = text(cells, diffs)
    print(out)
    if args.out:
        args.out.write_text(out, encoding="utf-8")
    if args.png:
        plot(args.png, diffs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
