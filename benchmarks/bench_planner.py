"""Latency of one decision of the hsg agent (paper Sec. 5, Alg. 1) on generated houses.

Target (the issue): one decision (region + zone POUCT) <= 100 ms median at the default
simulation count (``HsgSettings``: horizon 3, 300 simulations, 2 levels) on one core.

Inputs (built before any timing). Houses ``generate_houses(--houses, --seed)``; each its GT
map (``bench_hsg.gt_states``: FREE / OCCUPIED inside the house, UNKNOWN beyond), shifted so
that the map's origin is (0, 0). The rooms are ordered from a seeded start room, each next
room a random one not yet in the order that touches one in it (a FREE cell of one
4-adjacent to a FREE cell of the other: a doorway). Partly known maps, ``--stages`` of each
kind per house:

* *rooms k/n*: the first k rooms of the order known, k spread over 1 .. n - 1: their cells,
  the FREE cells reachable from them through FREE cells within ``REVEAL_M`` (a doorway's
  first cells beyond it) and the OCCUPIED cells within ``REVEAL_M`` of those (walls,
  furniture edges); everything else UNKNOWN. Objects: those of the known rooms. Frontiers
  lie at the doorways to unknown rooms;
* *radius d m*: the FREE cells within geodesic distance d (FMM through FREE cells) of the
  start room's middle, d spread over 20 .. 80 % of the farthest FREE cell, plus the
  OCCUPIED cells within ``REVEAL_M`` of them. Objects: those whose centre cell is known.
  Frontiers are arcs across rooms too (a sensor-range view), split by the mapper.

On each stage's map:

* frontiers: the mapper's own ``FrontierTracker`` (services/mapper/frontiers.py: clusters,
  viewpoints, information gain) on ``OccupancyMap.from_grid``, as the mapper publishes them
  (``frontier_msg``); those without a viewpoint are dropped (the agent's candidates);
* the HSG: ``HsgBuilder.update`` (default settings, offline-backend embeddings through
  ``bench_hsg.Feeder``) on the known map and the scene objects of the revealed rooms
  (``bench_hsg.scene_views``), as a ``SceneGraph`` message (``graph_message``) in a
  ``GraphView``; the descriptions are the builder's composed ones;
* ``--positions`` agent poses per stage: random navigable cells of the largest navigable
  component of the known map (agent radius 0.18 m), random yaw; each a ``MapState`` fed one
  ``MapUpdate`` (grid, pose, frontiers) as the planner service does;
* the target: cycled over the ObjectNav categories; priors of every region and zone
  description from ``OfflineBackend().prior`` (the gateway's offline backend), computed
  before timing and cached.

Timing (``time.perf_counter``, per decision and repeat, a fresh hsg agent each time):
what the agent does when it re-decides (``Hsg.choose`` with a decision due):
``from_agent = agent._from_agent(state)`` (the FMM distance field from the agent),
``chosen = chooser.pick(state, candidates, from_agent)`` and
``commitment.first_of_tour(state, chosen or candidates, from_agent)`` (the open ATSP
tour).
Inside ``_choose`` the levels are timed by wrapping the agent's ``_level`` (belief, travel
costs, ``GraphSim`` and ``POUCT`` set-up: "build") and the returned planner's ``plan`` (the
POUCT search); the region level is the call with ``seed_offset=0``, the zone level the one
with ``seed_offset=1``; "other" is the rest of ``_choose`` (grouping the frontiers by
region / zone). Per decision the median over ``--repeats``; the tables give the median and
p90 of those over all decisions (a level that did not run counts 0). The code is
single-threaded: OMP / OpenBLAS / MKL threads = 1 are set before numpy is imported and the
process is pinned to one core (``--cpu``) when run as a script; two untimed decisions warm
up first.

Sweep, on the same decisions: num_sims 100 / 300 / 1000, horizon 0 / 1 / 3 / 5, levels 1 / 2
(the others at their defaults). ``--profile N``: cProfile of the default setting over all
decisions, the N functions with the largest own time.

    python benchmarks/bench_planner.py [--houses 6] [--seed 1] [--stages 3] [--positions 3]
        [--repeats 5] [--quick] [--profile 0] [--cpu 0] [--family hallway]
        [--set KEY=VALUE ...]

``--family``: the houses' family (``hsgnav scenes generate --family``; ``wings`` for issue
23's 400 m² houses). ``--set``: a ``planner.hsg`` setting of the measured default (e.g.
``--set unexplored=prior --set rollout=uniform --set replan=steps``: the model before
session 18, whose levels are timed in ``Hsg._level``; the default's are
``node_levels.Levels.region_level`` / ``zone_level``); the sweep varies the others from it.
The priors include every region's "a room next to" one.

``--quick``: 1 house, 1 stage of each kind, 2 positions, 1 repeat (a smoke test).
"""

from __future__ import annotations

import argparse
import os
import sys


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1, help="generate_houses seed")
    ap.add_argument("--stages", type=int, default=3, help="exploration stages per house")
    ap.add_argument("--positions", type=int, default=3, help="agent poses per stage")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per decision")
    ap.add_argument("--quick", action="store_true",
                    help="1 house, 1 stage, 2 positions, 1 repeat")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="cProfile the default setting; print the top N functions")
    ap.add_argument("--cpu", type=int, default=0, help="core to pin to; -1: do not pin")
    ap.add_argument("--family", default="hallway", help="the houses' family")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a planner.hsg setting of the measured default (repeatable)")
    args = ap.parse_args(argv)
    if args.quick:
        args.houses, args.stages, args.positions, args.repeats = 1, 1, 2, 1
    return args


ARGS = parse_args() if __name__ == "__main__" else None
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported
if ARGS is not None and ARGS.cpu >= 0 and hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {ARGS.cpu})

import asyncio  # noqa: E402
import cProfile  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import random  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import msgspec  # noqa: E402
import numpy as np  # noqa: E402
from scipy import ndimage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "benchmarks"):  # run as a script from a checkout
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from bench_hsg import Embedder, Feeder, gt_states, room_raster, scene_views  # noqa: E402

from hsgnav.contracts import messages as m  # noqa: E402
from hsgnav.nav.geodesic import distance_field  # noqa: E402
from hsgnav.nav.grid import NavGrid  # noqa: E402
from hsgnav.nav.occupancy import FREE, OCCUPIED, UNKNOWN  # noqa: E402
from hsgnav.scene.generator import generate_houses  # noqa: E402
from hsgnav.scene.model import Scene  # noqa: E402
from services.hsg.service import graph_message  # noqa: E402
from services.mapper.frontiers import FrontierTracker  # noqa: E402
from services.mapper.occupancy import OccupancyMap  # noqa: E402
from services.mapper.service import frontier_msg  # noqa: E402
from services.planner import node_levels  # noqa: E402
from services.planner.agent import Task  # noqa: E402
from services.planner.follower import FollowerSettings, FrontierFollower  # noqa: E402
from services.planner.graph_choice import beyond  # noqa: E402
from services.planner.graph_view import GraphView  # noqa: E402
from services.planner.hsg_agent import Hsg, HsgSettings  # noqa: E402
from services.planner.map_state import MapState  # noqa: E402
from services.vlm_gateway.backends.offline import OfflineBackend  # noqa: E402

REVEAL_M = 0.3            # a stage's known map reaches this far beyond its rooms
AGENT_RADIUS_M = 0.18
TARGETS = ("bed", "toilet", "sofa", "chair", "tv_monitor", "plant")
PARTS = ("from_agent", "region_build", "region_pouct", "zone_build", "zone_pouct",
         "choose_other", "tour", "total")
PART_NAMES = {"from_agent": "distance field (`_from_agent`)",
              "region_build": "region level: belief + costs",
              "region_pouct": "region level: POUCT",
              "zone_build": "zone level: belief + costs",
              "zone_pouct": "zone level: POUCT",
              "choose_other": "`_choose` other (grouping)",
              "tour": "tour (`_first_of_tour`)",
              "total": "**decision (sum)**"}


def default_settings(items: list[str]) -> HsgSettings:
    """HsgSettings with ``--set KEY=VALUE`` items (strings converted to the field types)."""
    pairs = dict(item.split("=", 1) for item in items)
    return msgspec.convert(pairs, HsgSettings, strict=False)

SWEEP = ([("num_sims", v) for v in (100, 300, 1000)]
         + [("horizon", v) for v in (0, 1, 3, 5)]
         + [("levels", v) for v in (1, 2)])


# -- inputs -----------------------------------------------------------------------------

@dataclass
class Case:
    """One decision's inputs (module doc)."""

    house: str
    stage: str
    rooms: int
    target: str
    state: MapState
    view: GraphView
    priors: dict[str, float]
    candidates: list[m.Frontier]
    grid_cells: int
    known_m2: float

    @property
    def regions(self) -> int:
        return len(self.view.layer("region"))

    @property
    def zones(self) -> int:
        return len(self.view.layer("zone"))


def room_order(free_rooms: np.ndarray, n: int, rng: random.Random) -> list[int]:
    """Rooms in the order they are revealed: a random start, then each time a random
    unrevealed room with a doorway to a revealed one (any unrevealed one if none has)."""
    touching: set[tuple[int, int]] = set()
    for a, b in ((free_rooms[:, :-1], free_rooms[:, 1:]), (free_rooms[:-1], free_rooms[1:])):
        both = (a >= 0) & (b >= 0) & (a != b)
        touching.update(zip(a[both].tolist(), b[both].tolist(), strict=True))
    order = [rng.randrange(n)]
    while len(order) < n:
        rest = [r for r in range(n) if r not in order]
        nxt = [r for r in rest if any((o, r) in touching or (r, o) in touching for o in order)]
        order.append(rng.choice(nxt or rest))
    return order


def with_walls(states: np.ndarray, seen_free: np.ndarray, cell_m: float) -> np.ndarray:
    """A known map: ``seen_free`` FREE, the OCCUPIED cells within ``REVEAL_M`` of it (or of
    ``seen_occupied``) OCCUPIED, all else UNKNOWN."""
    near = ndimage.binary_dilation(seen_free, iterations=max(1, round(REVEAL_M / cell_m)))
    out = np.full(states.shape, UNKNOWN, np.uint8)
    out[seen_free] = FREE
    out[near & (states == OCCUPIED)] = OCCUPIED
    return out


def rooms_map(states: np.ndarray, rooms: np.ndarray, known: list[int],
              cell_m: float) -> np.ndarray:
    """A *rooms* stage (module doc): the known rooms plus ``REVEAL_M`` beyond their doors."""
    free = states == FREE
    seen = ndimage.binary_dilation(np.isin(rooms, known) & free,
                                   iterations=max(1, round(REVEAL_M / cell_m)), mask=free)
    out = with_walls(states, seen, cell_m)
    out[np.isin(rooms, known) & (states == OCCUPIED)] = OCCUPIED
    return out


def radius_map(states: np.ndarray, from_start: np.ndarray, radius_m: float,
               cell_m: float) -> np.ndarray:
    """A *radius* stage (module doc): FREE cells within ``radius_m`` of the start."""
    return with_walls(states, (states == FREE) & (from_start <= radius_m), cell_m)


def start_field(states: np.ndarray, rooms: np.ndarray, room: int, cell_m: float
                ) -> np.ndarray:
    """Geodesic distance (m, through FREE cells) from the FREE cell of ``room`` nearest its
    FREE cells' mean."""
    free = states == FREE
    rows, cols = np.nonzero(free & (rooms == room))
    k = int(np.argmin((rows - rows.mean()) ** 2 + (cols - cols.mean()) ** 2))
    start = np.zeros(states.shape, bool)
    start[rows[k], cols[k]] = True
    grid = NavGrid((0.0, 0.0), cell_m, states == OCCUPIED, free, 0.0)
    return distance_field(grid, start)


def frontiers_of(states: np.ndarray) -> list[m.Frontier]:
    """The mapper's frontiers of ``states`` (origin (0, 0)) as the mapper publishes them."""
    found = FrontierTracker().update(OccupancyMap.from_grid(states, (0, 0)))
    return [frontier_msg(f) for f in found]


class Priors:
    """``OfflineBackend().prior`` scores per (target, description), cached."""

    def __init__(self) -> None:
        self.backend = OfflineBackend()
        self.cache: dict[tuple[str, str], float] = {}

    def __call__(self, target: str, descriptions: list[str]) -> dict[str, float]:
        missing = sorted({d for d in descriptions if (target, d) not in self.cache})
        if missing:
            request = m.PriorRequest(target=target, candidates=[
                m.PriorCandidate(id=str(k), description=d) for k, d in enumerate(missing)])
            reply = asyncio.run(self.backend.prior(request, time.monotonic() + 60))
            for s in reply:
                self.cache[target, missing[int(s.id)]] = s.score
        return {d: self.cache[target, d] for d in descriptions}


def map_state(uid: str, step: int, states: np.ndarray, cell_m: float,
              pose: tuple[float, float, float], frontiers: list[m.Frontier]) -> MapState:
    state = MapState(uid, agent_radius_m=AGENT_RADIUS_M)
    state.apply(m.MapUpdate(
        episode_uid=uid, step=step, stamp_ns=time.time_ns(),
        pose=m.Pose(x_m=pose[0], y_m=pose[1], yaw_rad=pose[2]), done=False,
        origin_xy_m=(0.0, 0.0), cell_m=cell_m,
        occupancy=m.CompressedArray.from_numpy(states), frontiers=frontiers, objects=[],
        full_objects=True))
    return state


def agent_poses(state: MapState, count: int, rng: random.Random
                ) -> list[tuple[float, float, float]]:
    """Random navigable cells of the largest navigable component, random yaw."""
    labels, n = ndimage.label(state.grid.navigable, structure=np.ones((3, 3), bool))
    if n == 0:
        return []
    biggest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    rows, cols = np.nonzero(labels == biggest)
    cell = state.grid.cell_m
    out = []
    for _ in range(count):
        k = rng.randrange(rows.size)
        out.append(((cols[k] + 0.5) * cell, (rows[k] + 0.5) * cell,
                    rng.uniform(-math.pi, math.pi)))
    return out


def spread(lo: float, hi: float, count: int) -> list[float]:
    return [float(v) for v in np.linspace(lo, hi, count)] if count > 1 else [(lo + hi) / 2]


def stages(scene: Scene, house_index: int, args: argparse.Namespace, full: np.ndarray,
           origin: tuple[float, float], cell: float) -> list[tuple[str, np.ndarray, set[int]]]:
    """The stages of a house with GT map ``full``: (label, known map, its objects' indices)."""
    rooms = room_raster(scene, full.shape, origin, cell)
    n_rooms = len(scene.rooms)
    rng = random.Random(1000 * args.seed + house_index)
    order = room_order(np.where(full == FREE, rooms, -1), n_rooms, rng)
    room_ids = [r.id for r in scene.rooms]
    out = []
    counts = sorted({round(v) for v in spread(1, n_rooms - 1, min(args.stages, n_rooms - 1))})
    for k in counts if n_rooms > 1 else []:
        known = {room_ids[i] for i in order[:k]}
        out.append((f"rooms {k}/{n_rooms}", rooms_map(full, rooms, order[:k], cell),
                    {j for j, o in enumerate(scene.objects) if o.room in known}))
    from_start = start_field(full, rooms, order[0], cell)
    reach = float(from_start[np.isfinite(from_start)].max())
    for radius in spread(0.2 * reach, 0.8 * reach, args.stages):
        states = radius_map(full, from_start, radius, cell)
        out.append((f"radius {radius:.1f} m", states,
                    {j for j, o in enumerate(scene.objects) if _known(states, o, origin, cell)}))
    return out


def _known(states: np.ndarray, obj, origin: tuple[float, float], cell: float) -> bool:
    r = math.floor((obj.position[1] - origin[1]) / cell)
    c = math.floor((obj.position[0] - origin[0]) / cell)
    return 0 <= r < states.shape[0] and 0 <= c < states.shape[1] and states[r, c] != UNKNOWN


def house_cases(scene: Scene, house_index: int, args: argparse.Namespace,
                embedder: Embedder, priors: Priors) -> list[Case]:
    full, origin, cell = gt_states(scene)
    views = scene_views(scene, offset_xy=(-origin[0], -origin[1]))
    rng = random.Random(1000 * args.seed + house_index + 1)
    cases = []
    todo = stages(scene, house_index, args, full, origin, cell)
    for s, (label, states, objects) in enumerate(todo):
        step = 100 * (s + 1)
        hsg = Feeder(embedder).update(states, (0.0, 0.0), cell,
                                      [views[j] for j in sorted(objects)], step)[0]
        view = GraphView(graph_message(scene.id, hsg, 1, 0.0, 0))
        descriptions = [n.description for n in view.graph.nodes
                        if n.layer in ("region", "zone")]
        descriptions += [beyond(n.description) for n in view.layer("region")]
        frontiers = frontiers_of(states)
        probe = map_state(scene.id, step, states, cell, (0.0, 0.0, 0.0), frontiers)
        known_m2 = float(np.count_nonzero(states != UNKNOWN)) * cell * cell
        for j, pose in enumerate(agent_poses(probe, args.positions, rng)):
            target = TARGETS[(house_index + len(cases)) % len(TARGETS)]
            state = map_state(scene.id, step + j, states, cell, pose, frontiers)
            candidates = [f for f in state.frontiers if f.viewpoint_xy_m is not None]
            cases.append(Case(scene.id, label, len(scene.rooms), target, state, view,
                              priors(target, descriptions), candidates, int(states.size),
                              known_m2))
    return cases


# -- timing -----------------------------------------------------------------------------

@dataclass
class Timing:
    """One decision's parts (ms) and what it chose."""

    parts: dict[str, float] = field(default_factory=lambda: dict.fromkeys(PARTS, 0.0))
    kind: str = ""
    chosen: int = 0


def decide(case: Case, settings: HsgSettings) -> Timing:
    """One timed re-decision (module doc) by a fresh agent."""
    chooser = Hsg(settings)
    agent = FrontierFollower(chooser, FollowerSettings(initial_spin_steps=0))
    agent.reset(Task(case.target))
    agent.knowledge.set_graph(case.view)
    agent.knowledge.priors = dict(case.priors)
    out = Timing()
    if settings.unexplored == "nodes":
        levels = node_levels.Levels
        originals = (levels.region_level, levels.zone_level)
        levels.region_level = _timed(originals[0], "region", out)
        levels.zone_level = _timed(originals[1], "zone", out)
        try:
            return _decide(case, agent, chooser, out)
        finally:
            levels.region_level, levels.zone_level = originals
    level = chooser._level
    chooser._level = lambda *a, seed_offset, **kw: _timed(
        level, "region" if seed_offset == 0 else "zone", out)(*a, seed_offset=seed_offset, **kw)
    return _decide(case, agent, chooser, out)


def _timed(make_level, name: str, out: Timing):
    """``make_level`` (it returns a LevelProblem or None) timed into ``out.parts``: its
    own time as ``{name}_build``, its planner's ``plan`` as ``{name}_pouct``."""

    def timed_level(*a, **kw):
        t0 = time.perf_counter()
        problem = make_level(*a, **kw)
        out.parts[f"{name}_build"] += (time.perf_counter() - t0) * 1e3
        if problem is not None:
            plan = problem.planner.plan

            def timed_plan(*pa, **pkw):
                t1 = time.perf_counter()
                try:
                    return plan(*pa, **pkw)
                finally:
                    out.parts[f"{name}_pouct"] += (time.perf_counter() - t1) * 1e3

            problem.planner.plan = timed_plan
        return problem

    return timed_level


def _decide(case: Case, agent: FrontierFollower, chooser: Hsg, out: Timing) -> Timing:
    state, candidates = case.state, case.candidates
    t0 = time.perf_counter()
    from_agent = agent._from_agent(state)
    t1 = time.perf_counter()
    choice = chooser.pick(state, candidates, from_agent)
    chosen = choice.frontiers if choice else []
    t2 = time.perf_counter()
    chooser.commitment.first_of_tour(state, chosen or candidates, from_agent)
    t3 = time.perf_counter()
    p = out.parts
    p["from_agent"], p["tour"] = (t1 - t0) * 1e3, (t3 - t2) * 1e3
    p["choose_other"] = ((t2 - t1) * 1e3 - p["region_build"] - p["region_pouct"]
                         - p["zone_build"] - p["zone_pouct"])
    p["total"] = (t3 - t0) * 1e3
    out.kind = choice.kind if choice else "none"
    out.chosen = len(chosen or candidates)
    return out


def run_setting(cases: list[Case], settings: HsgSettings, repeats: int
                ) -> list[Timing]:
    """Per decision, the median of each part over ``repeats`` runs."""
    result = []
    for case in cases:
        runs = [decide(case, settings) for _ in range(repeats)]
        t = Timing(kind=runs[0].kind, chosen=runs[0].chosen)
        t.parts = {k: float(np.median([r.parts[k] for r in runs])) for k in PARTS}
        result.append(t)
    return result


def settings_for(base: HsgSettings, name: str | None = None, value: int | None = None
                 ) -> HsgSettings:
    return base if name is None else msgspec.structs.replace(base, **{name: value})


# -- tables -----------------------------------------------------------------------------

def stats(values) -> tuple[float, float]:
    a = np.asarray(list(values), dtype=float)
    return float(np.median(a)), float(np.percentile(a, 90))


def f1(v: float) -> str:
    return f"{v:.1f}" if v >= 1 else f"{v:.2f}"


def sizes_table(cases: list[Case]) -> None:
    print("| input | median | min | max |\n|---|---:|---:|---:|")
    rows = (("rooms in the house", [c.rooms for c in cases]),
            ("known area m²", [c.known_m2 for c in cases]),
            ("regions", [c.regions for c in cases]),
            ("zones", [c.zones for c in cases]),
            ("frontiers (candidates)", [len(c.candidates) for c in cases]),
            ("grid cells (k)", [c.grid_cells / 1e3 for c in cases]))
    for name, values in rows:
        a = np.asarray(values, dtype=float)
        print(f"| {name} | {np.median(a):.4g} | {a.min():.4g} | {a.max():.4g} |")
    print()


def parts_table(timings: list[Timing]) -> None:
    print("| part | median ms | p90 ms |\n|---|---:|---:|")
    for part in PARTS:
        med, p90 = stats(t.parts[part] for t in timings)
        print(f"| {PART_NAMES[part]} | {f1(med)} | {f1(p90)} |")
    kinds = {k: sum(t.kind == k for t in timings) for k in sorted({t.kind for t in timings})}
    chosen = [t.chosen for t in timings]
    print(f"\nChoices: {', '.join(f'{k} {v}' for k, v in kinds.items())}; frontiers in the "
          f"chosen set (the tour's size) median {np.median(chosen):.0f}, max {max(chosen)}.\n")


def groups_table(cases: list[Case], timings: list[Timing]) -> None:
    print("| decisions | n | decision median ms | decision p90 ms | region POUCT median ms | "
          "zone POUCT median ms |")
    print("|---|---:|---:|---:|---:|---:|")
    groups = [("all", lambda c, t: True),
              ("stage *rooms*", lambda c, t: c.stage.startswith("rooms")),
              ("stage *radius*", lambda c, t: c.stage.startswith("radius")),
              *((f"chose {k}", lambda c, t, k=k: t.kind == k)
                for k in sorted({t.kind for t in timings}))]
    for name, keep in groups:
        sel = [t for c, t in zip(cases, timings, strict=True) if keep(c, t)]
        if not sel:
            continue
        med, p90 = stats(t.parts["total"] for t in sel)
        region = stats(t.parts["region_pouct"] for t in sel)[0]
        zone = stats(t.parts["zone_pouct"] for t in sel)[0]
        print(f"| {name} | {len(sel)} | {f1(med)} | {f1(p90)} | {f1(region)} | {f1(zone)} |")
    print()


def sweep_table(rows: list[tuple[str, list[Timing]]]) -> None:
    print("| setting | decision median ms | decision p90 ms | region POUCT median ms | "
          "zone POUCT median ms | zone level ran |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, timings in rows:
        med, p90 = stats(t.parts["total"] for t in timings)
        region = stats(t.parts["region_pouct"] for t in timings)[0]
        zone = stats(t.parts["zone_pouct"] for t in timings)[0]
        ran = sum(t.parts["zone_build"] > 0 for t in timings)
        print(f"| {name} | {f1(med)} | {f1(p90)} | {f1(region)} | {f1(zone)} | "
              f"{ran}/{len(timings)} |")
    print()


def profile(cases: list[Case], top: int, settings: HsgSettings) -> None:
    prof = cProfile.Profile()
    prof.enable()
    for case in cases:
        decide(case, settings)
    prof.disable()
    text = io.StringIO()
    stats_ = pstats.Stats(prof, stream=text)
    total = stats_.total_tt
    print(f"cProfile, default setting, {len(cases)} decisions, {total * 1e3:.0f} ms in all "
          f"(profiled; {total * 1e3 / max(len(cases), 1):.1f} ms per decision):\n")
    print("| function | own ms per decision | own % | cumulative ms per decision |")
    print("|---|---:|---:|---:|")
    rows = sorted(stats_.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    for (path, line, func), (_, _, tt, ct, _) in rows:
        where = f"{Path(path).name}:{line}({func})" if line else func.split(" at 0x")[0]
        print(f"| `{where}` | {tt * 1e3 / len(cases):.2f} | {100 * tt / total:.1f} | "
              f"{ct * 1e3 / len(cases):.2f} |")
    print()


def main(args: argparse.Namespace) -> None:
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    base = default_settings(args.set)
    embedder, priors = Embedder(), Priors()
    cases: list[Case] = []
    for i, scene in enumerate(generate_houses(args.houses, args.seed, family=args.family)):
        cases.extend(house_cases(scene, i, args, embedder, priors))
    cases = [c for c in cases if c.candidates]
    t_inputs = time.perf_counter() - t0
    for case in cases[:2]:
        decide(case, base)  # warm-up (first calls, caches), not timed
    default = run_setting(cases, base, args.repeats)
    rows = []
    for name, value in SWEEP:
        is_default = getattr(base, name) == value
        timings = default if is_default else run_setting(cases, settings_for(base, name, value),
                                                         args.repeats)
        rows.append((f"{name} = {value}{' (default)' if is_default else ''}", timings))
    pinned = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    changed = {k: v for k, v in msgspec.structs.asdict(base).items()
               if v != getattr(HsgSettings(), k)}
    print(f"bench_planner: {len(cases)} decisions on {args.houses} houses "
          f"(generate_houses({args.houses}, seed={args.seed}, family={args.family!r})), "
          f"default {changed or 'HsgSettings()'}, {args.stages} stages x "
          f"{args.positions} positions, {args.repeats} repeats; cpus {pinned} of "
          f"{os.cpu_count()}; inputs {t_inputs:.0f} s, total "
          f"{time.perf_counter() - t0:.0f} s; load average {load0[0]:.2f} at start, "
          f"{os.getloadavg()[0]:.2f} at end\n")
    print("Inputs:\n")
    sizes_table(cases)
    d = base
    print(f"One re-decision at the defaults (horizon {d.horizon}, num_sims {d.num_sims}, "
          f"levels {d.levels}):\n")
    parts_table(default)
    print("By input and by choice (defaults):\n")
    groups_table(cases, default)
    print("Sweep (the other settings at their defaults):\n")
    sweep_table(rows)
    if args.profile:
        profile(cases, args.profile, base)


if __name__ == "__main__":
    main(ARGS)
