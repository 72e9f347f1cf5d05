"""Router, sim, mapper, hsg, planner and the gateway as separate OS processes, started from
compose.yaml's commands; the runner is compose's runner service, a process of its own too."""

from __future__ import annotations

import json
import os
import subprocess
import time

import msgspec

from hsgnav.cli import prepare_demo
from hsgnav.contracts.messages import SceneGraph
from hsgnav.launcher import LocalLauncher, launch_specs, load_compose

SERVICES = ["router", "sim", "mapper", "hsg", "planner", "vlm_gateway"]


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
    assert "| hsg " in proc.stdout          # compose's default agent: the paper's
    assert codes == {"sim": 0, "mapper": 0, "hsg": 0, "planner": 0, "vlm_gateway": 0,
                     "router": 0}
    assert stop_s < 5.0 * 2  # two groups (services, then router), each within 5 s
    results = tmp_path / "results" / "hsg"
    lines = (results / "episodes.jsonl").read_text().splitlines()
    assert all(json.loads(line)["metrics"]["steps"] > 0 for line in lines)
    assert len(list((results / "pictures").glob("*.png"))) == 2
    # The scene graph followed both episodes, with captions from the gateway process.
    graphs = sorted((tmp_path / "hsg").glob("*/state.msgpack"))
    assert len(graphs) == 2 and all(p.with_name("graph.png").is_file() for p in graphs)
    graph = msgspec.convert(msgspec.msgpack.decode(graphs[0].read_bytes())["graph"],
                            SceneGraph)
    zones = [n for n in graph.nodes if n.layer == "zone"]
    assert zones and any(z.description_source == "offline" for z in zones)
    assert (tmp_path / "cache" / "vlm_gateway.sqlite").is_file()
