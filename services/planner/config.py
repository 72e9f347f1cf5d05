"""The planner service's configuration: its own keys, and each core's settings as a group.

``HSGNAV_PLANNER__<KEY>`` for the service's keys, ``HSGNAV_PLANNER__<GROUP>__<KEY>`` for a
group's (``HSGNAV_PLANNER__HSG__HORIZON=0``). Every default is declared once, in the
group's settings type beside the code that reads it, and validated there.
"""

from __future__ import annotations

import msgspec

from hsgnav.runtime.config import COMMON_KEYS, ServiceConfig
from services.planner.apexnav import ApexSettings
from services.planner.follower import FollowerSettings
from services.planner.graph_choice import GraphChoiceSettings
from services.planner.greedy_agent import GreedySettings
from services.planner.hsg_agent import HsgSettings
from services.planner.instance import InstanceSettings
from services.planner.oracle import OracleSettings
from services.planner.registry import agent_spec
from services.planner.vlfm import VlfmSettings


class PlannerConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """Keys of the planner service (module docstring)."""

    agent: str = "oracle"              # a name of services/planner/registry.py
    rpc_timeout_s: float = 10.0
    graph_every: int = 10              # the hsg service's update_every
    # the graph agents' wait for a due step's graph (service.py); hsg may hold that graph
    # for its own answers due at the step, each up to hsg.gateway_deadline_s (20 s): a
    # shorter wait goes on without the graph, and lockstep then depends on the machine's
    # speed (session 25: 807 late graphs at a 5 s model, a hang changed episodes)
    graph_wait_s: float = 30.0
    prior_wait_s: float = 5.0
    frame_score_wait_s: float = 5.0    # vlfm: the gateway's score of each frame
    seed: int = 0
    follower: FollowerSettings = msgspec.field(default_factory=FollowerSettings)
    graph: GraphChoiceSettings = msgspec.field(default_factory=GraphChoiceSettings)
    hsg: HsgSettings = msgspec.field(default_factory=HsgSettings)
    greedy: GreedySettings = msgspec.field(default_factory=GreedySettings)
    oracle: OracleSettings = msgspec.field(default_factory=OracleSettings)
    vlfm: VlfmSettings = msgspec.field(default_factory=VlfmSettings)
    apexnav: ApexSettings = msgspec.field(default_factory=ApexSettings)
    instance: InstanceSettings = msgspec.field(default_factory=InstanceSettings)

    def __post_init__(self) -> None:
        agent_spec(self.agent)         # raises naming the known agents
        if self.graph_every < 1:
            raise ValueError(f"graph_every: must be >= 1, got {self.graph_every}")


GROUPS = ("follower", "graph", "hsg", "greedy", "oracle", "vlfm", "apexnav", "instance")
SKIP = (*GROUPS, *COMMON_KEYS, "agent")   # not a run's to set
# Keys renamed when the settings became groups (session 16), as the commands in
# docs/journal/ and the archived runs write them.
RENAMED = {"greedy_order": "greedy.order"}


def resolve_key(agent: str, key: str) -> str:
    """A run's planner key as a path in :class:`PlannerConfig`: a service key or
    ``GROUP.KEY`` as given; a bare group key is looked up in the groups the agent reads
    (``horizon`` → ``hsg.horizon`` for hsg). ValueError naming the candidates otherwise."""
    key = RENAMED.get(key, key)
    head = key.split(".")[0]
    groups = agent_spec(agent).settings
    if head in GROUPS and head not in groups:   # a key the agent would never read
        raise ValueError(f"planner key '{key}': agent '{agent}' does not read the "
                         f"{head} settings (it reads {', '.join(groups) or 'no group'})")
    if head in PlannerConfig.__struct_fields__:
        return key
    found = [g for g in groups if head in getattr(PlannerConfig(agent=agent), g)
             .__struct_fields__]
    if len(found) == 1:
        return f"{found[0]}.{key}"
    keys = sorted({f for g in groups
                   for f in getattr(PlannerConfig(agent=agent), g).__struct_fields__})
    raise ValueError(f"planner key '{key}': agent '{agent}' has no such key (its keys: "
                     f"{', '.join(k for k in PlannerConfig.__struct_fields__ if k not in SKIP)}"
                     f"; and in {', '.join(groups) or 'no group'}: {', '.join(keys)})")
