"""Configuration: file + environment, unknown keys rejected."""

from __future__ import annotations

import pytest

from hsgnav.runtime.config import ConfigError, ServiceConfig, config_digest, load_config
from services.planner.service import PlannerConfig
from services.sim.service import SimConfig


def test_file_then_environment_overrides(tmp_path):
    path = tmp_path / "sim.yaml"
    path.write_text("robot: r1\nwidth_px: 320\nzenoh:\n  mode: client\n")
    env = {"HSGNAV_SIM__WIDTH_PX": "160", "HSGNAV_ZENOH__CONNECT": '["tcp/127.0.0.1:7"]',
           "HSGNAV_PLANNER__AGENT": "oracle", "PATH": "/bin"}
    config = load_config(SimConfig, "sim", path, env)
    assert config.robot == "r1" and config.width_px == 160
    assert config.zenoh.mode == "client" and config.zenoh.connect == ["tcp/127.0.0.1:7"]


@pytest.mark.parametrize("env, needle", [
    ({"HSGNAV_ROBOTT": "x"}, "HSGNAV_ROBOTT"),
    ({"HSGNAV_SIM__WIDTH": "3"}, "width"),
    ({"HSGNAV_SIM__WIDTH_PX": "wide"}, "width_px"),
    ({"HSGNAV_ZENOH__PORT": "1"}, "port"),
])
def test_unknown_or_invalid_environment_keys_are_rejected(env, needle):
    with pytest.raises(ConfigError, match=needle):
        load_config(SimConfig, "sim", None, env)


def test_unknown_key_in_file_is_rejected(tmp_path):
    path = tmp_path / "planner.yaml"
    path.write_text("agnet: oracle\n")
    with pytest.raises(ConfigError, match="agnet"):
        load_config(PlannerConfig, "planner", path, {})


def test_invalid_agent_is_rejected():
    with pytest.raises(ConfigError, match="agent"):
        load_config(PlannerConfig, "planner", None, {"HSGNAV_PLANNER__AGENT": "teleport"})


def test_digest_changes_with_the_config():
    a = load_config(ServiceConfig, "runner", None, {})
    b = load_config(ServiceConfig, "runner", None, {"HSGNAV_ROBOT": "other"})
    assert config_digest(a) == config_digest(load_config(ServiceConfig, "runner", None, {}))
    assert config_digest(a) != config_digest(b)


def test_a_service_run_alone_with_an_unknown_key_says_so_in_one_line():
    """issue 27: an unknown HSGNAV_SIM__ key gave a 20-line traceback."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    out = subprocess.run([sys.executable, "-m", "hsgnav", "sim"], capture_output=True,
                         text=True, timeout=60, cwd=Path(__file__).resolve().parents[1],
                         env={**os.environ, "HSGNAV_SIM__WIDHT_PX": "3"})
    assert out.returncode == 2
    lines = [x for x in out.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "unknown field `widht_px`" in lines[0], out.stderr


def test_the_planner_waits_for_a_graph_longer_than_hsg_may_hold_it():
    """hsg holds a due step's graph for its own answers due then, each up to its gateway
    deadline; a planner that gave up sooner went on without the graph, and lockstep results
    depended on the machine's speed (session 25: 807 late graphs with a 5 s model)."""
    from services.hsg.service import HsgConfig
    from services.planner.config import PlannerConfig

    assert PlannerConfig().graph_wait_s > HsgConfig().gateway_deadline_s + 5
