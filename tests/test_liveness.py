"""Liveness (issue 26): heartbeats and the runner's watchdog (a SIGSTOPped service is
named within seconds, a busy one is not), and one service restarted alone."""

from __future__ import annotations

import asyncio
import os
import signal
import time

from hsgnav.contracts.messages import Heartbeat
from hsgnav.launcher import LocalLauncher
from hsgnav.runner import episode_timeout, wait_for_services
from hsgnav.runtime.config import ZenohSettings
from hsgnav.runtime.heartbeat import Watchdog
from hsgnav.runtime.node import Node


class _Sub:
    def undeclare(self):
        pass


class _Task:
    def cancel(self):
        pass


class _Node:
    """Enough of a Node for the watchdog's arithmetic."""

    def subscribe(self, channel):
        return _Sub()

    def spawn(self, coro):
        coro.close()
        return _Task()


def test_the_watchdog_names_silence_and_a_blocked_loop_and_nothing_else():
    dog = Watchdog(_Node(), ["sim", "mapper", "planner"], stale_s=5.0, loop_stuck_s=60.0)
    t0 = dog.started
    assert dog.stuck(t0 + 1.0) == {}                       # a grace of stale_s at start
    beat = Heartbeat(service="sim", pid=1, seq=3, handled=10, loop_lag_ms=20.0)
    dog.last["sim"] = (t0 + 2.0, beat)
    dog.last["mapper"] = (t0 + 2.0, Heartbeat(service="mapper", pid=2, seq=3, handled=10,
                                               loop_lag_ms=90_000.0))
    stuck = dog.stuck(t0 + 6.0)
    assert set(stuck) == {"mapper", "planner"}
    assert stuck["mapper"].why == "event loop blocked for 90 s" and not stuck["mapper"].silent
    assert stuck["planner"].why == "no heartbeat in 6.0 s" and stuck["planner"].silent
    late = dog.stuck(t0 + 7.5)["sim"]
    assert str(late) == "no heartbeat for 5.5 s (last seq 3)" and late.silent


def test_a_service_restarted_behind_the_runners_back_is_named():
    """compose brings a dead service back within seconds, before it would be silent for
    stale_s: the new process's beats (another pid, or seq from 0 in a container whose pid
    is the same) name it, since the lockstep message it held is lost."""
    dog = Watchdog(_Node(), ["planner", "mapper"], stale_s=5.0)
    t0 = dog.started

    def beat(service, pid, seq):
        return Heartbeat(service=service, pid=pid, seq=seq, handled=0, loop_lag_ms=1.0)
    dog.note(beat("planner", 7, 4), t0 + 1.0)
    dog.note(beat("planner", 7, 5), t0 + 2.0)
    dog.note(beat("mapper", 1, 8), t0 + 1.0)
    assert dog.stuck(t0 + 2.5) == {}
    dog.note(beat("planner", 9, 0), t0 + 3.0)       # a new pid
    dog.note(beat("mapper", 1, 0), t0 + 3.0)        # the same pid, seq from 0
    stuck = dog.stuck(t0 + 3.5)
    assert stuck["planner"].why == "restarted (pid 7 seq 5, then pid 9 seq 0)"
    assert stuck["mapper"].why.startswith("restarted (pid 1 seq 8")
    assert not stuck["planner"].silent


def test_a_sigstopped_service_is_named_within_seconds_and_again_alive_after_sigcont(
        tmp_path):
    launcher = LocalLauncher(["router", "sim"], data_dir=tmp_path)

    async def main():
        node = await Node.open(ZenohSettings(mode="client", connect=[launcher.endpoint()]),
                               "robot0")
        try:
            await wait_for_services(node, ["sim"], 60.0)
            dog = Watchdog(node, ["sim"], stale_s=3.0)
            await asyncio.sleep(2.5)
            assert dog.stuck() == {}
            first = dog.last["sim"][1]
            assert first.service == "sim" and first.pid == launcher.processes["sim"].pid
            os.kill(first.pid, signal.SIGSTOP)
            stopped = time.monotonic()
            while not dog.stuck():
                await asyncio.sleep(0.2)
                assert time.monotonic() - stopped < 8.0, "not noticed within 8 s"
            assert "no heartbeat for" in dog.stuck()["sim"].why
            os.kill(first.pid, signal.SIGCONT)
            await asyncio.sleep(2.0)
            assert dog.stuck() == {}
            assert dog.last["sim"][1].seq > first.seq
            dog.close()
        finally:
            await node.close()

    with launcher:
        asyncio.run(main())


def test_one_service_restarts_alone_and_rejoins_the_same_router(tmp_path):
    launcher = LocalLauncher(["router", "sim", "mapper"], data_dir=tmp_path)

    async def alive(node, want: set[str]) -> None:
        deadline = time.monotonic() + 60.0
        while set(await node.alive_services(timeout_s=1.0)) != want:
            assert time.monotonic() < deadline, "services did not come back"
            await asyncio.sleep(0.2)

    async def main():
        node = await Node.open(ZenohSettings(mode="client", connect=[launcher.endpoint()]),
                               "robot0")
        try:
            await alive(node, {"sim", "mapper"})
            before = {n: p.pid for n, p in launcher.processes.items()}
            launcher.processes["mapper"].kill()
            launcher.processes["mapper"].wait()
            assert launcher.dead() == {"mapper": -signal.SIGKILL}
            launcher.restart("mapper")
            await alive(node, {"sim", "mapper"})
            after = {n: p.pid for n, p in launcher.processes.items()}
            assert after["router"] == before["router"] and after["sim"] == before["sim"]
            assert after["mapper"] != before["mapper"] and launcher.dead() == {}
        finally:
            await node.close()

    with launcher:
        asyncio.run(main())


def test_a_bare_info_finds_the_running_launch_and_says_when_nothing_answers(tmp_path):
    """issue 27: `hsgnav launch` writes how to join it; `hsgnav info` reads that."""
    import subprocess
    import sys

    from hsgnav.launcher import free_port, read_launch_file, wait_port

    launch_file = tmp_path / "launch.json"
    env = {k: v for k, v in os.environ.items() if not k.startswith("HSGNAV_ZENOH__")}
    port = free_port()
    launch = subprocess.Popen([sys.executable, "-m", "hsgnav", "launch", "router", "sim",
                               "--port", str(port), "--launch-file", str(launch_file),
                               "--data", str(tmp_path)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True,
                              # as bash starts a script's background command: SIGINT ignored
                              preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    info = [sys.executable, "-m", "hsgnav", "info", "--launch-file", str(launch_file)]
    try:
        wait_port(port, 60.0)     # 30 s ran out beside nine evaluations (session 23)
        deadline = time.monotonic() + 60.0
        while True:
            out = subprocess.run(info, env=env, capture_output=True, text=True, timeout=60)
            if out.returncode == 0 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert out.returncode == 0, out.stderr
        assert '"name": "sim"' in out.stdout
        assert f"tcp/127.0.0.1:{port}" in out.stderr and "hsgnav launch, pid" in out.stderr
    finally:
        launch.send_signal(signal.SIGINT)
        try:
            launch.wait(timeout=60)
        except subprocess.TimeoutExpired:
            launch.kill()        # not to leave it running (its services get SIGTERM)
            launch.wait()
            raise
    assert read_launch_file(launch_file) is None and not launch_file.exists()
    # the runner's own keys (hsgnav.supervise.RunnerConfig) are the runner's, not unknown
    out = subprocess.run(info, env={**env, "HSGNAV_RUNNER__HEARTBEAT_STALE_S": "30"},
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "no service of robot 'robot0' answered" in out.stderr


def test_a_pipelines_trouble_says_whether_a_service_fell_silent():
    """The runner's hint about CPU starvation (HSGNAV_RUNNER__HEARTBEAT_STALE_S) follows
    the watchdog's typed reason, not the words of its text."""
    from hsgnav.runtime.heartbeat import Stuck
    from hsgnav.supervise import Trouble, _trouble

    class Pipeline:
        def __init__(self, dead=None):
            self._dead = dead

        def dead(self):
            return self._dead

    class Dog:
        def __init__(self, stuck):
            self._stuck = stuck

        def stuck(self):
            return self._stuck

    assert _trouble(Pipeline(), Dog({})) is None
    silent = _trouble(Pipeline(), Dog({"sim": Stuck("no heartbeat for 5.2 s", silent=True),
                                       "mapper": Stuck("event loop blocked for 130 s")}))
    assert silent == Trouble("sim stuck: no heartbeat for 5.2 s, mapper stuck: event loop "
                             "blocked for 130 s", silent=True)
    blocked = _trouble(Pipeline(), Dog({"mapper": Stuck("event loop blocked for 130 s")}))
    assert not blocked.silent and str(blocked) == "mapper stuck: event loop blocked for 130 s"
    dead = _trouble(Pipeline("sim exited (1)"), Dog({"sim": Stuck("x", silent=True)}))
    assert dead == Trouble("sim exited (1)")


def test_a_long_episode_gets_a_longer_timeout():
    """600 s, or 1.2 s a step: a 1000-step episode on a loaded machine (0.6 s a step) is not
    given up at 600 s (session 27 lost two of the L x H curve's that way)."""
    assert episode_timeout(500) == 600.0 and episode_timeout(1000) == 1200.0
