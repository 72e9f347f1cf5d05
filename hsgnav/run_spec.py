"""The run specification of ``hsgnav eval --run``: which agent, with which settings.

A *run* is one agent with one configuration, written ``[NAME=]AGENT[:KEY=VALUE,...]``:

- ``hsg``, ``fbe``, ``greedy-semantic``, ``oracle``: the agents of the planner's registry
  (``services/planner/registry.py``; ``oracle`` reads ground truth: a labelled upper
  bound);
- a bare key is a planner key: one of the service's (``seed``, ...) or of the settings
  groups the agent reads (``horizon``, ``levels``, ``evidence``, ``num_sims`` are
  ``planner.hsg.*``): ``h0=hsg:horizon=0`` sets ``planner.hsg.horizon``;
- ``SERVICE.KEY[.SUB]`` sets any service's key: ``hsg.update_every=5``,
  ``vlm_gateway.backend=minilm``;
- ``prior=SOURCE`` is short for ``vlm_gateway.routes.prior=SOURCE`` (offline, minilm,
  openai): where the belief's priors come from.

Every key is checked against the services' configuration types before anything starts.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from hsgnav.experiment import PROCESS_ENV, settings_variable
from services.planner.registry import AGENTS  # names and services (imports no agent)

_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")


class RunSpecError(ValueError):
    """A run specification that names an unknown agent, service or key."""


@dataclass(frozen=True)
class RunSpec:
    name: str
    agent: str
    settings: dict[str, str] = field(default_factory=dict)   # "service.key" -> raw value

    @property
    def services(self) -> list[str]:
        return list(AGENTS[self.agent].services)

    def env(self) -> dict[str, str]:
        """The ``HSGNAV_...`` variables of this run's settings."""
        return {settings_variable(dotted): value for dotted, value in self.settings.items()}

    def describe(self) -> dict[str, object]:
        return {"name": self.name, "agent": self.agent, "settings": dict(self.settings)}


def parse_run(text: str, detector: str = "noisy") -> RunSpec:
    """``[NAME=]AGENT[:KEY=VALUE,...]`` (see the module docstring)."""
    name, sep, rest = text.partition("=")
    if not sep or ":" in name:
        name, rest = "", text
    agent, _, keys = rest.partition(":")
    if agent not in AGENTS:
        raise RunSpecError(f"run '{text}': unknown agent '{agent}' "
                           f"(known: {', '.join(AGENTS)})")
    settings: dict[str, str] = {}
    for item in filter(None, (k.strip() for k in keys.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise RunSpecError(f"run '{text}': '{item}' is not KEY=VALUE")
        if key == "prior":
            key = "vlm_gateway.routes.prior"
        elif "." not in key or key.split(".")[0] in _planner_heads():
            key = f"planner.{_planner_key(text, agent, key)}"
        elif key.startswith("planner."):
            key = f"planner.{_planner_key(text, agent, key.removeprefix('planner.'))}"
        service = key.split(".")[0]
        if service not in PROCESS_ENV:
            raise RunSpecError(f"run '{text}': unknown service '{service}' in '{item}' "
                               f"(known: {', '.join(PROCESS_ENV)})")
        if service not in AGENTS[agent].services:
            raise RunSpecError(f"run '{text}': agent '{agent}' runs no {service} "
                               f"(it runs {', '.join(AGENTS[agent].services)})")
        settings[key] = value
    if not name:
        name = agent if agent == "oracle" else f"{agent}_{detector}"
        if settings:
            name += "_" + "_".join(f"{k.split('.')[-1]}{v}" for k, v in settings.items())
    name = name.lower()
    if not _NAME.match(name):
        raise RunSpecError(f"run '{text}': name '{name}' must be lower-case letters, digits, "
                           "'_', '-' or '.'")
    return RunSpec(name, agent, settings)


def _planner_heads() -> frozenset[str]:
    """Names that start a planner key without ``planner.``: its settings groups
    (``follower.squeeze_radius_m``, ``greedy.order``), except ``hsg``, the service's name."""
    from services.planner.config import GROUPS

    return frozenset(GROUPS) - set(PROCESS_ENV)


def _planner_key(text: str, agent: str, key: str) -> str:
    from services.planner.config import resolve_key  # the planner's settings types

    try:
        return resolve_key(agent, key)
    except ValueError as exc:
        raise RunSpecError(f"run '{text}': {exc}") from None


def check_run(spec: RunSpec, environ: dict[str, str]) -> None:
    """Load every service configuration of ``spec`` as its process would: a wrong key or
    value is a RunSpecError here, before any process starts."""
    from hsgnav.runtime.config import ConfigError, load_config
    from services import config_type

    env = {**environ, **spec.env()}
    for service in spec.services:
        try:
            load_config(config_type(service), service, environ=env)
        except (ConfigError, ValueError) as exc:
            raise RunSpecError(f"run '{spec.name}': {exc}") from None


def check_model_server(spec: RunSpec, environ: dict[str, str]) -> None:
    """When ``spec``'s gateway uses a model server, that it answers (before any process
    of the run starts)."""
    from hsgnav.runtime.config import load_config
    from services.vlm_gateway.service import GatewayConfig

    if "vlm_gateway" not in spec.services:
        return
    config = load_config(GatewayConfig, "vlm_gateway", environ={**environ, **spec.env()})
    if "openai" in {config.backend, *config.routes.values()}:
        _check_model_server(spec.name, config.openai.base_url)


def _check_model_server(run: str, base_url: str, timeout_s: float = 3.0) -> None:
    """RunSpecError unless a connection to ``base_url`` opens (any answer, even 404, 401 or
    a slow one, means a server is there; issue 27: an unreachable one showed only in
    report.md)."""
    import httpx

    try:
        httpx.get(base_url.rstrip("/") + "/models", timeout=timeout_s)
    except (httpx.ReadTimeout, httpx.WriteTimeout, httpx.PoolTimeout):
        return                       # connected: a slow server is still a server
    except httpx.HTTPError as exc:   # ConnectError, ConnectTimeout, ...
        raise RunSpecError(f"run '{run}': the model server at {base_url} does not answer "
                           f"({type(exc).__name__}); start it, or use the offline backend"
                           ) from None
