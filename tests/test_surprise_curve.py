"""benchmarks/surprise_curve.py: issue 21's curve, hsg minus each baseline per surprise level."""

from __future__ import annotations

from benchmarks import surprise_curve
from tests.test_eval_report import write_run

WIN = {"e0": "success", "e1": "success", "e2": "success", "e3": "never"}
LOSE = {"e0": "success", "e1": "never", "e2": "never", "e3": "never"}


def test_the_curve_pairs_hsg_with_each_baseline_per_level(tmp_path, capsys):
    for level, fbe in (("0.00", WIN), ("0.30", LOSE)):
        d = tmp_path / f"surprise_{level}"
        d.mkdir()
        write_run(d, "hsg", "hsg", {}, WIN)
        write_run(d, "greedy-semantic", "greedy-semantic", {}, LOSE)
        write_run(d, "fbe", "fbe", {}, fbe)
    (tmp_path / "surprise_0.15").mkdir()          # a level not run yet: left out
    (tmp_path / "notes").mkdir()
    out, png = tmp_path / "curve.md", tmp_path / "curve.png"
    assert surprise_curve.main([str(tmp_path), "--out", str(out), "--png", str(png)]) == 0
    cells, diffs = surprise_curve.curve(tmp_path)
    assert [(d["P"], d["baseline"], d["n"]) for d in diffs] == [
        (0.0, "greedy-semantic", 4), (0.0, "fbe", 4), (0.3, "greedy-semantic", 4),
        (0.3, "fbe", 4)]
    # hsg wins e1 and e2 where the baseline fails: +50 pp; level with fbe at P = 0
    assert [d["SR_pp"]["mean"] for d in diffs] == [50.0, 0.0, 50.0, 50.0]
    assert {(c["P"], c["run"]) for c in cells} >= {(0.0, "hsg"), (0.3, "fbe")}
    rows = [" ".join(line.split()) for line in out.read_text().splitlines()]
    assert "| 0.30 | fbe | 4 | 25.0 [4.6, 69.9] | 0.125 [0.000, 0.370] |" in rows
    assert "| 0.30 | fbe | 4 | 50.0 [0.0, 100.0] | 0.625 [0.250, 1.000] | hsg ahead on SPL |" \
        in rows
    assert png.stat().st_size > 0


def test_a_folder_without_levels_is_one_line(tmp_path, capsys):
    assert surprise_curve.main([str(tmp_path)]) == 2
    assert "no surprise_P folder with a finished run" in capsys.readouterr().err
    assert surprise_curve.main([str(tmp_path / "missing")]) == 2
    assert "missing: not a folder" in capsys.readouterr().err
