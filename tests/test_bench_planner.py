"""Smoke test of benchmarks/bench_planner.py: its main on the --quick configuration prints
the expected tables (rows and shapes, not timing values)."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import msgspec
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_planner",
                                                  ROOT / "benchmarks" / "bench_planner.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_planner"] = module
    spec.loader.exec_module(module)
    return module


def table_rows(text: str, header_start: str) -> list[list[str]]:
    """The cells of each body row of the markdown table whose header starts so."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return rows


def test_quick_run_prints_every_table(bench, capsys):
    args = bench.parse_args(["--quick"])
    assert (args.houses, args.stages, args.positions, args.repeats) == (1, 1, 2, 1)
    bench.main(args)
    out = capsys.readouterr().out
    # one house, one stage of each kind (rooms, radius), two poses each
    assert re.search(r"^bench_planner: 4 decisions on 1 houses", out, re.M)

    sizes = {row[0]: row[1:] for row in table_rows(out, "| input |")}
    assert list(sizes) == ["rooms in the house", "known area m²", "regions", "zones",
                           "frontiers (candidates)", "grid cells (k)"]
    assert all(len(v) == 3 for v in sizes.values())
    assert float(sizes["regions"][1]) >= 1 and float(sizes["frontiers (candidates)"][1]) >= 1

    parts = table_rows(out, "| part |")
    assert [row[0] for row in parts] == [bench.PART_NAMES[p] for p in bench.PARTS]
    for row in parts:
        assert len(row) == 3 and all(float(v) >= 0 for v in row[1:])

    groups = [row[0] for row in table_rows(out, "| decisions |")]
    assert groups[:3] == ["all", "stage *rooms*", "stage *radius*"]
    assert all(g.startswith("chose ") for g in groups[3:]) and len(groups) > 3

    sweep = table_rows(out, "| setting |")
    assert [row[0] for row in sweep] == [
        "num_sims = 100", "num_sims = 300 (default)", "num_sims = 1000",
        "horizon = 0", "horizon = 1", "horizon = 3 (default)", "horizon = 5",
        "levels = 1", "levels = 2 (default)"]
    assert all(row[-1].endswith("/4") for row in sweep)
    assert sweep[7][-1] == "0/4"          # levels = 1: no zone level


def test_quick_run_of_the_nodes_model_times_its_levels(bench, capsys):
    """The default (issue 23's levels, node_levels.Levels, timed) and ``--set`` a setting
    away from it; the header names what differs from HsgSettings() and the family."""
    bench.main(bench.parse_args(["--quick", "--set", "horizon=2", "--family", "suites"]))
    out = capsys.readouterr().out
    header = out.splitlines()[0]
    assert "family='suites')), default {'horizon': 2}" in header
    parts = {row[0]: float(row[1]) for row in table_rows(out, "| part |")}
    assert parts["region level: POUCT"] > 0 and parts["region level: belief + costs"] > 0
    with pytest.raises(msgspec.ValidationError):
        bench.default_settings(["unexplored=everything"])
