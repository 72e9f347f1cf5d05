"""``hsgnav bench make``: the benchmark's files from fixed seeds (issue 21, point 5)."""

from __future__ import annotations

import json

import pytest

from hsgnav import bench, cli
from hsgnav.episodes.model import load_episodes
from hsgnav.scene.model import load_scene


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_quick_bench_is_the_same_bytes_twice_and_a_subset_of_families(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli.main(["bench", "make", "--quick", "--out", str(a)]) == 0
    assert "quick: 60 episodes in 12 houses" in capsys.readouterr().out
    bench.make_bench(b, quick=True)
    assert _files(a) == _files(b)  # byte for byte
    manifest = json.loads((a / "bench.json").read_text())
    assert manifest["families"] == {f: bench.QUICK_HOUSES for f in bench.FAMILY_HOUSES}
    assert manifest["sets"]["quick"]["max_steps"] == 500
    episodes = load_episodes(a / "episodes.json.gz")
    assert len(episodes) == 60
    scenes = {p.name: load_scene(p) for p in (a / "scenes").glob("*.scene.json")}
    families = {s.family for s in scenes.values()}
    assert families == set(bench.FAMILY_HOUSES)
    assert all(e.info["family"] == scenes[f"{e.scene_id}.scene.json"].family
               for e in episodes)
    first_houses = list(dict.fromkeys(e.scene_id for e in episodes))[:4]
    assert {scenes[f"{h}.scene.json"].family for h in first_houses} == families  # any prefix
    long = sum(e.info["geodesic_distance_m"] > 10.0 for e in episodes)
    assert long / len(episodes) >= 0.4


@pytest.mark.timeout(300)   # three sets built: 116 s with three evaluations beside it
def test_dev_set_is_the_quick_shape_in_other_houses(tmp_path, capsys):
    """``--dev``, the set to tune on: the quick set's shape, its own houses and seeds, the
    same bytes twice."""
    a, b, q = tmp_path / "a", tmp_path / "b", tmp_path / "q"
    assert cli.main(["bench", "make", "--dev", "--out", str(a)]) == 0
    assert "dev: 60 episodes in 12 houses" in capsys.readouterr().out
    bench.make_bench(b, dev=True)
    assert _files(a) == _files(b)
    bench.make_bench(q, quick=True)
    dev_eps, quick_eps = (load_episodes(d / "episodes.json.gz") for d in (a, q))
    assert len(dev_eps) == len(quick_eps) == 60
    assert {e.scene_id.split("_", 1)[0] for e in dev_eps} == {"dev"}
    dev_layouts = {p.read_bytes().split(b'"objects"')[0] for p in (a / "scenes").iterdir()}
    quick_layouts = {p.read_bytes().split(b'"objects"')[0] for p in (q / "scenes").iterdir()}
    assert not dev_layouts & quick_layouts
    assert json.loads((a / "bench.json").read_text())["made_by"] == "hsgnav bench make --dev"
