"""The evaluation report over fake run directories: numbers, paired differences, figures."""

from __future__ import annotations

import csv
import json

import cv2
import msgspec
import pytest

from hsgnav.eval_pairs import paired_bootstrap
from hsgnav.eval_report import main, write_eval_report
from hsgnav.eval_runs import load_runs
from hsgnav.metrics import episode_metrics

D0 = {"e0": 12.0, "e1": 15.0, "e2": 4.0, "e3": 6.0, "e4": 5.0, "e5": 7.0}


def outcome(ep: str, kind: str, path_factor: float = 1.0) -> dict:
    """Metrics of one episode: success | wrong_stop | wrong_instance (a wrong stop at
    another instance) | stuck | seen | never (+ old: no failure fields, as before they
    existed)."""
    d0 = D0[ep]
    stop = kind in ("success", "wrong_stop", "wrong_instance")
    m = episode_metrics(
        episode_uid=f"{ep}.1", episode_id=ep, scene_id="two_rooms", object_category="bed",
        stop_called=stop, d0_m=d0, dtg_m=0.05 if kind == "success" else 3.0,
        path_length_m=d0 * path_factor, steps=40 if stop else 500, collisions=0,
        target_seen_step=7 if kind in ("seen", "stuck", "success") else -1,
        min_dtg_m=0.05 if kind == "success" else 2.0,
        stalled_steps=150 if kind == "stuck" else 10,
        end_reason="stop" if stop else "max_steps", max_steps=500,
        other_instance_dtg_m=0.05 if kind == "wrong_instance" else 4.0)
    return msgspec.to_builtins(m)


def write_run(root, name: str, agent: str, settings: dict, episodes: dict[str, str],
              errors: tuple[str, ...] = (), old: tuple[str, ...] = (),
              counters: dict | None = None, commit: str | None = None,
              environment: dict | None = None, families: dict[str, str] | None = None) -> None:
    """A run directory; ``families``: episode id -> the family its line records in
    ``info`` (an episode it lacks records none, as lines did before)."""
    d = root / name
    d.mkdir()
    meta = {"name": name, "agent": agent, "detector": "noisy", "settings": settings}
    if commit is not None:
        meta["commit"] = commit
    if environment is not None:
        meta["environment"] = environment
    if counters is not None:
        meta["service_counters"] = counters
    (d / "run.json").write_text(json.dumps(meta))
    lines = []
    for ep, kind in episodes.items():
        factor = 2.0 if (agent == "fbe" and ep == "e0") else 1.0
        metrics = outcome(ep, kind, factor)
        if ep in old:
            for key in ("target_seen_step", "min_dtg_m", "stalled_steps", "end_reason",
                        "max_steps"):
                del metrics[key]
        episode = {"episode_id": ep, "scene_id": "two_rooms", "object_category": "bed"}
        if families and ep in families:
            episode["info"] = {"geodesic_distance_m": D0[ep], "family": families[ep]}
        lines.append({"agent": agent, "episode": episode, "wall_s": 1.0, "error": None,
                      "metrics": metrics})
    for ep in errors:
        lines.append({"agent": agent, "episode": {"episode_id": ep, "scene_id": "two_rooms",
                                                  "object_category": "bed"},
                      "wall_s": 0.1, "error": "timeout: no episode_status", "metrics": None})
    (d / "episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))


def section(text: str, title: str) -> str:
    """The part of the report under the ``## {title}...`` heading."""
    return next(part for part in text.split("\n## ") if part.startswith(title))


def table_rows(text: str, first_cell: str) -> list[list[str]]:
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            rows.append(cells)
    return rows


@pytest.fixture
def four_runs(tmp_path):
    write_run(tmp_path, "fbe", "fbe", {},
              {"e0": "success", "e1": "wrong_stop", "e2": "stuck", "e3": "never",
               "e4": "success"}, errors=("e5",))
    write_run(tmp_path, "hsg_a", "hsg", {"horizon": 2, "levels": 2, "prior": "llm"},
              {"e0": "success", "e1": "success", "e2": "success", "e3": "seen"})
    write_run(tmp_path, "hsg_b", "hsg", {"planner.horizon": 4, "planner.levels": 2, "prior": "llm"},
              {"e0": "success", "e1": "never", "e2": "success", "e3": "seen"})
    write_run(tmp_path, "hsg_c", "hsg", {"horizon": 4, "levels": 3, "prior": "llm"},
              {"e0": "wrong_stop", "e1": "never", "e2": "success", "e3": "seen"},
              old=("e3",))
    return tmp_path


def test_report_tables_hold_the_hand_computed_numbers(four_runs):
    runs = load_runs(four_runs)
    assert [r.name for r in runs] == ["fbe", "hsg_a", "hsg_b", "hsg_c"]
    assert runs[0].errors == 1 and len(runs[0].metrics) == 5
    assert runs[0].episode_ids == ("e0", "e1", "e2", "e3", "e4", "e5")
    path = write_eval_report(four_runs)
    assert path == four_runs / "report.md"
    report = path.read_text()
    text = section(report, "Table 1")

    # Table 1: hsg_a has 3 of 4 successes, each on the shortest path (SPL 1)
    hsg_a = table_rows(text, "hsg_a")
    overall, long_ = hsg_a[0], hsg_a[1]
    assert overall[3] == "4" and overall[5].startswith("75.0 [") and overall[6].startswith(
        "0.750 [")
    assert long_[3] == "2" and long_[5] == "100.0 [34.2, 100.0]"   # Wilson, 2 of 2
    fbe = table_rows(text, "fbe")[0]
    assert fbe[3] == "5" and fbe[4] == "1" and fbe[5].startswith("40.0 [")  # 2 of 5

    # paired: on e0..e3, ΔSR = (0 + 100 + 100 + 0) / 4, ΔSPL = (0.5 + 1 + 1 + 0) / 4
    text = section(report, "Paired differences")
    pairs = {(r[1], r[2]): r for r in table_rows(text, "hsg_a")}
    assert pairs[("fbe", "all")][3] == "4"
    assert pairs[("fbe", "all")][4].startswith("50.0 [")
    assert pairs[("fbe", "all")][5].startswith("0.625 [")
    assert pairs[("fbe", "d0 > 10 m")][3] == "2"
    assert pairs[("fbe", "d0 > 10 m")][4].startswith("50.0 [")
    assert pairs[("fbe", "d0 > 10 m")][5].startswith("0.750 [")

    # Table 3 and the curve
    text = section(report, "Table 3")
    assert table_rows(text, "hsg_a")[0][1:3] == ["(reference)", "2"]
    hsg_b = table_rows(text, "hsg_b")[0]
    assert hsg_b[1] == "horizon=4"
    # paired on the long episodes e0, e1: ΔSR = (0 - 100) / 2, ΔSPL = (0 - 1) / 2
    assert hsg_b[7].startswith("-50.0 [") and hsg_b[8].startswith("-0.500 [")
    assert table_rows(text, "hsg_c") == []      # two settings differ: only in the curve
    assert "1 hsg run(s) that differ in levels and horizon together" in text
    assert table_rows(text, "fbe") == []
    text = section(report, "Level × horizon")
    assert "![SR and SPL against the horizon](curve.png)" in text
    curve = {(r[0], r[1]): r for r in table_rows(text, "2") + table_rows(text, "3")}
    assert set(curve) == {("2", "2"), ("2", "4"), ("3", "4")}
    assert curve[("2", "4")][2] == "hsg_b" and curve[("2", "4")][4].startswith("50.0 [")
    # the same Wilson interval as Table 1's row of hsg_b on d0 > 10 m
    assert curve[("2", "4")][4] == table_rows(section(report, "Table 1"), "hsg_b")[1][5]
    # the baseline (fbe, same detector) follows the points, with its long-episode figures
    (fbe_row,) = table_rows(text, "baseline")
    assert fbe_row[1:4] == ["-", "fbe", table_rows(section(report, "Table 1"), "fbe")[1][3]]
    assert fbe_row[4] == table_rows(section(report, "Table 1"), "fbe")[1][5]
    assert "dashed lines in the figure" in text

    # failure counts: success, wrong_stop, unknown, stuck, seen_not_reached, never_seen
    text = section(report, "Failure categories")
    header = next(r for r in table_rows(text, "run") if "budget_exhausted" in r)
    fail = {(r[0], r[1]): dict(zip(header, r, strict=True))
            for r in table_rows(text, "fbe") + table_rows(text, "hsg_c")}
    assert {k: fail[("fbe", "all")][k] for k in
            ("n", "success", "wrong_stop", "stuck", "seen_not_reached", "never_seen",
             "unknown", "budget_exhausted", "errors")} == {
        "n": "5", "success": "2", "wrong_stop": "1", "stuck": "1", "seen_not_reached": "0",
        "never_seen": "1", "unknown": "0", "budget_exhausted": "2", "errors": "1"}
    assert fail[("hsg_c", "all")]["unknown"] == "1"  # e3 written without the new fields
    assert fail[("hsg_c", "d0 > 10 m")]["wrong_stop"] == "1"
    text = section(report, "Errors")
    assert "`fbe`: 1" in text and "e5: timeout" in text

    with (four_runs / "failures.csv").open() as fh:
        rows = {r["episode"]: r for r in csv.DictReader(fh)}
    assert rows["e3"]["fbe"] == "never_seen" and rows["e3"]["hsg_a"] == "seen_not_reached"
    assert rows["e3"]["d0_m"] == "6.00" and rows["e3"]["target"] == "bed"
    assert rows["e5"]["fbe"] == "error" and rows["e5"]["hsg_a"] == ""
    assert rows["e4"]["hsg_a"] == "" and rows["e2"]["fbe"] == "stuck"

    for png in ("table1.png", "breakdown.png", "failures.png", "curve.png"):
        image = cv2.imread(str(four_runs / png))
        assert image is not None and image.shape[0] > 100, png


def test_a_single_short_run_and_the_module_entry_point(tmp_path, capsys):
    write_run(tmp_path, "fbe", "fbe", {}, {"e2": "success", "e3": "never"})
    (tmp_path / "not_a_run").mkdir()
    assert main([str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip().endswith("report.md")
    text = (tmp_path / "report.md").read_text()
    rows = table_rows(section(text, "Table 1"), "fbe")
    assert rows[0][5].startswith("50.0 [") and rows[1][3] == "0" and rows[1][5] == "-"
    assert "No pair of an hsg run and a baseline run" in text
    assert "No hsg runs that differ only in horizon and levels." in text
    assert not (tmp_path / "curve.png").exists()
    assert cv2.imread(str(tmp_path / "table1.png")) is not None
    assert cv2.imread(str(tmp_path / "failures.png")) is not None


def test_paired_differences_use_only_the_common_episodes(tmp_path):
    write_run(tmp_path, "fbe", "fbe", {}, {"e0": "never", "e2": "never"})
    write_run(tmp_path, "hsg", "hsg", {}, {"e2": "success", "e3": "success", "e4": "never"})
    text = write_eval_report(tmp_path).read_text()
    pair = table_rows(section(text, "Paired differences"), "hsg")
    assert pair[0][1:5] == ["fbe", "all", "1", "100.0"]   # only e2; no interval for n = 1
    assert pair[1][1:4] == ["fbe", "d0 > 10 m", "0"] and pair[1][4] == "-"


def test_paired_bootstrap_is_seeded_and_brackets_the_mean():
    a = paired_bootstrap([0.0, 1.0, 1.0, 0.0, 1.0])
    assert a == paired_bootstrap([0.0, 1.0, 1.0, 0.0, 1.0])
    assert a["mean"] == pytest.approx(0.6) and a["n"] == 5
    assert a["ci95"][0] <= 0.6 <= a["ci95"][1]
    assert paired_bootstrap([2.0, 2.0])["ci95"] == [2.0, 2.0]


def test_reference_and_runs_from_elsewhere_cut_to_the_same_episodes(tmp_path):
    """An ablation set compared with a baseline of the main evaluation: ``--with`` adds the
    baseline, cut to the ablation's episodes; ``--reference`` picks Table 3's reference."""
    main_dir, long_dir = tmp_path / "main", tmp_path / "long"
    main_dir.mkdir()
    long_dir.mkdir()
    write_run(main_dir, "fbe", "fbe", {},
              {"e0": "success", "e1": "never", "e2": "success", "e3": "never"},
              errors=("e5",))
    write_run(long_dir, "a_h0", "hsg", {"horizon": 0}, {"e0": "never", "e1": "never"})
    write_run(long_dir, "b_h3", "hsg", {"horizon": 3}, {"e0": "success", "e1": "success"})
    assert main([str(long_dir), "--with", str(main_dir / "fbe"), "--reference", "b_h3"]) == 0
    text = (long_dir / "report.md").read_text()
    fbe = table_rows(section(text, "Table 1"), "fbe")[0]
    assert fbe[3] == "2" and fbe[4] == "0" and fbe[5].startswith("50.0 [")   # e0, e1 only
    table3 = section(text, "Table 3")
    assert table_rows(table3, "b_h3")[0][1] == "(reference)"
    assert table_rows(table3, "a_h0")[0][7].startswith("-100.0")
    pairs = {(r[1], r[2]): r for r in table_rows(section(text, "Paired"), "b_h3")}
    assert pairs[("fbe", "all")][3] == "2" and pairs[("fbe", "all")][4].startswith("50.0")
    with pytest.raises(SystemExit):
        main([str(long_dir), "--reference", "nope"])
    with pytest.raises(SystemExit):
        main([str(long_dir), "--with", str(main_dir)])        # not a run directory
    with pytest.raises(ValueError, match="nope"):
        write_eval_report(long_dir, reference="nope")


def test_table3_takes_a_left_out_key_at_the_planners_default(tmp_path):
    """The main evaluation's hsg run names no setting; an ablation names them all. ``{}``
    is horizon 3, levels 2 and evidence on, so H = 0 differs in one setting and the
    named-out default run is the same setting (session 9 lost l2h0 from Table 3 this way)."""
    write_run(tmp_path, "hsg", "hsg", {}, {"e0": "success", "e1": "success"},
              commit="0123456789ab")
    write_run(tmp_path, "l2h0", "hsg", {"planner.levels": "2", "planner.horizon": "0"},
              {"e0": "never", "e1": "success"})
    write_run(tmp_path, "l2h3", "hsg", {"levels": "2", "horizon": "3", "evidence": "true"},
              {"e0": "success", "e1": "success"})
    write_run(tmp_path, "noev", "hsg", {"evidence": "false"}, {"e0": "success", "e1": "never"})
    write_run(tmp_path, "l1h0", "hsg", {"levels": 1, "horizon": 0}, {"e0": "never", "e1": "never"})
    write_run(tmp_path, "one_ru", "hsg", {"rollout": "uniform", "replan": "steps"},
              {"e0": "never", "e1": "success"})
    assert main([str(tmp_path), "--reference", "hsg"]) == 0
    report = (tmp_path / "report.md").read_text()
    runs = section(report, "Runs")
    assert table_rows(runs, "hsg")[0][-1] == "0123456789ab"     # run.json's commit
    assert table_rows(runs, "l2h0")[0][-1] == "-"               # an older run: none
    # a run resumed at other code names each commit with its episodes
    path = tmp_path / "hsg" / "episodes.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    rows[1]["commit"] = "fedcba987654"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    write_eval_report(tmp_path, reference="hsg")
    runs = section((tmp_path / "report.md").read_text(), "Runs")
    assert table_rows(runs, "hsg")[0][-1] == "0123456789ab (1), fedcba987654 (1)"
    table3 = section(report, "Table 3")
    assert table_rows(table3, "l2h0")[0][1] == "horizon=0"
    assert table_rows(table3, "l2h0")[0][7].startswith("-50.0")
    assert table_rows(table3, "l2h3")[0][1] == "(same)"
    assert table_rows(table3, "noev")[0][1] == "evidence=false"
    assert table_rows(table3, "l1h0") == []        # two settings: the curve's
    assert "1 hsg run(s) that differ in levels and horizon together" in table3
    # an ablation of several settings that is no point of the curve (issue 23's one r_u)
    one_ru = table_rows(table3, "one_ru")[0]
    assert one_ru[1] == "replan=steps, rollout=uniform"
    assert one_ru[9].startswith("-50.0") and one_ru[10].startswith("-0.")   # all episodes


def test_runs_on_different_package_versions_are_flagged(tmp_path):
    same = {"python": "3.11.9", "numpy": "2.4.6", "scikit-fmm": "2025.6.23"}
    write_run(tmp_path, "a", "hsg", {}, {"e0": "success"}, environment=same)
    write_run(tmp_path, "b", "greedy-semantic", {}, {"e0": "success"}, environment=same)
    assert main([str(tmp_path)]) == 0
    assert "## Environments differ" not in (tmp_path / "report.md").read_text()
    write_run(tmp_path, "c", "fbe", {}, {"e0": "never"}, environment={**same, "numpy": "2.5.5"})
    write_run(tmp_path, "d", "oracle", {}, {"e0": "success"})          # an older run
    assert main([str(tmp_path)]) == 0
    env = section((tmp_path / "report.md").read_text(), "Environments differ")
    assert "Not recorded: d." in env
    assert [row[:2] for row in (table_rows(env, n)[0] for n in "abc")] == \
        [["a", "2.4.6"], ["b", "2.4.6"], ["c", "2.5.5"]]
    assert "scikit-fmm" not in env                  # the same everywhere: not listed


def test_irregular_service_events_are_listed_per_run_and_normal_traffic_is_not(tmp_path):
    write_run(tmp_path, "fbe", "fbe", {}, {"e0": "success"},
              counters={"planner": {"planner.reason.explore": 40, "sim.step.requests": 41},
                        "mapper": {"mapper.updates": 41}})
    write_run(tmp_path, "hsg", "hsg", {}, {"e0": "success"},
              counters={"planner": {"planner.graph_late": 2, "planner.reason.explore": 30,
                                    "planner.prior_errors.timeout": 0},
                        "hsg": {"hsg.descriptions_late": 1, "hsg.updates": 5,
                                "mapper.update.queue_overflow": 3}})
    write_run(tmp_path, "old", "hsg", {}, {"e0": "success"})      # before the counters
    runs = {r.name: r for r in load_runs(tmp_path)}
    assert runs["fbe"].irregular() == {}
    assert runs["hsg"].irregular() == {"hsg: hsg.descriptions_late": 1,
                                       "hsg: mapper.update.queue_overflow": 3,
                                       "planner: planner.graph_late": 2}
    text = section(write_eval_report(tmp_path).read_text(), "Irregular service events")
    assert table_rows(text, "fbe") == [["fbe", "none", ""]]
    assert [r[1:] for r in table_rows(text, "hsg")] == [
        ["hsg: hsg.descriptions_late", "1"], ["hsg: mapper.update.queue_overflow", "3"],
        ["planner: planner.graph_late", "2"]]
    assert table_rows(text, "old") == [["old", "not recorded", ""]]


# e2 in [0, 5); e3, e4 (on the edge) and e5 in [5, 10); e0 in [10, 15); e1 (on the edge) in
# [15, ∞). e5's line records no family (an older line): custom.
FAMILIES = {"e0": "apartment", "e1": "apartment", "e2": "villa", "e3": "villa", "e4": "villa"}


@pytest.fixture
def family_runs(tmp_path):
    # fbe walks twice the shortest path on e0 (SPL 0.5)
    write_run(tmp_path, "fbe", "fbe", {},
              {"e0": "success", "e1": "wrong_stop", "e2": "stuck", "e3": "never",
               "e4": "success", "e5": "wrong_stop"}, families=FAMILIES)
    write_run(tmp_path, "hsg", "hsg", {},
              {"e0": "success", "e1": "success", "e2": "success", "e3": "seen",
               "e4": "success", "e5": "never"}, families=FAMILIES)
    return tmp_path


def test_the_report_breaks_the_results_down_by_d0_bin_and_house_family(family_runs):
    report = write_eval_report(family_runs).read_text()
    text = section(report, "By start distance and house family")
    by_d0 = text.split("### By d0")[1].split("###")[0]
    cells = {(r[0], r[1]): r for r in table_rows(by_d0, "[0, 5)") + table_rows(by_d0, "[5, 10)")
             + table_rows(by_d0, "[10, 15)") + table_rows(by_d0, "[15, ∞)")}
    # n, SR %, SPL, wrong stops % per cell
    assert cells[("[0, 5)", "fbe")][2:4] == ["1", "0.0 [0.0, 79.3]"]        # e2: stuck
    assert cells[("[0, 5)", "hsg")][4] == "1.000"                           # no interval at n 1
    fbe_mid = cells[("[5, 10)", "fbe")]                                     # e3, e4, e5
    assert fbe_mid[2] == "3" and fbe_mid[3].startswith("33.3 [")
    # SPL (0 + 1 + 0) / 3; its normal interval, 0.333 ± 0.653, clipped at 0
    assert fbe_mid[4].startswith("0.333 [0.000, 0.98")
    assert fbe_mid[7].startswith("33.3 [")                                  # e5 of 3
    assert cells[("[5, 10)", "hsg")][7].startswith("0.0 [")
    assert cells[("[10, 15)", "fbe")][3:5] == ["100.0 [20.7, 100.0]", "0.500"]
    assert cells[("[15, ∞)", "fbe")][7] == "100.0 [20.7, 100.0]"            # e1: wrong stop
    assert cells[("[15, ∞)", "hsg")][3] == "100.0 [20.7, 100.0]"
    assert "![SR and SPL against d0 per run](breakdown.png)" in text
    image = cv2.imread(str(family_runs / "breakdown.png"))
    assert image is not None and image.shape[0] > 100 and image.std() > 0

    by_family = text.split("### By house family")[1].split("###")[0]
    fam = {(r[0], r[1]): r for name in ("apartment", "villa", "custom")
           for r in table_rows(by_family, name)}
    assert [fam[(f, "fbe")][2] for f in ("apartment", "villa", "custom")] == ["2", "3", "1"]
    assert fam[("apartment", "fbe")][3].startswith("50.0 [")
    assert fam[("apartment", "fbe")][4].startswith("0.250 [0.000, ")       # (0.5 + 0) / 2
    assert fam[("villa", "hsg")][3].startswith("66.7 [")
    assert fam[("custom", "fbe")][7] == "100.0 [20.7, 100.0]"               # e5, old line

    # paired hsg − fbe per group: on e2 +100 pp / +1; apartment (e0, e1) +50 pp / +0.75
    paired = text.split("### Paired differences by d0 and family")[1]
    rows = {r[2]: r for r in table_rows(paired, "hsg")}
    assert rows["d0 [0, 5)"][3:6] == ["1", "100.0", "1.000"]
    assert rows["d0 [5, 10)"][3:6] == ["3", "0.0 [0.0, 0.0]", "0.000 [0.000, 0.000]"]
    assert rows["family apartment"][3] == "2"
    assert rows["family apartment"][4].startswith("50.0 [")
    assert rows["family apartment"][5].startswith("0.750 [")
    assert rows["family custom"][3:5] == ["1", "0.0"]


def test_table1_reports_the_share_of_wrong_stops(family_runs):
    report = write_eval_report(family_runs).read_text()
    text = section(report, "Table 1")
    assert "wrong stops % of episodes" in text
    assert table_rows(text, "fbe")[0][9].startswith("33.3 [")     # e1, e5 of 6
    assert table_rows(text, "hsg")[0][9].startswith("0.0 [0.0, ")
    assert table_rows(text, "fbe")[1][9] == "50.0 [9.5, 90.5]"    # d0 > 10 m: e0, e1


def test_paired_intervals_stay_within_the_range_of_a_difference():
    """A mean of per-episode differences of shares lies in [-1, 1] (SR in [-100, 100] pp)
    and so does each bootstrap mean: the percentile interval needs no clipping."""
    for diffs in ([1.0] * 6, [-1.0] * 5 + [1.0], [1.0, 1.0, 0.0]):
        lo, hi = paired_bootstrap(diffs)["ci95"]
        assert -1.0 <= lo <= hi <= 1.0
    assert paired_bootstrap([100.0] * 4)["ci95"] == [100.0, 100.0]


def test_a_truncated_or_undecodable_line_is_reported_and_the_rest_kept(tmp_path, caplog):
    """issue 26: the report and --resume crashed on a line a killed run left half written
    or on bytes that are not UTF-8."""
    import logging

    from hsgnav.episodes.model import Episode
    from hsgnav.eval_runs import load_run
    from hsgnav.report import read_result_lines

    write_run(tmp_path, "r", "fbe", {}, {"e0": "success", "e1": "never"})
    path = tmp_path / "r" / "episodes.jsonl"
    path.write_bytes(path.read_bytes() + b'{"agent": "fbe", "epis\n\xff\xfe not utf-8\n')
    run = load_run(tmp_path / "r")
    assert len(run.metrics) == 2 and run.errors == 2
    assert [why for _, why in run.error_list] == ["unreadable line"] * 2
    episodes = [Episode(episode_id=e, scene_id="two_rooms", task="objectnav",
                        start_position=(0.0, 0.0), start_yaw_rad=0.0,
                        object_category="bed", goal_object_ids=("o1",)) for e in ("e0", "e1")]
    caplog.set_level(logging.WARNING, logger="hsgnav.report")
    assert read_result_lines(path, episodes) == {}   # no crash (these lines are another
    #                                                  episode file's), the rest reported
    assert "2 unreadable line(s) skipped (line 3, 4)" in caplog.text


def test_what_interrupted_an_episode_is_kept_on_its_line_and_read_back(tmp_path):
    """issue 26: an episode run again after a service died says so on its line, and a
    --resume keeps that."""
    from hsgnav.episodes.model import Episode
    from hsgnav.report import read_result_lines, result_line
    from hsgnav.runner import EpisodeResult
    from tests.golden.samples import SAMPLES

    episode = Episode(episode_id="e0", scene_id="two_rooms", task="objectnav",
                      start_position=(0.0, 0.0), start_yaw_rad=0.0, object_category="bed",
                      goal_object_ids=("o1",))
    result = EpisodeResult(episode, SAMPLES["episode_metrics"], None, 3.0,
                           interrupted=("mapper exited (-9)",))
    line = result_line("fbe", result)
    assert '"interrupted": ["mapper exited (-9)"]' in line
    assert "interrupted" not in result_line("fbe", EpisodeResult(episode, None, "x", 1.0))
    path = tmp_path / "episodes.jsonl"
    path.write_text(line)
    assert read_result_lines(path, [episode])["e0"].interrupted == ("mapper exited (-9)",)


def test_table3s_reference_is_the_run_with_the_agents_defaults(tmp_path):
    """issue 27: an ablation listed first became the reference when the plain run was
    there; a run that names its keys at their defaults counts as plain."""
    from hsgnav.eval_runs import defaults_run, load_runs

    episodes = {"e0": "success", "e1": "never"}
    write_run(tmp_path, "a_h0", "hsg", {"planner.hsg.horizon": "0"}, episodes)
    write_run(tmp_path, "b_plain", "hsg", {}, episodes)
    write_run(tmp_path, "c_named", "hsg", {"planner.hsg.horizon": "3"}, episodes)
    runs = [r for r in load_runs(tmp_path) if r.agent == "hsg"]
    assert [r.name for r in runs] == ["a_h0", "b_plain", "c_named"]
    assert defaults_run(runs).name == "b_plain"
    assert defaults_run([runs[0], runs[2]]).name == "c_named"   # horizon 3 is the default
    assert defaults_run([runs[0]]).name == "a_h0"               # none plain: the first
    table3 = section(write_eval_report(tmp_path).read_text(), "Table 3")
    assert table_rows(table3, "b_plain")[0][1] == "(reference)"
    assert table_rows(table3, "a_h0")[0][1] == "horizon=0"


def test_a_textnav_set_adds_the_wrong_instance_stops_to_table1(tmp_path):
    """issue 25's TextNav table: the share of episodes that stopped at another instance;
    an ObjectNav set's table has no such column."""
    from hsgnav.eval_report import WRONG_INSTANCE_COLUMN

    (tmp_path / "objectnav").mkdir()
    write_run(tmp_path / "objectnav", "fbe", "fbe", {}, {"e0": "success"})
    assert WRONG_INSTANCE_COLUMN not in write_eval_report(tmp_path / "objectnav").read_text()
    textnav = tmp_path / "textnav"
    textnav.mkdir()
    write_run(textnav, "hsg", "hsg", {}, {"e0": "success", "e1": "wrong_instance",
                                          "e2": "wrong_stop", "e3": "never"})
    lines = (textnav / "hsg" / "episodes.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    for row in rows:
        row["episode"]["task"] = "textnav"
    (textnav / "hsg" / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    table1 = section(write_eval_report(textnav).read_text(), "Table 1")
    assert WRONG_INSTANCE_COLUMN in table1
    overall = table_rows(table1, "hsg")[0]
    assert overall[-2].startswith("50.0 [") and overall[-1].startswith("25.0 [")  # 2, 1 of 4
