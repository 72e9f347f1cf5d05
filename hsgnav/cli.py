"""The ``hsgnav`` command: everything a user does, one subcommand each.

    hsgnav demo                          houses + episodes; hsg, fbe, oracle over Zenoh
    hsgnav scenes generate|show          seeded houses; a labelled top-down PNG
    hsgnav episodes generate             ObjectNav (or --task textnav) episodes, FMM geodesics
    hsgnav eval --episodes F --scenes D  run a set through the services, write tables
    hsgnav run --data D                  the runner alone, against running services
    hsgnav launch [SERVICE ...]          the compose services as local processes (--secure DIR)
    hsgnav sim | mapper | hsg | planner | vlm-gateway
                                         one service (also: python -m services.sim)
    hsgnav router [--secure DIR]         a Zenoh router for local runs (TLS, passwords, ACL)
    hsgnav secure init DIR               a CA, certificates, passwords and the ACL
    hsgnav info                          @rpc/info of every live service
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from hsgnav.datasets import (
    DEMO_EPISODES_PER_HOUSE,
    DEMO_HOUSES,
    DEMO_SEED,
    check_scenes,
    distractor_line,
    generate_episode_file,
    prepare_demo,
    scene_files,
)
from hsgnav.scene import styles
from services.planner.registry import AGENTS  # each agent, and the services it needs

log = logging.getLogger("hsgnav")

DEMO_DETECTOR = "noisy"


# --- data ---------------------------------------------------------------------------------

def _span(kind: type) -> Callable[[str], tuple]:
    """An argparse type for ``MIN-MAX`` (or one value for both)."""
    def parse(text: str) -> tuple:
        lo, sep, hi = text.partition("-")
        try:
            return kind(lo), kind(hi if sep else lo)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected MIN-MAX or one value, got {text!r}") from None
    return parse


def cmd_scenes_generate(args: argparse.Namespace) -> int:
    import dataclasses

    from hsgnav.scene.generator import family_size, generate_houses
    from hsgnav.scene.model import save_scene

    try:
        given = {"rooms": args.rooms, "area_m2": args.area_m2}
        size = dataclasses.replace(family_size(args.family),
                                   **{k: v for k, v in given.items() if v is not None})
        scenes = generate_houses(args.count, args.seed, prefix=args.prefix, size=size,
                                 family=args.family, style=args.style, surprise=args.surprise)
    except ValueError as exc:
        print(f"hsgnav scenes generate: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for scene in scenes:
        save_scene(scene, out / f"{scene.id}.scene.json")
        print(f"wrote {out / f'{scene.id}.scene.json'} ({len(scene.rooms)} rooms, "
              f"{len(scene.objects)} objects)")
    return 0


def cmd_bench_make(args: argparse.Namespace) -> int:
    from hsgnav.bench import make_bench

    manifest = make_bench(Path(args.out), quick=args.quick, dev=args.dev)
    for name, info in manifest["sets"].items():
        print(f"{name}: {info['episodes']} episodes in {info['houses']} houses "
              f"({100 * info['share_d0_over_10m']:.0f} % with d0 > 10 m), "
              f"{info['max_steps']} steps: {Path(args.out) / info['file']}")
        if "distractors" in info:
            print(f"  {distractor_line(info['distractors'])}")
    print(f"wrote {Path(args.out) / 'bench.json'}; run each set from {args.out} as it says")
    return 0


def cmd_scenes_stats(args: argparse.Namespace) -> int:
    from hsgnav.episodes.generate import DEFAULT_CATEGORIES
    from hsgnav.errors import FormatError
    from hsgnav.scene.model import load_scene
    from hsgnav.scene.stats import format_stats, set_stats
    from services.vlm_gateway.knowledge import Knowledge

    try:
        scenes = [load_scene(p) for p in scene_files(Path(args.dir))]
    except FormatError as exc:
        print(f"hsgnav scenes stats: {exc}", file=sys.stderr)
        return 2
    print(format_stats(set_stats(scenes, Knowledge.load(), DEFAULT_CATEGORIES)))
    return 0


def cmd_scenes_show(args: argparse.Namespace) -> int:
    from hsgnav.scene.model import load_scene
    from hsgnav.scene.topdown import save_scene_topdown

    scene = load_scene(args.scene)
    out = Path(args.out or Path(args.scene).with_suffix(".png"))
    save_scene_topdown(scene, out, px_per_m=args.px_per_m)
    print(f"wrote {out}")
    return 0


def cmd_episodes_generate(args: argparse.Namespace) -> int:
    extend = Path(args.extend) if args.extend else None
    try:
        n = generate_episode_file(Path(args.scenes), Path(args.out), args.per_scene,
                                  args.seed, args.min_d0_m, extend, args.task)
    except (ValueError, OSError) as exc:
        print(f"hsgnav episodes generate: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {n} episodes to {args.out}" + (f", after those of {extend}" if extend else ""))
    return 0


# --- running episodes ---------------------------------------------------------------------

SERVICE_COMMANDS = ("sim", "mapper", "hsg", "planner", "vlm-gateway")


def demo_description(agent: str) -> str:
    """What the demo prints of an agent: the registry's line and the processes it runs."""
    spec = AGENTS[agent]
    return f"{spec.description}; {', '.join(spec.services)} processes"


def cmd_demo(args: argparse.Namespace) -> int:
    """The demo is an evaluation (:func:`hsgnav.evaluation.run_matrix`) of the demo's
    agents on its own houses: the same checks, progress, pictures, watchdog and report."""
    from hsgnav.episodes.model import load_episodes
    from hsgnav.evaluation import run_matrix
    from hsgnav.run_spec import parse_run

    data_dir = Path(args.data)
    episodes_file = prepare_demo(data_dir, houses=args.houses, per_house=args.per_house,
                                 seed=args.seed)
    episodes = load_episodes(episodes_file)
    print(f"demo: {len(episodes)} ObjectNav episodes in {args.houses} houses ({data_dir}), "
          f"the {DEMO_DETECTOR} detector, {args.max_steps} steps at most")
    for agent in args.agents:
        print(f"  {demo_description(agent)}")
    out = data_dir / "results"
    code = run_matrix([parse_run(agent, DEMO_DETECTOR) for agent in args.agents], episodes,
                      out_dir=out, scenes_dir=data_dir / "scenes", detector=DEMO_DETECTOR,
                      max_steps=args.max_steps, progress=not args.no_progress,
                      video=args.video)
    print(f"\neach run's episodes.jsonl, summary.md and pictures/ in {out}/NAME; "
          f"service logs in {out / 'logs'}")
    return code


def _key_values(items: Sequence[str] | None, option: str) -> dict[str, str] | None:
    """``KEY=VALUE`` items as a mapping (None for none); ValueError naming a bad one."""
    if not items:
        return None
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ValueError(f"{option} {item!r}: expected SERVICE.KEY=VALUE")
        out[key] = value
    return out


def eval_experiment(args: argparse.Namespace):
    """The experiment of ``hsgnav eval``: the ``--config`` file, the options given
    replacing its values (:mod:`hsgnav.experiment`)."""
    from hsgnav.experiment import load_experiment
    from hsgnav.runtime.config import ConfigError

    try:
        settings = _key_values(args.set, "--set")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    runs = [*(args.agent or []), *(args.run or [])] or None
    negated = {k: (None if getattr(args, f"no_{k}") is None else not getattr(args, f"no_{k}"))
               for k in ("progress", "pictures", "report")}
    overrides = {"episodes": args.episodes, "scenes": args.scenes, "runs": runs,
                 "detector": args.detector, "out": args.out, "workers": args.workers,
                 "max_steps": args.max_steps, "limit": args.limit,
                 "episode_ids": args.episode_id, "long_only": args.long_only,
                 "resume": args.resume, "secure": args.secure, "video": args.video,
                 **negated}
    return load_experiment(args.config, overrides, settings)


def cmd_eval(args: argparse.Namespace) -> int:
    from hsgnav.episodes.model import load_episodes
    from hsgnav.evaluation import long_episodes, run_matrix
    from hsgnav.run_spec import RunSpecError, parse_run

    exp = eval_experiment(args)
    exp.check_settings()
    episodes = load_episodes(exp.episodes)
    if exp.episode_ids:
        wanted = set(exp.episode_ids)
        episodes = [e for e in episodes if e.episode_id in wanted]
        missing = wanted - {e.episode_id for e in episodes}
        if missing:
            print(f"hsgnav eval: no episode {', '.join(sorted(missing))} in {exp.episodes}",
                  file=sys.stderr)
            return 2
    if exp.long_only:
        episodes = long_episodes(episodes)
    episodes = episodes[: exp.limit]
    check_scenes(episodes, Path(exp.scenes))    # before any process starts
    try:
        runs = [parse_run(t, exp.detector) for t in exp.runs]
        return run_matrix(runs, episodes, out_dir=Path(exp.out), scenes_dir=Path(exp.scenes),
                          detector=exp.detector, workers=exp.workers,
                          max_steps=exp.max_steps, progress=exp.progress,
                          pictures=exp.pictures, report=exp.report, resume=exp.resume,
                          secure=Path(exp.secure) if exp.secure else None,
                          extra_env=exp.environment() or None, experiment=exp.to_dict(),
                          video=exp.video)
    except RunSpecError as exc:
        print(f"hsgnav eval: {exc}", file=sys.stderr)
        return 2


def cmd_run(args: argparse.Namespace) -> int:
    """The runner alone (compose's runner service): the services run already, and are
    watched as :class:`hsgnav.supervise.RunningServices` (one that dies or stops beating
    interrupts the episode, which runs again once every service is alive)."""
    from hsgnav.episodes.model import load_episodes
    from hsgnav.report import (
        SUMMARY_HEADER,
        markdown_table,
        result_row,
        stream_header,
        stream_line,
        summary_rows,
        write_pictures,
        write_results,
    )
    from hsgnav.run_spec import parse_run
    from hsgnav.runtime.config import load_config
    from hsgnav.supervise import RunnerConfig, RunningServices, supervise

    data_dir = Path(args.data)
    if args.prepare_demo:
        episodes_file = prepare_demo(data_dir)
    else:
        episodes_file = Path(args.episodes or data_dir / "demo.episodes.json")
    episodes = load_episodes(episodes_file)[: args.limit]
    out_dir = data_dir / "results" / args.agent
    spec = parse_run(f"{args.agent}={args.agent}")
    services = RunningServices(spec, load_config(RunnerConfig, "runner").robot,
                               out_dir=data_dir / "results", scenes_dir=data_dir / "scenes")
    print(stream_header(), flush=True)

    def on_result(result) -> None:
        print(stream_line(result_row(result)), flush=True)

    results = asyncio.run(supervise(services, episodes, client_env={},
                                    max_steps=args.max_steps, wait_s=args.wait_s,
                                    on_result=on_result))
    summary = write_results(out_dir, args.agent, results)
    write_pictures(out_dir, results, data_dir / "scenes")
    print()
    print(markdown_table(SUMMARY_HEADER, summary_rows(args.agent, summary)))
    return 0 if all(r.metrics is not None for r in results) else 1


LAUNCH_RESTARTS = 3   # a service that dies more often stops the launch


def cmd_launch(args: argparse.Namespace) -> int:
    from hsgnav.launcher import LocalLauncher, write_launch_file

    names = args.services or ["router", "sim", "mapper", "hsg", "planner", "vlm_gateway"]
    try:
        launcher = LocalLauncher(names, data_dir=args.data, secure=args.secure,
                                 router_port=args.port)
    except ValueError as exc:
        print(f"hsgnav launch: {exc}", file=sys.stderr)
        return 2
    launcher.start()
    write_launch_file(launcher, Path(args.launch_file))
    print(f"started {', '.join(names)}; zenoh endpoint {launcher.endpoint()} (written to "
          f"{args.launch_file}: a bare `hsgnav info` finds it); logs in {launcher.log_dir}; "
          "Ctrl-C stops")
    if args.secure:
        print("join it as the runner with: " + " ".join(
            f"{k}='{v}'" for k, v in launcher.client_env().items()))
    restarts: dict[str, int] = {}
    try:
        while True:
            for name, code in launcher.dead().items():
                restarts[name] = restarts.get(name, 0) + 1
                if name == "router" or restarts[name] > LAUNCH_RESTARTS:
                    print(f"hsgnav launch: {name} exited ({code}), "
                          f"{restarts[name] - 1} restarts already; stopping "
                          f"(logs in {launcher.log_dir})", file=sys.stderr)
                    return 1
                print(f"hsgnav launch: {name} exited ({code}); restarting it alone "
                      f"({restarts[name]} of {LAUNCH_RESTARTS})", file=sys.stderr)
                launcher.restart(name)
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        print(launcher.stop())
        Path(args.launch_file).unlink(missing_ok=True)
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    import msgspec

    from hsgnav.contracts.messages import InfoRequest
    from hsgnav.contracts.registry import info_channel
    from hsgnav.launcher import read_launch_file
    from hsgnav.runtime.config import load_config
    from hsgnav.runtime.node import Node, RpcError
    from hsgnav.supervise import RunnerConfig

    environ = dict(os.environ)
    where = "HSGNAV_ZENOH__CONNECT" if "HSGNAV_ZENOH__CONNECT" in environ else "Zenoh's default"
    launch = None if "HSGNAV_ZENOH__CONNECT" in environ else \
        read_launch_file(Path(args.launch_file))
    if launch is not None:
        environ.update(launch["client_env"])
        where = f"{args.launch_file} (hsgnav launch, pid {launch['pid']})"
        print(f"hsgnav info: joining {launch['endpoint']} from {where}", file=sys.stderr)

    async def main() -> int:
        config = load_config(RunnerConfig, "runner", environ=environ)
        node = await Node.open(config.zenoh, config.robot)
        try:
            names = await node.alive_services()
            for name in names:
                try:
                    info = await node.request(info_channel(name), InfoRequest(), 5.0)
                    print(json.dumps(msgspec.to_builtins(info)))
                except RpcError as exc:
                    print(f"{name}: {exc}")
        finally:
            await node.close()
        if not names:
            print(f"hsgnav info: no service of robot '{config.robot}' answered "
                  f"(endpoint from {where}: {config.zenoh.connect or 'none'}; start them "
                  "with `hsgnav launch`)", file=sys.stderr)
            return 1
        return 0

    return asyncio.run(main())


def cmd_service(args: argparse.Namespace) -> int:
    if args.command == "sim":
        from services.sim.service import main as service
    elif args.command == "mapper":
        from services.mapper.service import main as service
    elif args.command == "hsg":
        from services.hsg.service import main as service
    elif args.command == "vlm-gateway":
        from services.vlm_gateway.service import main as service
    else:
        from services.planner.service import main as service
    return service(["--config", args.config] if args.config else [])


def cmd_router(args: argparse.Namespace) -> int:
    from hsgnav.router import run_router
    from hsgnav.runtime.config import ServiceConfig, load_config

    try:
        # its own link to another router, if any: HSGNAV_ZENOH__CONNECT, __ROOT_CA, __USER ...
        uplink = load_config(ServiceConfig, "router").zenoh
        return run_router(args.listen, args.secure, uplink)
    except ValueError as exc:
        print(f"hsgnav router: {exc}", file=sys.stderr)
        return 2


def cmd_secure_export(args: argparse.Namespace) -> int:
    from hsgnav.security.credentials import export

    try:
        creds = export(args.dir, args.out, args.user, force=args.force)
    except ValueError as exc:
        print(f"hsgnav secure export: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {creds.root}: CA, router certificate, {args.user}'s password, certificate "
          f"and key; its router joins the robot's as {args.user}")
    return 0


def cmd_secure_init(args: argparse.Namespace) -> int:
    from hsgnav.security.credentials import init

    try:
        creds = init(args.dir, robots=args.robot or ["robot0"], hosts=args.host or [],
                     force=args.force)
    except ValueError as exc:
        print(f"hsgnav secure init: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {creds.root}: CA, router certificate, "
          f"{len(creds.users.read_text().splitlines())} users (a password and a client "
          "certificate each), access_control.json")
    return 0


# --- parser -------------------------------------------------------------------------------


VIDEO_HELP = ("also OUT/NAME/videos/{episode}.mp4: each step's camera beside the map as "
              "built, the trajectory and the decision (hsgnav/episode_video.py)")


class _KeysHelp(argparse.Action):
    """A service's ``--help``: the usual text, then its keys (imported only when asked)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from hsgnav.runtime.config import config_keys
        from services import config_type

        process = parser.prog.split()[-1].replace("-", "_")
        rows = config_keys(config_type(process), process)
        width = max(len(var) for var, _ in rows)
        keys = "\n".join(f"  {var:<{width}}  {default}" for var, default in rows)
        sys.stdout.write(parser.format_help() + f"\nkeys (variable, default):\n{keys}\n")
        parser.exit(0)


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (argparse says which option, and exits 2)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from hsgnav.scene.families import FAMILIES

    parser = argparse.ArgumentParser(prog="hsgnav", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="store_true")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="hsg, fbe and the oracle on ObjectNav episodes over "
                                       "Zenoh")
    demo.add_argument("--data", default="runs/demo", help="working folder (default %(default)s)")
    demo.add_argument("--houses", type=positive_int, default=DEMO_HOUSES,
                      help="demo houses generated (default %(default)s)")
    demo.add_argument("--per-house", type=positive_int, default=DEMO_EPISODES_PER_HOUSE,
                      help="episodes per house (default %(default)s)")
    demo.add_argument("--seed", type=int, default=DEMO_SEED,
                      help="seed of the houses and episodes (default %(default)s)")
    demo.add_argument("--max-steps", type=positive_int, default=500,
                      help="steps an episode may take (default %(default)s)")
    demo.add_argument("--agents", nargs="+", default=["hsg", "fbe", "oracle"],
                      choices=sorted(AGENTS), help="agents run (default: hsg fbe oracle)")
    demo.add_argument("--no-progress", action="store_true",
                      help="no per-episode progress and ETA on stderr")
    demo.add_argument("--video", action="store_true", help=VIDEO_HELP)
    demo.set_defaults(func=cmd_demo)

    bench = sub.add_parser("bench", help="the benchmark's houses and episodes").add_subparsers(
        dest="bench_command", required=True)
    make = bench.add_parser("make", help="write the benchmark from its fixed seeds")
    make.add_argument("--out", required=True)
    which = make.add_mutually_exclusive_group()
    which.add_argument("--quick", action="store_true",
                      help="only a 60-episode subset (3 houses a family, 5 episodes each)")
    which.add_argument("--dev", action="store_true",
                      help="the tuning set: the quick set's shape from other seeds and houses")
    make.set_defaults(func=cmd_bench_make)

    scenes = sub.add_parser("scenes", help="generate or show houses").add_subparsers(
        dest="scenes_command", required=True)
    gen = scenes.add_parser("generate", help="seeded furnished houses (hsgnav-scene/1)")
    gen.add_argument("--count", type=positive_int, required=True, help="houses to write")
    gen.add_argument("--seed", type=int, required=True, help="the first house's seed")
    gen.add_argument("--out", required=True, help="folder for the *.scene.json files")
    gen.add_argument("--prefix", default="house",
                     help="file and scene id prefix: PREFIX_0000 ... (default %(default)s)")
    gen.add_argument("--family", default="hallway", choices=FAMILIES,
                     help="house family (default %(default)s): hallway (rooms off a "
                     "hallway), wings (2-3 wings, 200-450 m2, joined by long corridors), "
                     "suites (rooms behind rooms), open-plan (zones without walls)")
    gen.add_argument("--rooms", type=_span(int), metavar="MIN-MAX",
                     help="rooms per house, drawn uniformly (default per family; "
                     "hallway 4-12, wings 11-18, suites 8-13, open-plan 7-11)")
    gen.add_argument("--area-m2", type=_span(float), metavar="MIN-MAX",
                     help="floor area the house is clipped to (default per family; "
                     "hallway 55-240, each room drawing 10-18 m2 before the clip; wings "
                     "210-440; suites and open-plan 90-240)")
    gen.add_argument("--style", default=styles.MIXED, choices=[styles.MIXED, *styles.STYLES],
                     help="household style of the contents (default mixed: drawn per house; "
                     "classic: the houses of every benchmark before issue 21)")
    gen.add_argument("--surprise", type=float, default=styles.SURPRISE_DEFAULT, metavar="P",
                     help="share of movable objects placed where the style does not expect "
                     f"them (default {styles.SURPRISE_DEFAULT})")
    gen.set_defaults(func=cmd_scenes_generate)
    stats = scenes.add_parser("stats", help="how far a folder of houses is from the prior")
    stats.add_argument("dir")
    stats.set_defaults(func=cmd_scenes_stats)
    show = scenes.add_parser("show", help="top-down PNG of a scene file")
    show.add_argument("scene")
    show.add_argument("--out")
    show.add_argument("--px-per-m", type=float, default=40.0)
    show.set_defaults(func=cmd_scenes_show)

    eps = sub.add_parser("episodes", help="generate episodes").add_subparsers(
        dest="episodes_command", required=True)
    egen = eps.add_parser("generate", help="ObjectNav (or TextNav) episodes for every scene "
                                           "of a folder")
    egen.add_argument("--scenes", required=True, help="folder of *.scene.json")
    egen.add_argument("--task", default="objectnav", choices=("objectnav", "textnav"),
                      help="objectnav (default: every instance of a category is a goal) or "
                      "textnav (one described instance of a category the house holds at "
                      "least twice; d0 to it alone)")
    egen.add_argument("--per-scene", type=positive_int, default=10,
                      help="episodes per house (default %(default)s)")
    egen.add_argument("--seed", type=int, default=0, help="seed (default %(default)s)")
    egen.add_argument("--out", required=True, help="episodes file (.json or .json.gz)")
    egen.add_argument("--min-d0-m", type=float, metavar="M",
                      help="only starts at least M m (geodesic) from the target; default 1 "
                      "(and a third of the episodes above 10 m where the house allows)")
    egen.add_argument("--extend", metavar="FILE",
                      help="write FILE's episodes first, then the new ones numbered on "
                      "(use another seed than FILE's): a bigger set on which FILE's runs "
                      "resume")
    egen.set_defaults(func=cmd_episodes_generate)

    from hsgnav.experiment import DETECTORS
    from hsgnav.experiment import default as exp_default

    ev = sub.add_parser("eval", help="run agents x configurations on an episode set",
                        description="Every run on the same episodes, each through its own "
                        "service processes (see hsgnav/evaluation.py); tables of all runs in "
                        "OUT/report.md. Everything can come from an experiment file "
                        "(--config, hsgnav/experiment.py); an option given here replaces "
                        "the file's value.")
    ev.add_argument("--config", metavar="EXP.yaml",
                    help="an experiment file holding any of the options below (e.g. "
                    "benchmarks/experiments/table1_main.yaml)")
    ev.add_argument("--episodes", help="episodes file (.json or .json.gz); required here or "
                    "in the file")
    ev.add_argument("--scenes", help="folder of the scenes they name; required here or in "
                    "the file")
    ev.add_argument("--run", action="append", metavar="[NAME=]AGENT[:KEY=VALUE,...]",
                    help="a run (repeatable), e.g. hsg, fbe, greedy-semantic, oracle, "
                    "h0=hsg:horizon=0, l1=hsg:levels=1, noev=hsg:evidence=false, "
                    "minilm=hsg:prior=minilm, hsg:hsg.update_every=5 (default: "
                    f"{' '.join(exp_default('runs'))})")
    ev.add_argument("--agent", action="append", choices=sorted(AGENTS),
                    help="a run of this agent with its defaults (repeatable)")
    ev.add_argument("--detector", choices=DETECTORS,
                    help="noise profile of the simulated detector (agents with a mapper; "
                    f"default {exp_default('detector')})")
    ev.add_argument("--workers", type=positive_int,
                    help="parallel pipelines per run, each under its own robot key; "
                    "episodes are dealt by whole scenes, so at most one per scene "
                    f"(default {exp_default('workers')})")
    ev.add_argument("--out", help="results folder: OUT/NAME/ per run, OUT/report.md "
                    f"(default {exp_default('out')})")
    ev.add_argument("--limit", type=positive_int, help="only the first N episodes")
    ev.add_argument("--episode-id", action="append", help="run only these (repeatable)")
    ev.add_argument("--long-only", action="store_true", default=None,
                    help="only episodes with d0 > 10 m")
    ev.add_argument("--max-steps", type=positive_int,
                    help=f"steps an episode may take (default {exp_default('max_steps')})")
    ev.add_argument("--set", action="append", metavar="SERVICE.KEY=VALUE",
                    help="a service key for every run's processes (repeatable), e.g. "
                    "sim.width_px=320; the file's `settings`")
    ev.add_argument("--no-progress", action="store_true", default=None,
                    help="no progress and ETA on stderr")
    ev.add_argument("--no-pictures", action="store_true", default=None,
                    help="no per-episode pictures")
    ev.add_argument("--no-report", action="store_true", default=None,
                    help="no OUT/report.md at the end")
    ev.add_argument("--secure", metavar="DIR", default=None,
                    help="over the secured fabric: a `hsgnav secure init DIR --robot '*'` "
                    "folder (TLS, a password per process, the access-control list)")
    ev.add_argument("--resume", action="store_true", default=None,
                    help="keep the episodes a run already finished in OUT/NAME (same episode)")
    ev.add_argument("--video", action="store_true", default=None, help=VIDEO_HELP)
    ev.set_defaults(func=cmd_eval)

    run = sub.add_parser("run", help="the runner alone, against services already running")
    run.add_argument("--data", default="data")
    run.add_argument("--episodes")
    run.add_argument("--prepare-demo", action="store_true")
    run.add_argument("--agent", default="oracle", choices=sorted(AGENTS),
                     help="the agent the running planner uses (decides what to wait for)")
    run.add_argument("--limit", type=positive_int)
    run.add_argument("--max-steps", type=positive_int, default=500)
    run.add_argument("--wait-s", type=float, default=120.0)
    run.set_defaults(func=cmd_run)

    launch = sub.add_parser("launch", help="run compose services as local processes")
    launch.add_argument("services", nargs="*")
    launch.add_argument("--data", default="data")
    launch.add_argument("--port", type=int, default=None,
                        help="the router's port on 127.0.0.1 (default: a free one)")
    launch.add_argument("--launch-file", default="runs/launch.json",
                        help="where to write how to join this launch (default: %(default)s)")
    launch.add_argument("--secure", metavar="DIR", default=None,
                        help="a `hsgnav secure init` folder: TLS, passwords, the ACL")
    launch.set_defaults(func=cmd_launch)

    for name in SERVICE_COMMANDS:
        svc = sub.add_parser(name, help=f"run the {name} service", add_help=False,
                             description=f"The {name} service. Every key is set by a "
                             "--config YAML file (its path as the nesting) or by its "
                             "variable in the environment, which beats the file; an "
                             "unknown key is an error.")
        svc.add_argument("-h", "--help", action=_KeysHelp, nargs=0,
                         help="this help, with every key, its variable and its default")
        svc.add_argument("--config", help="a YAML file of keys")
        svc.set_defaults(func=cmd_service)

    router = sub.add_parser("router", help="a Zenoh router (Python session, router mode)")
    router.add_argument("--listen", action="append", default=None)
    router.add_argument("--secure", metavar="DIR", default=None,
                        help="TLS, passwords and the ACL from a `hsgnav secure init` folder")
    router.set_defaults(func=cmd_router)

    secure = sub.add_parser("secure", help="credentials for the secured fabric").add_subparsers(
        dest="secure_command", required=True)
    sinit = secure.add_parser("init", help="a CA, the router's certificate, passwords, ACL")
    sinit.add_argument("dir")
    sinit.add_argument("--robot", action="append", default=None,
                       help="a robot whose pipeline it admits (repeat; default robot0; "
                            "'*': any robot)")
    sinit.add_argument("--host", action="append", default=None,
                       help="a name or address the router is reached at besides localhost")
    sinit.add_argument("--force", action="store_true", help="replace existing credentials")
    sinit.set_defaults(func=cmd_secure_init)
    sexp = secure.add_parser("export", help="the folder of another host, whose router joins "
                                            "the robot's as one user (e.g. the gateway's)")
    sexp.add_argument("dir")
    sexp.add_argument("out")
    sexp.add_argument("--user", required=True, help="e.g. vlm_gateway.robot0")
    sexp.add_argument("--force", action="store_true", help="replace existing credentials")
    sexp.set_defaults(func=cmd_secure_export)

    info = sub.add_parser("info", help="@rpc/info of every live service")
    info.add_argument("--launch-file", default="runs/launch.json",
                      help="a running `hsgnav launch`'s file, used unless "
                           "HSGNAV_ZENOH__CONNECT is set (default: %(default)s)")
    info.set_defaults(func=cmd_info)
    return parser


def _stop_on_signals() -> None:
    """SIGTERM unwinds like Ctrl-C, so launched services are stopped, not orphaned; and
    SIGINT is Ctrl-C even when it came in ignored (bash starts a script's background
    commands so, and Python then keeps ignoring it: a `kill -INT` stopped nothing)."""
    import signal

    def handler(signum, _frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in ("demo", "eval", "launch", "run"):
        _stop_on_signals()
    if args.command == "router" and not args.listen:
        args.listen = [f"{'tls' if args.secure else 'tcp'}/127.0.0.1:7447"]
    if args.command not in SERVICE_COMMANDS:
        logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                            format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from hsgnav.errors import FormatError
    from hsgnav.runtime.config import ConfigError

    try:
        return args.func(args)
    except (FormatError, ConfigError, FileNotFoundError) as exc:
        # a bad or missing input file or setting: one line, exit 2, no traceback (issue 27)
        what = f"{exc.strerror}: {exc.filename}" if isinstance(exc, FileNotFoundError) \
            and exc.filename else str(exc)
        print(f"hsgnav {args.command}: {what}", file=sys.stderr)
        return 2
