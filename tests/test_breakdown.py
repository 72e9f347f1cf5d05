"""hsgnav.breakdown: the d0 bins and families of episode lines, and the per-run summary
(``summary.json``, ``summary.md``) that uses them."""

from __future__ import annotations

import json

import msgspec

from hsgnav.breakdown import D0_BIN_EDGES_M, breakdown, d0_bin, d0_bin_labels, episode_family
from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.episodes.model import Episode
from hsgnav.report import write_results
from hsgnav.runner import EpisodeResult
from tests.test_eval_report import D0, outcome, table_rows


def test_d0_bins_are_left_closed_and_the_last_one_is_open():
    assert d0_bin_labels() == ("[0, 5)", "[5, 10)", "[10, 15)", "[15, ∞)")
    assert len(d0_bin_labels()) == len(D0_BIN_EDGES_M)
    assert [d0_bin(d) for d in (0.0, 4.999, 5.0, 9.99, 10.0, 14.9, 15.0, 80.0)] == [
        "[0, 5)", "[0, 5)", "[5, 10)", "[5, 10)", "[10, 15)", "[10, 15)", "[15, ∞)",
        "[15, ∞)"]
    assert d0_bin(12.0, (0.0, 10.0)) == "[10, ∞)"


def test_an_episode_line_without_a_family_is_custom():
    assert episode_family({"episode_id": "e0", "info": {"family": "villa"}}) == "villa"
    assert episode_family({"episode_id": "e0", "info": {"geodesic_distance_m": 3.0}}) == \
        "custom"
    assert episode_family({"episode_id": "e0"}) == "custom"
    assert episode_family({"episode_id": "e0", "info": {"family": ""}}) == "custom"
    assert episode_family(None) == "custom"


def _metrics(ep: str, kind: str) -> EpisodeMetrics:
    return msgspec.convert(outcome(ep, kind), EpisodeMetrics)


def test_every_bin_is_listed_and_each_cell_holds_its_episodes():
    items = [_metrics("e2", "success"), _metrics("e3", "wrong_stop"), _metrics("e4", "never")]
    cells = breakdown(items, {"e2": "villa", "e3": "villa"})
    assert list(cells["d0_m"]) == list(d0_bin_labels())
    assert [c["count"] for c in cells["d0_m"].values()] == [1, 2, 0, 0]
    assert cells["d0_m"]["[10, 15)"]["SR"]["mean"] is None          # empty, well formed
    assert cells["d0_m"]["[5, 10)"]["wrong_stop"]["mean"] == 0.5    # e3 of e3, e4
    assert list(cells["family"]) == ["custom", "villa"]              # e4: not in family_of
    assert cells["family"]["villa"]["SR"]["mean"] == 0.5


def test_the_run_summary_holds_the_breakdown(tmp_path):
    def result(ep: str, kind: str, family: str | None) -> EpisodeResult:
        info = {"geodesic_distance_m": D0[ep]} | ({"family": family} if family else {})
        episode = Episode(ep, "two_rooms", "objectnav", (0.0, 0.0), 0.0, "bed", ("o1",),
                          info=info)
        return EpisodeResult(episode, _metrics(ep, kind), None, 1.0)

    results = [result("e0", "success", "villa"), result("e1", "wrong_stop", "villa"),
               result("e3", "never", None),
               EpisodeResult(Episode("e9", "two_rooms", "objectnav", (0.0, 0.0), 0.0, "bed",
                                     ("o1",)), None, "timeout", 0.1)]
    summary = write_results(tmp_path, "hsg", results)
    assert summary["errors"] == 1
    assert summary["overall"]["wrong_stop"]["mean"] == 1 / 3
    assert json.loads((tmp_path / "summary.json").read_text())["breakdown"] == \
        json.loads(json.dumps(summary["breakdown"]))
    assert {f: c["count"] for f, c in summary["breakdown"]["family"].items()} == \
        {"custom": 1, "villa": 2}
    text = (tmp_path / "summary.md").read_text()
    assert table_rows(text, "[10, 15)")[0][1:5] == ["hsg", "1", "100.0 [20.7, 100.0]",
                                                   "1.000"]                     # e0
    assert table_rows(text, "[15, ∞)")[0][7] == "100.0 [20.7, 100.0]"    # e1: wrong stop
    assert table_rows(text, "custom")[0][2:4] == ["1", "0.0 [0.0, 79.3]"]    # e3
    assert table_rows(text, "[0, 5)")[0][2:4] == ["0", "-"]
    assert "wrong stops % of episodes" in text.splitlines()[0]
