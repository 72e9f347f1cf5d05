"""Raw observation transport between two OS processes through hsgnav's Node.

A publisher process (this script with ``--role pub``) publishes ``Observation`` messages
(RGB uint8 + depth float32 + instance uint16, random content) on the registry channel
``sim.observation`` (congestion control BLOCK) through :class:`hsgnav.runtime.node.Node`;
this process subscribes with the same Node API and measures, per message, the latency
``time.time_ns()`` at the decoded message minus ``stamp_ns`` (set by the publisher just
before ``Publisher.put``, i.e. before encoding; same host clock), the throughput
(messages/s and MB/s of payload between the first and the last message received) and
whether every message sent arrived (sent == received). Drops in the subscriber's bounded
hand-off queue (``sim.observation``: 8 deep, drop_oldest) are counted separately.

Links: ``router`` (both processes are Zenoh clients of a ``python -m hsgnav router``
process) and ``p2p`` (this process listens as a peer, the publisher connects to it).
Rates: ``flood`` (back to back) and a paced rate (``--rate`` Hz), which shows the
latency without queueing. Each run stops after ``--flood-count`` / ``--count`` messages
or ``--duration`` seconds, whichever comes first; child processes are killed in
``finally``.

    python benchmarks/bench_transport.py [--count N] [--flood-count N] [--duration S]
                                         [--rate HZ] [--links router,p2p]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.contracts.arrays import NDArray  # noqa: E402
from hsgnav.contracts.codec import encode  # noqa: E402
from hsgnav.contracts.messages import Observation, Pose  # noqa: E402
from hsgnav.contracts.registry import channel  # noqa: E402
from hsgnav.launcher import free_port, wait_port  # noqa: E402
from hsgnav.runtime.config import ZenohSettings  # noqa: E402
from hsgnav.runtime.node import Node  # noqa: E402

RESOLUTIONS = [(640, 480), (320, 240)]
END_UID = "bench-end"       # the publisher's last message: step = number of messages sent
SUBSCRIBER = "benchsub"     # liveliness name the subscriber declares once subscribed
MB = 1e6


def make_arrays(width: int, height: int, seed: int = 0) -> tuple[NDArray, NDArray, NDArray]:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 5.0, (height, width)).astype(np.float32)
    inst = rng.integers(0, 60, (height, width), dtype=np.uint16)
    return NDArray.from_numpy(rgb), NDArray.from_numpy(depth), NDArray.from_numpy(inst)


def observation(arrays, uid: str, step: int) -> Observation:
    rgb, depth, inst = arrays
    return Observation(episode_uid=uid, step=step, stamp_ns=time.time_ns(),
                       pose=Pose(x_m=0.0, y_m=0.0, yaw_rad=0.0), rgb=rgb, depth_m=depth,
                       instance_id=inst)


# --- the publisher process ----------------------------------------------------------------

async def publish(args: argparse.Namespace) -> dict:
    settings = ZenohSettings(mode=args.zenoh_mode, connect=args.connect or [])
    node = await Node.open(settings, args.robot)
    try:
        pub = node.publisher(channel("sim.observation"))
        deadline = time.monotonic() + 30.0
        while SUBSCRIBER not in await node.alive_services(timeout_s=1.0):
            if time.monotonic() > deadline:
                raise TimeoutError("the subscriber did not show up within 30 s")
            await asyncio.sleep(0.05)
        status = getattr(pub._pub, "matching_status", None)  # zenoh >= 1.0
        while status is not None and not status.matching and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
            status = pub._pub.matching_status
        await asyncio.sleep(0.2)
        arrays = make_arrays(args.width, args.height)
        period = 1.0 / args.rate if args.rate > 0 else 0.0
        put_ms = []
        sent = 0
        start = time.monotonic()
        stop_at = start + args.duration
        while sent < args.count and time.monotonic() < stop_at:
            t0 = time.perf_counter()
            await pub.put(observation(arrays, "bench", sent))
            put_ms.append((time.perf_counter() - t0) * 1000.0)
            sent += 1
            if period:
                await asyncio.sleep(max(0.0, start + sent * period - time.monotonic()))
        wall_s = time.monotonic() - start
        await pub.put(observation(arrays, END_UID, sent))
        await asyncio.sleep(0.5)  # let the last put drain before the session closes
        return {"sent": sent, "wall_s": wall_s, "put_ms_median": float(np.median(put_ms))}
    finally:
        await node.close()


# --- the subscriber (this process) --------------------------------------------------------

def stop_process(proc: subprocess.Popen | None) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=3.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


async def receive(sub, node: Node, timeout_s: float) -> dict:
    latency_ms, recv_s = [], []
    size = 0
    end_step = None
    deadline = time.monotonic() + timeout_s
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        try:
            obs = await sub.get(timeout_s=remaining)
        except TimeoutError:
            break
        now_ns = time.time_ns()
        if obs.episode_uid == END_UID:
            end_step = obs.step
            break
        latency_ms.append((now_ns - obs.stamp_ns) / 1e6)
        recv_s.append(time.monotonic())
        size = size or len(encode(obs))
    drops = sum(v for k, v in node.counters.items() if k.endswith("_overflow"))
    return {"latency_ms": np.array(latency_ms), "recv_s": np.array(recv_s), "size": size,
            "end_step": end_step, "drops": drops}


async def run_one(link: str, width: int, height: int, rate: float, args) -> str:
    robot = f"benchtransport{os.getpid()}"
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = pub_proc = None
    node = None
    try:
        if link == "router":
            router = subprocess.Popen([sys.executable, "-m", "hsgnav", "router", "--listen",
                                       endpoint], cwd=ROOT, start_new_session=True,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            wait_port(port)
            settings = ZenohSettings(mode="client", connect=[endpoint])
            pub_mode = "client"
        else:
            settings = ZenohSettings(mode="peer", listen=[endpoint])
            pub_mode = "peer"
        node = await Node.open(settings, robot)
        sub = node.subscribe(channel("sim.observation"))
        node.declare_alive(SUBSCRIBER)
        pub_proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--role", "pub",
             "--zenoh-mode", pub_mode, "--connect", endpoint, "--robot", robot,
             "--width", str(width), "--height", str(height), "--rate", str(rate),
             "--count", str(args.count if rate > 0 else args.flood_count),
             "--duration", str(args.duration)],
            cwd=ROOT, start_new_session=True, stdout=subprocess.PIPE, text=True)
        got = await receive(sub, node, args.duration + 45.0)
        out, _ = await asyncio.to_thread(pub_proc.communicate, timeout=30.0)
        if pub_proc.returncode != 0 or not out.strip():
            raise RuntimeError(f"publisher failed (exit {pub_proc.returncode}): {out}")
        report = json.loads(out.strip().splitlines()[-1])
    finally:
        if node is not None:
            await node.close()
        stop_process(pub_proc)
        stop_process(router)
    received = len(got["latency_ms"])
    recv = got["recv_s"]
    span = float(recv[-1] - recv[0]) if received > 1 else float("nan")
    msgs_s = (received - 1) / span if received > 1 else float("nan")
    lat = got["latency_ms"]
    ok = "yes" if received == report["sent"] == got["end_step"] else "NO"
    rate_label = f"{rate:g} Hz" if rate > 0 else "flood"
    return (f"| {link} | {width}x{height} | {rate_label} | {got['size'] / MB:.2f} | "
            f"{report['sent']} | {received} | {ok} | {got['drops']} | {msgs_s:.1f} | "
            f"{msgs_s * got['size'] / MB:.0f} | {np.median(lat):.1f} | "
            f"{np.percentile(lat, 90):.1f} | {report['put_ms_median']:.2f} |")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=150,
                        help="messages per paced run (at most)")
    parser.add_argument("--flood-count", type=int, default=600,
                        help="messages per flood run (at most)")
    parser.add_argument("--duration", type=float, default=8.0, help="seconds per run (at most)")
    parser.add_argument("--rate", type=float, default=30.0,
                        help="the paced rate in Hz (flood runs too)")
    parser.add_argument("--links", default="router,p2p")
    # the publisher's own flags (the parent passes them)
    parser.add_argument("--role", choices=["sub", "pub"], default="sub", help=argparse.SUPPRESS)
    parser.add_argument("--zenoh-mode", default="client", help=argparse.SUPPRESS)
    parser.add_argument("--connect", action="append", help=argparse.SUPPRESS)
    parser.add_argument("--robot", default="bench", help=argparse.SUPPRESS)
    parser.add_argument("--width", type=int, default=640, help=argparse.SUPPRESS)
    parser.add_argument("--height", type=int, default=480, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    # Queue drops are counted in the table; keep their per-message warnings out of it.
    logging.basicConfig(level=logging.ERROR)
    if args.role == "pub":
        print(json.dumps(asyncio.run(publish(args))), flush=True)
        return
    links = [link for link in args.links.split(",") if link]
    print(f"count<={args.flood_count} (flood) / {args.count} (paced), duration<="
          f"{args.duration:g} s per run, cpus={os.cpu_count()}\n")
    print("| link | resolution | rate | payload MB | sent | received | all arrived | "
          "queue drops | msgs/s | MB/s | latency median ms | latency p90 ms | "
          "pub put median ms |")
    print("|---|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    start = time.monotonic()
    for link in links:
        for width, height in RESOLUTIONS:
            for rate in (0.0, args.rate):
                print(asyncio.run(run_one(link, width, height, rate, args)), flush=True)
    print(f"\ntotal {time.monotonic() - start:.0f} s")


if __name__ == "__main__":
    main()
