"""benchmarks/eval_stats.py: wall times per run, and paired success counts per pair."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from tests.test_eval_report import write_run

ROOT = Path(__file__).resolve().parents[1]


def load_script():
    spec = importlib.util.spec_from_file_location("eval_stats",
                                                  ROOT / "benchmarks" / "eval_stats.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pairs_count_shared_and_own_successes_and_identical_episodes(tmp_path, capsys):
    write_run(tmp_path, "a", "hsg", {}, {"e0": "success", "e1": "success", "e2": "never"})
    write_run(tmp_path, "b", "fbe", {}, {"e0": "success", "e1": "never", "e2": "never",
                                         "e3": "success"})
    load_script().main([str(tmp_path / "a"), str(tmp_path / "b")])
    out = capsys.readouterr().out
    # 3 common episodes: e0 succeeds in both, e1 only in a; only e2 is identical (write_run
    # makes fbe's e0 walk twice as far); e3 is in b only.
    assert "| a | b | 3 | 1 | 1 | 0 | 1 |" in out
    assert out.splitlines()[2].startswith("| a | 3 |")
