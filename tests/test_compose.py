"""compose.yaml is the source of the service commands: parse it and check it is runnable."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from hsgnav.cli import build_parser
from hsgnav.launcher import Rewriter, default_compose_path, launch_specs, load_compose

ROOT = Path(__file__).resolve().parents[1]


def test_compose_declares_router_and_one_container_per_service_from_one_image():
    compose = load_compose(default_compose_path())
    services = compose["services"]
    assert {"router", "sim", "planner", "runner"} <= set(services)
    images = {services[n]["image"] for n in services if n != "router"}
    assert len(images) == 1
    assert services["sim"]["build"] == "."
    assert (ROOT / "Dockerfile").is_file()


def test_router_image_is_pinned_to_the_zenoh_minor_version():
    router = load_compose(default_compose_path())["services"]["router"]
    tag = router["image"].split(":")[1]
    installed = importlib.metadata.version("eclipse-zenoh")
    assert tag.split(".")[:2] == installed.split(".")[:2]


def test_every_hsgnav_command_in_compose_parses_with_our_cli():
    compose = load_compose(default_compose_path())
    parser = build_parser()
    for name, service in compose["services"].items():
        command = service.get("x-local-command") or service["command"]
        assert command[0] == "hsgnav", name
        args = parser.parse_args(command[1:])
        assert callable(args.func)


def test_launcher_rewrites_container_endpoints_and_mounts(tmp_path):
    compose = load_compose(default_compose_path())
    specs, rewriter = launch_specs(compose, ["router", "sim"], data_dir=tmp_path)
    router, sim = specs
    port = rewriter.ports["7447"]
    assert f"tcp/127.0.0.1:{port}" in router.argv
    assert sim.env["HSGNAV_ZENOH__CONNECT"] == f'["tcp/127.0.0.1:{port}"]'
    assert sim.env["HSGNAV_SIM__SCENES_DIR"] == str(tmp_path / "scenes")
    assert sim.argv[1:3] == ["-m", "hsgnav"]
    other = Rewriter({"router"}, {})
    assert other("tcp/example.org:7447") == "tcp/example.org:7447"
