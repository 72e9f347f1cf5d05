"""Router, sim, mapper and planner as separate OS processes, started from compose.yaml's
commands; the runner is compose's runner service, a process of its own too."""

from __future__ import annotations

import json
import os
import subprocess
import time

from hsgnav.cli import prepare_demo
from hsgnav.launcher import LocalLauncher, launch_specs, load_compose

SERVICES = ["router", "sim", "mapper", "planner"]


def test_compose_services_run_demo_episodes_as_separate_processes(tmp_path):
    prepare_demo(tmp_path)  # what the runner's --prepare-demo would do; reused as is
    small = {"HSGNAV_SIM__WIDTH_PX": "320", "HSGNAV_SIM__HEIGHT_PX": "240"}
    launcher = LocalLauncher(SERVICES, data_dir=tmp_path, extra_env=small)
    with launcher:
        (runner,), _ = launch_specs(load_compose(launcher.compose_path), ["runner"],
                                    data_dir=tmp_path, rewriter=launcher.rewriter)
        proc = subprocess.run([*runner.argv, "--limit", "2"], env={**os.environ, **runner.env},
                              cwd=launcher.compose_path.parent, capture_output=True,
                              text=True, timeout=400)
        launcher.check_running()
        start = time.monotonic()
        codes = launcher.stop()
        stop_s = time.monotonic() - start
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| demo_")]
    assert len(rows) == 2 and not any("error" in row for row in rows), proc.stdout
    assert "| fbe " in proc.stdout
    assert codes == {"sim": 0, "mapper": 0, "planner": 0, "router": 0}
    assert stop_s < 5.0 * 2  # two groups (services, then router), each within 5 s
    results = tmp_path / "results" / "fbe"
    lines = (results / "episodes.jsonl").read_text().splitlines()
    assert all(json.loads(line)["metrics"]["steps"] > 0 for line in lines)
    assert len(list((results / "pictures").glob("*.png"))) == 2
