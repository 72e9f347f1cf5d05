"""Smoke test of benchmarks/bench_approach.py: it prints both rows, and the line-of-sight
goal is the smaller one (the cells behind the wall are out of it)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_approach_prints_both_goals(monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("bench_approach",
                                                  ROOT / "benchmarks" / "bench_approach.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_approach"] = bench
    spec.loader.exec_module(bench)
    monkeypatch.setattr(sys, "argv", ["bench_approach.py", "--calls", "3", "--objects", "2"])
    bench.main()
    out = capsys.readouterr().out
    assert "bench_approach: 3 calls, 3 mapped objects" in out
    rows = {line.split("|")[1].strip(): int(line.split("|")[4])
            for line in out.splitlines() if line.startswith(("| off", "| on"))}
    assert set(rows) == {"off", "on"} and 0 < rows["on"] < rows["off"]
