"""The benchmark of issue 21 from fixed seeds: ``hsgnav bench make``.

48 houses, 12 of each family (hallway, wings, suites, open-plan), contents of the mixed
household styles with the default surprise; 10 ObjectNav episodes a house, at least half
of them with d0 > 10 m where the house has such starts (500 steps); and for the wings a far
set, 5 episodes a house with d0 >= 15 m (1000 steps); and the surprise curve: 10 hallway
houses drawn at surprise 0, 0.15 and 0.3 (the same layouts and seeds, only the contents
move), 10 episodes each (500 steps). ``--quick`` writes the first 3
houses of each family with their first 5 episodes: a 60-episode subset of the same files,
for a look in minutes. ``--dev`` writes a set of the quick set's shape (3 houses a family,
5 episodes each) from other seeds, with house ids ``dev_{family}_NNNN``: the set to tune
on, so that nothing is tuned on the episodes it is reported on. Everything is a pure
function of the seeds below, so the same command writes the same bytes on every machine (a
test runs it twice).

The TextNav set (issue 25), ``textnav.json.gz`` in the main set's houses: 5 episodes a
house whose goal is one described instance of a category the house holds at least twice
(:mod:`hsgnav.episodes.textnav`), 240 in all, from seeds of their own (``--quick`` and
``--dev``: 2 a house, ``textnav_quick`` the first of the full set's).

The files: ``scenes/*.scene.json``, ``episodes.json.gz`` (the main set),
``textnav.json.gz``, ``far.json.gz`` (wings), ``curve/surprise_P/`` (scenes and episodes
of each level; neither with --quick), and ``bench.json``, which says what each set is
(its task, and for TextNav its distractor shares), how many steps it is run for, and the
command that made it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from hsgnav.episodes.generate import generate_episodes
from hsgnav.episodes.model import Episode, save_episodes
from hsgnav.episodes.textnav import distractor_shares, generate_textnav_episodes
from hsgnav.metrics import LONG_EPISODE_D0_M
from hsgnav.scene import styles
from hsgnav.scene.generator import generate_houses
from hsgnav.scene.model import Scene, save_scene

BENCH_FORMAT = "hsgnav-bench/1"
FAMILY_HOUSES = {"hallway": 12, "wings": 12, "suites": 12, "open-plan": 12}
SCENE_SEED = 2100  # family k (in FAMILY_HOUSES order) draws its houses from SCENE_SEED + k
EPISODE_SEED = 2200  # house i of family k: EPISODE_SEED + 1000 k + i (far: + 500)
PER_HOUSE = 10
LONG_FRACTION = 0.5  # of a house's episodes at least, with d0 > 10 m (where it has starts)
MAX_STEPS = 500
FAR_FAMILY = "wings"
FAR_PER_HOUSE = 5
FAR_MIN_D0_M = 15.0
FAR_MAX_STEPS = 1000
CURVE_FAMILY = "hallway"  # the surprise curve: one family, the same houses at each level
CURVE_HOUSES = 10
CURVE_SEED = 2150
CURVE_SURPRISES = (0.0, 0.15, 0.3)
DEV_SCENE_SEED = 2900  # the tuning set (--dev): family k from DEV_SCENE_SEED + k ...
DEV_EPISODE_SEED = 9200  # ... house i of family k: DEV_EPISODE_SEED + 1000 k + i
QUICK_HOUSES = 3  # per family (--quick and --dev)
QUICK_PER_HOUSE = 5
TEXTNAV_SEED = 2500  # TextNav, house i of family k: TEXTNAV_SEED + 1000 k + i
DEV_TEXTNAV_SEED = 9500  # ... of the tuning set's houses
TEXTNAV_PER_HOUSE = 5
QUICK_TEXTNAV_PER_HOUSE = 2  # --quick (the first of each house's) and --dev
TEXTNAV_FILE = "textnav.json.gz"
DETECTOR = "realistic"


@dataclass(frozen=True)
class BenchSet:
    name: str
    file: str
    max_steps: int
    episodes: tuple[Episode, ...]
    task: str = "objectnav"

    def describe(self) -> dict:
        long = sum(e.info["geodesic_distance_m"] > LONG_EPISODE_D0_M for e in self.episodes)
        out = {"file": self.file, "task": self.task, "max_steps": self.max_steps,
               "episodes": len(self.episodes),
               "houses": len({e.scene_id for e in self.episodes}),
               "share_d0_over_10m": round(long / max(len(self.episodes), 1), 3)}
        if self.task == "textnav":
            out["distractors"] = distractor_shares(self.episodes)
        return out


def bench_houses(quick: bool, dev: bool = False) -> list[Scene]:
    """Every family's houses, ids ``{family}_NNNN`` (open-plan as ``open_plan``); with
    ``dev``, the tuning set's, ``dev_{family}_NNNN`` from their own seeds."""
    scenes = []
    for k, (family, count) in enumerate(FAMILY_HOUSES.items()):
        n = QUICK_HOUSES if quick or dev else count  # house i does not depend on the count
        prefix = ("dev_" if dev else "") + family.replace("-", "_")
        scenes += generate_houses(n, (DEV_SCENE_SEED if dev else SCENE_SEED) + k,
                                  prefix=prefix, family=family, style=styles.MIXED,
                                  surprise=styles.SURPRISE_DEFAULT)
    return scenes


def _index(scene: Scene) -> tuple[int, int]:
    family = list(FAMILY_HOUSES).index(scene.family)
    return family, int(scene.id.rsplit("_", 1)[1])


def main_set(scenes: list[Scene], quick: bool, dev: bool = False) -> BenchSet:
    """Houses in round-robin order of the families (hallway_0000, wings_0000, suites_0000,
    open_plan_0000, hallway_0001, ...), so that any prefix (``hsgnav eval --limit N``, a
    set run in slices across sessions with --resume) holds every family alike."""
    episodes: list[Episode] = []
    for scene in sorted(scenes, key=lambda s: _index(s)[::-1]):
        k, i = _index(scene)
        seed = (DEV_EPISODE_SEED if dev else EPISODE_SEED) + 1000 * k + i
        some = generate_episodes(scene, count=PER_HOUSE, seed=seed,
                                 long_fraction_min=LONG_FRACTION)
        episodes += some[:QUICK_PER_HOUSE] if quick or dev else some
    name = "dev" if dev else "quick" if quick else "main"
    return BenchSet(name, "episodes.json.gz", MAX_STEPS, tuple(episodes))


def textnav_set(scenes: list[Scene], quick: bool, dev: bool = False) -> BenchSet:
    """TextNav (:mod:`hsgnav.episodes.textnav`) in the main set's houses and order:
    TEXTNAV_PER_HOUSE a house (the first QUICK_TEXTNAV_PER_HOUSE with ``quick`` or
    ``dev``), from seeds of their own, so that no ObjectNav file moves."""
    episodes: list[Episode] = []
    for scene in sorted(scenes, key=lambda s: _index(s)[::-1]):
        k, i = _index(scene)
        seed = (DEV_TEXTNAV_SEED if dev else TEXTNAV_SEED) + 1000 * k + i
        some = generate_textnav_episodes(scene, count=TEXTNAV_PER_HOUSE, seed=seed,
                                         long_fraction_min=LONG_FRACTION)
        episodes += some[:QUICK_TEXTNAV_PER_HOUSE] if quick or dev else some
    name = "textnav" + ("_dev" if dev else "_quick" if quick else "")
    return BenchSet(name, TEXTNAV_FILE, MAX_STEPS, tuple(episodes), task="textnav")


def far_set(scenes: list[Scene]) -> BenchSet:
    episodes: list[Episode] = []
    for scene in scenes:
        if scene.family == FAR_FAMILY:
            k, i = _index(scene)
            episodes += generate_episodes(scene, count=FAR_PER_HOUSE,
                                          seed=EPISODE_SEED + 1000 * k + 500 + i,
                                          min_d0_m=FAR_MIN_D0_M)
    return BenchSet("far", "far.json.gz", FAR_MAX_STEPS, tuple(episodes))


def curve_sets(out: Path) -> list[tuple[BenchSet, list[Scene]]]:
    """The surprise curve: the same hallway houses at each level, with their episodes."""
    made = []
    for p in CURVE_SURPRISES:
        scenes = generate_houses(CURVE_HOUSES, CURVE_SEED, prefix="curve",
                                 family=CURVE_FAMILY, style=styles.MIXED, surprise=p)
        episodes: list[Episode] = []
        for i, scene in enumerate(scenes):
            episodes += generate_episodes(scene, count=PER_HOUSE, seed=CURVE_SEED + i,
                                          long_fraction_min=LONG_FRACTION)
        name = f"surprise_{p:.2f}"
        made.append((BenchSet(name, f"curve/{name}/episodes.json.gz", MAX_STEPS,
                              tuple(episodes)), scenes))
    return made


def _write(out: Path, bench_set: BenchSet, scenes: list[Scene]) -> None:
    scenes_dir = (out / bench_set.file).parent / "scenes"
    scenes_dir.mkdir(parents=True, exist_ok=True)
    for scene in scenes:
        save_scene(scene, scenes_dir / f"{scene.id}.scene.json")
    save_episodes(list(bench_set.episodes), out / bench_set.file)


def make_bench(out: Path, quick: bool = False, dev: bool = False) -> dict:
    """Write the benchmark (``quick``: its subset; ``dev``: the tuning set) into ``out``;
    returns what ``bench.json`` says."""
    if quick and dev:
        raise ValueError("quick and dev: one or the other")
    scenes = bench_houses(quick, dev)
    made = [(main_set(scenes, quick, dev), scenes), (textnav_set(scenes, quick, dev), [])]
    if not quick and not dev:
        made += [(far_set(scenes), [])] + curve_sets(out)  # far: the main set's houses
    for bench_set, set_scenes in made:
        _write(out, bench_set, set_scenes)
    sets = [bench_set for bench_set, _ in made]
    manifest = {
        "format": BENCH_FORMAT,
        "made_by": "hsgnav bench make" + (" --quick" if quick else " --dev" if dev else ""),
        "families": {f: sum(s.family == f for s in scenes) for f in FAMILY_HOUSES},
        "contents": {"style": styles.MIXED, "surprise": styles.SURPRISE_DEFAULT},
        "seeds": ({"scenes": DEV_SCENE_SEED, "episodes": DEV_EPISODE_SEED,
                   "textnav": DEV_TEXTNAV_SEED} if dev else
                  {"scenes": SCENE_SEED, "episodes": EPISODE_SEED, "textnav": TEXTNAV_SEED}),
        "detector": DETECTOR,
        "sets": {s.name: s.describe() for s in sets},
        "curve": {"family": CURVE_FAMILY, "houses": CURVE_HOUSES,
                  "surprise": list(CURVE_SURPRISES)},
        "run": {s.name: f"hsgnav eval --episodes {s.file} --scenes "
                        f"{Path(s.file).parent / 'scenes'} --detector {DETECTOR} "
                        f"--max-steps {s.max_steps} --run hsg --run greedy-semantic --run fbe "
                        "--run oracle --out runs/" + s.name
                for s in sets},
    }
    (out / "bench.json").write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    return manifest
