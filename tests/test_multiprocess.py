"""Router, sim and planner as separate OS processes, started from compose.yaml's commands;
the runner is compose's runner service, a process of its own too."""

from __future__ import annotations

import os
import subprocess
import time

from hsgnav.cli import prepare_demo
from hsgnav.launcher import LocalLauncher, launch_specs, load_compose


def test_compose_services_run_the_demo_as_separate_processes(tmp_path):
    prepare_demo(tmp_path)  # what the runner's --prepare-demo would do; reused as is
    small = {"HSGNAV_SIM__WIDTH_PX": "160", "HSGNAV_SIM__HEIGHT_PX": "120"}
    launcher = LocalLauncher(["router", "sim", "planner"], data_dir=tmp_path, extra_env=small)
    with launcher:
        (runner,), _ = launch_specs(load_compose(launcher.compose_path), ["runner"],
                                    data_dir=tmp_path, rewriter=launcher.rewriter)
        proc = subprocess.run(runner.argv, env={**os.environ, **runner.env},
                              cwd=launcher.compose_path.parent, capture_output=True,
                              text=True, timeout=300)
        launcher.check_running()
        start = time.monotonic()
        codes = launcher.stop()
        stop_s = time.monotonic() - start
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| demo_")]
    assert len(rows) == 6 and all("| yes " in row for row in rows), proc.stdout
    assert "| oracle | all " in proc.stdout and "100.0" in proc.stdout
    assert codes == {"sim": 0, "planner": 0, "router": 0}
    assert stop_s < 5.0 * 2  # two groups (services, then router), each within 5 s
    assert (tmp_path / "results" / "oracle" / "episodes.jsonl").is_file()
