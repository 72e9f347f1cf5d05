"""An evaluation with a service killed mid-episode gives the same per-episode results as
one without (issue 26 point 4).

Two ``hsgnav eval`` runs of the same demo episodes and agent, one after the other: a clean
one, and one where this script sends each fault of ``--faults`` in turn, ``--after-s``
seconds into the next episode still running by then, to that service's process (a
descendant of the eval): ``sim``, ``mapper``,
``hsg``, ``planner``, ``vlm_gateway`` are SIGKILLed; ``mapper:stop`` is SIGSTOPped (the
watchdog must notice that it stopped beating, kill it and restart). The evaluation
restarts the worker's pipeline and runs the interrupted episode again from its start.
Per episode: the fault, what the eval's line says interrupted it, and whether its metrics
equal the clean run's (all but ``episode_uid``, which a restarted sim numbers from 1).

    python benchmarks/bench_restarts.py [--agent hsg] [--max-steps 200] [--out DIR]

Writes DIR/restarts.md and both runs' folders (DIR/clean, DIR/faulted).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FAULTS = "sim,mapper,hsg,planner,vlm_gateway,mapper:stop"
COMMANDS = {"vlm_gateway": "vlm-gateway"}


def descendants(root: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="utf-8") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def service_pid(root: int, service: str) -> int | None:
    want = ["-m", "hsgnav", COMMANDS.get(service, service)]
    for pid in descendants(root):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                argv = f.read().decode(errors="replace").split("\0")
        except OSError:
            continue
        if any(argv[i:i + 3] == want for i in range(len(argv))):
            return pid
    return None


def lines(path: Path) -> int:
    return len(path.read_text().splitlines()) if path.is_file() else 0


def eval_argv(data: Path, out: Path, agent: str, limit: int, max_steps: int) -> list[str]:
    return [sys.executable, "-m", "hsgnav", "eval", "--episodes",
            str(data / "demo.episodes.json"), "--scenes", str(data / "scenes"),
            "--run", f"{agent}={agent}", "--limit", str(limit), "--max-steps", str(max_steps),
            "--workers", "1", "--no-progress", "--no-pictures", "--no-report",
            "--out", str(out)]


def running(run_dir: Path) -> int:
    """Episodes begun: hsg keeps a folder per episode it has seen a map of."""
    state = run_dir / "hsg"
    return sum(p.is_dir() for p in state.iterdir()) if state.is_dir() else 0


def inject(proc: subprocess.Popen, run_dir: Path, faults: list[str], after_s: float,
           log: list[dict]) -> None:
    """Each fault in turn, ``after_s`` into the next episode still running by then (one
    that ends sooner passes the fault on to the next)."""
    partial = run_dir / "episodes.partial.jsonl"
    pending = list(faults)
    while pending:
        k = lines(partial)
        begun, since = running(run_dir), time.monotonic()
        while running(run_dir) <= begun and (k == 0 or time.monotonic() - since < 2.0):
            if proc.poll() is not None:
                return
            time.sleep(0.05)
        time.sleep(after_s)
        if lines(partial) != k:          # it ended first: the fault waits for the next
            continue
        fault = pending.pop(0)
        service, _, how = fault.partition(":")
        pid = service_pid(proc.pid, service)
        if pid is None:
            log.append({"episode": k, "fault": fault, "sent": False})
            continue
        os.kill(pid, signal.SIGSTOP if how == "stop" else signal.SIGKILL)
        log.append({"episode": k, "fault": fault, "sent": True, "pid": pid})
        while lines(partial) == k and proc.poll() is None:   # its rerun
            time.sleep(0.1)


def results(run_dir: Path) -> dict[str, dict]:
    path = run_dir / "episodes.jsonl"
    return {json.loads(x)["episode"]["episode_id"]: json.loads(x)
            for x in path.read_text().splitlines()}


def same_metrics(a: dict, b: dict | None) -> bool:
    """Equal but for ``episode_uid``: the sim numbers its resets, and a restarted sim
    starts again at 1."""
    return b is not None and {k: v for k, v in a.items() if k != "episode_uid"} == \
        {k: v for k, v in b.items() if k != "episode_uid"}


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT))
    from hsgnav.datasets import prepare_demo

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="hsg")
    parser.add_argument("--max-steps", type=int, default=200)
    parser.add_argument("--faults", default=FAULTS)
    parser.add_argument("--after-s", type=float, default=1.5)
    parser.add_argument("--episodes", type=int, default=10,
                        help="demo episodes (5 houses x 2; more than faults: a short "
                             "episode passes its fault on)")
    parser.add_argument("--out", default=None)
    parser.add_argument("--frame", default="320x240", metavar="WxH",
                        help="the sim's frame (default %(default)s, as the committed runs)")
    args = parser.parse_args(argv)
    faults = args.faults.split(",")
    out = Path(args.out or tempfile.mkdtemp(prefix="restarts-"))
    data = out / "data"
    prepare_demo(data, houses=(args.episodes + 1) // 2, per_house=2)
    width, _, height = args.frame.partition("x")
    env = {**os.environ, "HSGNAV_SIM__WIDTH_PX": width, "HSGNAV_SIM__HEIGHT_PX": height}
    timings = {}
    for name in ("clean", "faulted"):
        argv_ = eval_argv(data, out / name, args.agent, args.episodes, args.max_steps)
        start = time.monotonic()
        proc = subprocess.Popen(argv_, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        sent: list[dict] = []
        if name == "faulted":
            threading.Thread(target=inject, args=(proc, out / name / args.agent, faults,
                                                  args.after_s, sent),
                             daemon=True).start()
        output, _ = proc.communicate(timeout=3600)
        timings[name] = time.monotonic() - start
        (out / f"{name}.log").write_text(output)
        if proc.returncode != 0:
            print(output[-3000:], file=sys.stderr)
            return 1
    clean, faulted = (results(out / n / args.agent) for n in ("clean", "faulted"))
    rows = ["| episode | fault sent | interrupted by (the eval's line) | metrics equal |",
            "|---|---|---|---|"]
    same = landed = 0
    for k, (eid, line) in enumerate(clean.items()):   # one worker: in the file's order
        other = faulted.get(eid, {})
        equal = line["metrics"] is not None and same_metrics(line["metrics"],
                                                             other.get("metrics"))
        same += equal
        fault = next((f"{s['fault']} (pid {s['pid']})" for s in sent
                      if s["episode"] == k and s["sent"]), "none")
        why = "; ".join(other.get("interrupted", [])) or "-"
        landed += fault != "none" and why != "-"
        rows.append(f"| {eid} | {fault} | {why} | {'yes' if equal else 'NO'} |")
    n_sent = sum(s["sent"] for s in sent)
    text = (f"agent {args.agent}, {len(clean)} demo episodes, max {args.max_steps} steps, "
            f"each fault {args.after_s:.1f} s into an episode; clean run {timings['clean']:.0f} s, "
            f"faulted run {timings['faulted']:.0f} s; {same} of {len(clean)} episodes with "
            f"the same metrics; {landed} of {n_sent} faults sent interrupted their episode"
            "\n\n" + "\n".join(rows) + "\n")
    if landed < n_sent:
        text += ("\nA fault sent after its episode's last step interrupts nothing and tests "
                 "nothing: run again with a smaller --after-s (the episodes were quicker).\n")
    (out / "restarts.md").write_text(text)
    print(text)
    return 0 if same == len(clean) and landed == n_sent else 1


if __name__ == "__main__":
    raise SystemExit(main())
