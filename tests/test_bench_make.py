"""``hsgnav bench make``: the benchmark's files from fixed seeds (issue 21, point 5)."""

from __future__ import annotations

import hashlib
import json
from collections import Counter

import pytest

from hsgnav import bench, cli
from hsgnav.episodes.model import load_episodes
from hsgnav.scene.model import load_scene, save_scene, scene_to_dict

# sha256 of the quick set's episodes.json.gz and of its scene files with the objects'
# attributes taken out, as the code wrote them before TextNav and attributes (cf3b4ff):
# issue 25 adds files and fields, and moves no ObjectNav episode.
QUICK_EPISODES_SHA256 = "aeb76546dae4dea409889e781f414b0ac59ded50f947a1477db76268a43dd377"
QUICK_SCENES_SHA256 = "6943da47d9b34e05a546c0e964212afc889bc6af49f9cf4aa40efa97671ee4d0"
# sha256 of every file of `bench make --quick` (path and bytes, in path order) at 63a1ccb:
# a build gives these bytes on any machine (it was built twice per run before; the pin
# says the same at half the time). A change that moves a file updates it, and says so.
# Session 27: textnav.json.gz alone moved (a shade's hue counts loosely: 1 of 24 texts).
QUICK_BENCH_SHA256 = "0e5b5a01e9e2d1ef7e8245564b952c218ab4108f9266d9bbb7d566a1aa423a22"


def _tree_sha256(root) -> str:
    h = hashlib.sha256()
    for path, data in _files(root).items():
        h.update(path.encode() + b"\0" + data)
    return h.hexdigest()


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _scenes_without_attributes_sha256(scenes_dir) -> str:
    h = hashlib.sha256()
    for path in sorted(scenes_dir.glob("*.scene.json")):
        raw = json.loads(path.read_text())
        for obj in raw["objects"]:
            obj.pop("attributes", None)
        h.update((json.dumps(raw, indent=1) + "\n").encode())
    return h.hexdigest()


@pytest.fixture(scope="module")
def quick_bench(tmp_path_factory):
    """`hsgnav bench make --quick`, built once: its folder and what it printed."""
    out = tmp_path_factory.mktemp("quick")
    import contextlib
    import io

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(["bench", "make", "--quick", "--out", str(out)]) == 0
    return out, printed.getvalue()


@pytest.fixture(scope="module")
def quick_houses(quick_bench):
    """The quick set's 12 houses (those of the build), for the tests that only read them."""
    out, _ = quick_bench
    scenes = [load_scene(p) for p in (out / "scenes").glob("*.scene.json")]
    return sorted(scenes, key=bench._index)      # in bench_houses' order


def _check_textnav(episodes, scenes_dir, per_house: int) -> None:
    houses = {e.scene_id for e in episodes}
    assert len(episodes) == per_house * len(houses)
    scenes = {h: load_scene(scenes_dir / f"{h}.scene.json") for h in houses}
    for e in episodes:
        (goal,) = e.goal_object_ids
        assert e.task == "textnav" and e.instance_text.startswith("the ")
        same = [o for o in scenes[e.scene_id].objects if o.category == e.object_category]
        assert len(same) >= 2 and goal in {o.id for o in same}
    same_category = sum(e.info["distractors"] > 0 for e in episodes) / len(episodes)
    other_room = sum(e.info["distractors_other_room"] > 0 for e in episodes) / len(episodes)
    assert same_category >= 0.7 and other_room >= 0.3


@pytest.mark.timeout(300)   # with its TextNav set (issue 25)
def test_quick_bench_is_the_pinned_bytes_and_a_subset_of_families(quick_bench):
    a, printed = quick_bench
    assert "quick: 60 episodes in 12 houses" in printed
    assert _tree_sha256(a) == QUICK_BENCH_SHA256  # byte for byte, every file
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
    assert hashlib.sha256((a / "episodes.json.gz").read_bytes()).hexdigest() == \
        QUICK_EPISODES_SHA256
    assert _scenes_without_attributes_sha256(a / "scenes") == QUICK_SCENES_SHA256
    textnav = manifest["sets"]["textnav_quick"]
    assert textnav["task"] == "textnav" and textnav["file"] == bench.TEXTNAV_FILE
    _check_textnav(load_episodes(a / bench.TEXTNAV_FILE), a / "scenes",
                   bench.QUICK_TEXTNAV_PER_HOUSE)


def test_dev_set_is_the_quick_shape_in_other_houses(quick_houses):
    """``--dev``, the set to tune on: the quick set's shape (the same code picks its
    episodes: 5 a house, the quick set's test builds them), its own houses and seeds."""
    dev = bench.bench_houses(quick=False, dev=True)
    assert len(dev) == len(quick_houses) == 12
    assert {s.id.split("_", 1)[0] for s in dev} == {"dev"}
    assert Counter(s.family for s in dev) == Counter(s.family for s in quick_houses)

    def layout(scene) -> str:
        return json.dumps(scene_to_dict(scene)["rooms"])
    assert not {layout(s) for s in dev} & {layout(s) for s in quick_houses}
    assert bench.DEV_SCENE_SEED != bench.SCENE_SEED
    assert bench.DEV_EPISODE_SEED != bench.EPISODE_SEED


@pytest.mark.timeout(300)
def test_the_textnav_set_has_at_least_200_episodes_in_the_benchmarks_houses(tmp_path,
                                                                         quick_houses):
    """Issue 25: 5 TextNav episodes in every one of the 48 houses (so 240), a same-category
    distractor in every one (>= 70 % asked), one in another room in >= 30 %. Built here on
    the quick set's 12 houses, which are the main set's first three of each family with
    the main set's seeds (the 48 take 150 s; `hsgnav bench make` prints the whole set's
    count and shares)."""
    assert bench.TEXTNAV_PER_HOUSE * sum(bench.FAMILY_HOUSES.values()) >= 200
    scenes = quick_houses
    textnav = bench.textnav_set(scenes, quick=False)
    assert textnav.name == "textnav"
    assert len(textnav.episodes) == bench.TEXTNAV_PER_HOUSE * len(scenes)
    for scene in scenes:
        save_scene(scene, tmp_path / f"{scene.id}.scene.json")
    _check_textnav(list(textnav.episodes), tmp_path, bench.TEXTNAV_PER_HOUSE)
    shares = textnav.describe()["distractors"]
    assert shares["same_category"] >= 0.7 and shares["other_room"] >= 0.3
