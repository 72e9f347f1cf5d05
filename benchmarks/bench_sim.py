"""Sim steps per second through the real sim service, over Zenoh.

A client drives one episode in lockstep: it calls ``sim/@rpc/step`` for step ``t`` and
waits for both the reply and the published ``sim/observation`` of step ``t + 1``. That
round trip (step, render, encode, publish, deliver, decode, reply) is one "step". The
action is always ``turn_left`` (never collides, never ends the episode; 12 headings).

(a) In one process: :class:`services.sim.service.SimService` and the client share one
in-process Zenoh session (what the contract tests do). ``SimCore.render`` is wrapped to
time the render inside each step (``SimWorld.render``: pybullet + numpy); encode and
decode of the received observation are timed separately; "other" is what remains
(NDArray copies, the Zenoh put/delivery/hand-off, the RPC round trip, asyncio).

(b) Across processes: router and sim are launched from compose.yaml as separate OS
processes (:class:`hsgnav.launcher.LocalLauncher`), the client here connects to the
router in client mode. Latency is ``time.time_ns()`` when the client has the decoded
observation minus ``obs.stamp_ns`` (set by the sim just before encoding; same host
clock). MB/s is observation payload bytes received per second of lockstep stepping.

Scenes: ``tests/data/two_rooms.scene.json`` and one generated house
(``hsgnav.scene.generator.generate_houses``), at 640x480 and 320x240.

    python benchmarks/bench_sim.py [--steps N] [--warmup N] [--seed S] [--only inproc|procs]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.contracts.codec import decode, encode  # noqa: E402
from hsgnav.contracts.messages import (  # noqa: E402
    Action,
    EpisodeSpec,
    Observation,
    ResetRequest,
    StepRequest,
)
from hsgnav.contracts.registry import channel  # noqa: E402
from hsgnav.episodes import load_episodes  # noqa: E402
from hsgnav.runner import episode_spec, wait_for_services  # noqa: E402
from hsgnav.runtime.config import ZenohSettings  # noqa: E402
from hsgnav.runtime.node import Node  # noqa: E402

DATA = ROOT / "tests" / "data"
RESOLUTIONS = [(640, 480), (320, 240)]
MB = 1e6


def prepare_scenes(data_dir: Path, seed: int) -> tuple[dict[str, EpisodeSpec], str | None]:
    """Write the scenes under ``data_dir/scenes``; one episode spec per scene label."""
    scenes_dir = data_dir / "scenes"
    scenes_dir.mkdir(parents=True, exist_ok=True)
    shutil.copy(DATA / "two_rooms.scene.json", scenes_dir / "two_rooms.scene.json")
    specs = {"two_rooms": episode_spec(load_episodes(DATA / "two_rooms.episodes.json")[0])}
    try:
        from hsgnav.episodes.generate import generate_episodes
        from hsgnav.scene.generator import generate_houses
        from hsgnav.scene.model import save_scene
    except ImportError as exc:
        return specs, f"generated house skipped: {exc}"
    house = generate_houses(1, seed, prefix="bench")[0]
    save_scene(house, scenes_dir / f"{house.id}.scene.json")
    episodes = generate_episodes(house, count=1, seed=seed)
    if not episodes:
        return specs, f"generated house skipped: no valid episode in {house.id}"
    label = f"{house.id} ({len(house.rooms)} rooms, {len(house.objects)} obj)"
    specs[label] = episode_spec(episodes[0])
    return specs, None


async def lockstep(node: Node, spec: EpisodeSpec, steps: int, warmup: int) -> dict:
    """Reset, then ``warmup + steps`` lockstep steps; timings of the last ``steps``."""
    obs_sub = node.subscribe(channel("sim.observation"))
    try:
        total = steps + warmup
        reply = await node.request(channel("sim.reset"),
                                   ResetRequest(episode=spec, max_steps=total + 10), 120.0)
        uid = reply.info.episode_uid
        while True:
            obs = await obs_sub.get(timeout_s=60.0)
            if obs.episode_uid == uid and obs.step == 0:
                break
        step_ms, latency_ms = [], []
        last = obs
        for t in range(total):
            t0 = time.perf_counter()
            request = asyncio.ensure_future(node.request(
                channel("sim.step"), StepRequest(episode_uid=uid, step=t,
                                                 action=Action.TURN_LEFT), 30.0))
            while True:
                obs = await obs_sub.get(timeout_s=30.0)
                received_ns = time.time_ns()
                if obs.episode_uid == uid and obs.step == t + 1:
                    break
            await request
            elapsed = (time.perf_counter() - t0) * 1000.0
            if t >= warmup:
                step_ms.append(elapsed)
                latency_ms.append((received_ns - obs.stamp_ns) / 1e6)
            last = obs
        dropped = sum(v for k, v in node.counters.items() if k.endswith("_overflow"))
        return {"step_ms": np.array(step_ms), "latency_ms": np.array(latency_ms),
                "last": last,
                "dropped": dropped}
    finally:
        obs_sub.undeclare()


def codec_ms(obs: Observation, repeats: int = 10) -> tuple[float, float, int]:
    """Median encode and decode time of one observation, and its encoded size."""
    enc, dec = [], []
    payload = encode(obs)
    for _ in range(repeats):
        t0 = time.perf_counter()
        payload = encode(obs)
        t1 = time.perf_counter()
        decode(payload, Observation)
        t2 = time.perf_counter()
        enc.append((t1 - t0) * 1000.0)
        dec.append((t2 - t1) * 1000.0)
    return float(np.median(enc)), float(np.median(dec)), len(payload)


def stats(values: np.ndarray) -> tuple[float, float]:
    return float(np.median(values)), float(np.percentile(values, 90))


# --- (a) one process ----------------------------------------------------------------------

async def bench_inproc(data_dir: Path, specs: dict[str, EpisodeSpec], steps: int,
                       warmup: int) -> list[str]:
    from hsgnav.runtime.service import start_service
    from services.sim.service import SimConfig, SimService

    rows = []
    for width, height in RESOLUTIONS:
        for label, spec in specs.items():
            robot = f"bench{os.getpid()}x{width}{len(rows)}"
            node = await Node.open(ZenohSettings(), robot)
            sim = SimService(SimConfig(robot=robot, scenes_dir=str(data_dir / "scenes"),
                                       width_px=width, height_px=height))
            render_ms: list[float] = []
            original = sim.core.render

            def timed_render(original=original, render_ms=render_ms):
                t0 = time.perf_counter()
                frame = original()
                render_ms.append((time.perf_counter() - t0) * 1000.0)
                return frame

            sim.core.render = timed_render  # type: ignore[method-assign]
            try:
                await start_service(sim, node)
                result = await lockstep(node, spec, steps, warmup)
            finally:
                await sim.stop()
                await node.close()
            step_med, step_p90 = stats(result["step_ms"])
            render = np.array(render_ms[-steps:])  # render_ms[0] is the reset's frame
            render_med, render_p90 = stats(render)
            enc, dec, size = codec_ms(result["last"])
            lat_med, lat_p90 = stats(result["latency_ms"])
            other = step_med - render_med - enc - dec
            rows.append(f"| {width}x{height} | {label} | {len(result['step_ms'])} | "
                        f"{step_med:.1f} | {step_p90:.1f} | {1000.0 / step_med:.1f} | "
                        f"{render_med:.1f} | {render_p90:.1f} | {enc:.2f} | {dec:.2f} | "
                        f"{other:.1f} | {lat_med:.1f} | {size / MB:.2f} | "
                        f"{result['dropped']} |")
            print(rows[-1], flush=True)
    return rows


# --- (b) separate processes ---------------------------------------------------------------

async def client_lockstep(endpoint: str, spec: EpisodeSpec, steps: int, warmup: int) -> dict:
    node = await Node.open(ZenohSettings(mode="client", connect=[endpoint]), "robot0")
    try:
        await wait_for_services(node, ["sim"], 120.0)
        return await lockstep(node, spec, steps, warmup)
    finally:
        await node.close()


def bench_procs(data_dir: Path, specs: dict[str, EpisodeSpec], steps: int,
                warmup: int) -> list[str]:
    from hsgnav.launcher import LocalLauncher

    rows = []
    for width, height in RESOLUTIONS:
        env = {"HSGNAV_SIM__WIDTH_PX": str(width), "HSGNAV_SIM__HEIGHT_PX": str(height),
               "HSGNAV_LOG_LEVEL": "WARNING"}
        launcher = LocalLauncher(["router", "sim"], data_dir=data_dir, extra_env=env,
                                 log_dir=data_dir / f"logs_{width}x{height}")
        try:
            launcher.start()
            for label, spec in specs.items():
                result = asyncio.run(client_lockstep(launcher.endpoint(), spec, steps,
                                                     warmup))
                launcher.check_running()
                step_med, step_p90 = stats(result["step_ms"])
                lat_med, lat_p90 = stats(result["latency_ms"])
                wall_s = float(result["step_ms"].sum()) / 1000.0
                size = len(encode(result["last"]))
                mb_s = size * len(result["step_ms"]) / MB / wall_s
                rows.append(f"| {width}x{height} | {label} | {len(result['step_ms'])} | "
                            f"{step_med:.1f} | {step_p90:.1f} | {1000.0 / step_med:.1f} | "
                            f"{lat_med:.1f} | {lat_p90:.1f} | {size / MB:.2f} | "
                            f"{mb_s:.1f} | {result['dropped']} |")
                print(rows[-1], flush=True)
        finally:
            launcher.stop()
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50, help="timed steps per table row")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--seed", type=int, default=0, help="seed of the generated house")
    parser.add_argument("--only", choices=["inproc", "procs"], help="run one part only")
    parser.add_argument("--keep", help="keep the scenes and service logs in this folder")
    args = parser.parse_args(argv)
    tmp = None if args.keep else tempfile.mkdtemp(prefix="hsgnav_bench_sim_")
    data_dir = Path(args.keep or tmp).resolve()
    try:
        specs, note = prepare_scenes(data_dir, args.seed)
        print(f"steps={args.steps} (after {args.warmup} warm-up), action turn_left, "
              f"cpus={os.cpu_count()}")
        if note:
            print(note)
        start = time.monotonic()
        if args.only in (None, "inproc"):
            print("\n(a) one process, one in-process Zenoh session (sim + client):\n")
            print("| resolution | scene | steps | step median ms | step p90 ms | steps/s | "
                  "render median ms | render p90 ms | encode ms | decode ms | other ms | "
                  "obs latency ms | payload MB | queue drops |")
            print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
            asyncio.run(bench_inproc(data_dir, specs, args.steps, args.warmup))
        if args.only in (None, "procs"):
            print("\n(b) router + sim as separate processes (launcher), client here:\n")
            print("| resolution | scene | steps | step median ms | step p90 ms | steps/s | "
                  "obs latency median ms | obs latency p90 ms | payload MB | MB/s | "
                  "queue drops |")
            print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
            bench_procs(data_dir, specs, args.steps, args.warmup)
        print(f"\ntotal {time.monotonic() - start:.0f} s; " + json.dumps(
            {label: spec.episode_id for label, spec in specs.items()}))
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
