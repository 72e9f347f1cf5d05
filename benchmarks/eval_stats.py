"""Figures of finished ``hsgnav eval`` runs that the report does not print.

    python benchmarks/eval_stats.py RUN_DIR [RUN_DIR ...]

For each run (``OUT/NAME`` with ``episodes.jsonl``): the median wall time per step and
that of the episodes that used the whole step budget (min, median, max). For each pair of
runs, on their common episodes: how many succeed in both, only in the first, only in the
second, and whether every metric but the episode uid is identical (the determinism check
of two runs of one configuration).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
from pathlib import Path


def load(run_dir: Path) -> dict[str, dict]:
    """Episode id -> {"wall_s", "metrics"} of the episodes that have metrics."""
    out = {}
    for line in (run_dir / "episodes.jsonl").read_text(encoding="utf-8").splitlines():
        row = json.loads(line)
        if row.get("metrics"):
            out[row["episode"]["episode_id"]] = row
    return out


def wall_line(name: str, rows: dict[str, dict]) -> str:
    per_step = [r["wall_s"] / r["metrics"]["steps"] for r in rows.values()
                if r["metrics"]["steps"] > 0]
    full = sorted(r["wall_s"] for r in rows.values()
                  if r["metrics"]["steps"] >= r["metrics"].get("max_steps", 500) > 0)
    text = f"| {name} | {len(rows)} | {statistics.median(per_step):.3f} |"
    if full:
        text += f" {len(full)} | {full[0]:.1f} | {statistics.median(full):.1f} | {full[-1]:.1f} |"
    else:
        text += " 0 | - | - | - |"
    return text


def pair_line(a: str, ra: dict, b: str, rb: dict) -> str:
    common = sorted(set(ra) & set(rb))
    both = sum(ra[e]["metrics"]["success"] and rb[e]["metrics"]["success"] for e in common)
    only_a = sum(ra[e]["metrics"]["success"] and not rb[e]["metrics"]["success"]
                 for e in common)
    only_b = sum(rb[e]["metrics"]["success"] and not ra[e]["metrics"]["success"]
                 for e in common)

    def same(e: str) -> bool:
        strip = ("episode_uid",)
        return ({k: v for k, v in ra[e]["metrics"].items() if k not in strip}
                == {k: v for k, v in rb[e]["metrics"].items() if k not in strip})

    identical = sum(same(e) for e in common)
    return f"| {a} | {b} | {len(common)} | {both} | {only_a} | {only_b} | {identical} |"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    args = ap.parse_args(argv)
    names = [d.name for d in args.runs]
    runs = {(d.name if names.count(d.name) == 1 else str(d)): load(d) for d in args.runs}
    print("| run | episodes | s/step median | budget-long episodes | min s | median s | max s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, rows in runs.items():
        print(wall_line(name, rows))
    if len(runs) > 1:
        print()
        print("| run A | run B | common | both succeed | only A | only B | identical metrics |")
        print("|---|---|---:|---:|---:|---:|---:|")
        for (a, ra), (b, rb) in itertools.combinations(runs.items(), 2):
            print(pair_line(a, ra, b, rb))


if __name__ == "__main__":
    main()
