"""The planner service's side of TextInstanceNav (issue 25): the gateway's parse of the
instance text, and its verdicts before a stop.

At an episode's first step, a TextNav episode's text goes to ``parse_goal``; the goal lands
at t + ``answer_latency_steps`` like every answer (:class:`~hsgnav.runtime.arrivals.Arrivals`)
and replaces the bare-category goal the agent starts with. After a decision, each instance
the agent holds for (:meth:`InstanceGoal.take_asked`) goes to ``verify`` with what the
agent observed: the candidate (label, colour, extent), the mapped instances within
``neighbour_radius_m`` of it, the description of the region it is in (graph agents), the
agent's position, and the keyframe that last showed it (the mapper's, for a vision model).
A verdict lands the same way. A failed request (timeout, gateway down) falls back to the
agent's own reading of the map (:meth:`InstanceGoal.fallback_verdict`, counted), so a
broken gateway costs accuracy, never the episode.
"""

from __future__ import annotations

import logging

from hsgnav.contracts.messages import Goal, KeyframeRequest
from hsgnav.contracts.registry import channel
from hsgnav.gateway_client import GatewayClient
from hsgnav.runtime.arrivals import Arrivals
from hsgnav.runtime.node import Node, RpcError
from services.planner.graph_view import GraphView
from services.planner.instance import InstanceGoal, brief
from services.planner.map_state import MapState

log = logging.getLogger(__name__)
KEYFRAME_TIMEOUT_S = 5.0


class TextGoal:
    """Asks for and lands the parse and the verdicts of one planner's episodes."""

    def __init__(self, node: Node, gateway: GatewayClient | None, latency_steps: int,
                 realtime: bool, on_wait) -> None:
        self.node, self.gateway = node, gateway
        self._answers: Arrivals = Arrivals(latency_steps, on_wait=on_wait,
                                           as_they_come=realtime)

    def clear(self) -> None:
        self._answers.clear()

    def start(self, step: int, goal: InstanceGoal, category: str) -> None:
        """A new episode: ask for the parse of its text (TextNav only)."""
        self._answers.clear()
        if not goal.active or self.gateway is None:
            return
        self._answers.ask(step, ("parse", None, frozenset()), self.gateway.parse_goal(
            goal.goal.text, category, deadline_s=goal.s.parse_wait_s))

    def ask(self, step: int, goal: InstanceGoal, state: MapState,
            graph: GraphView | None) -> bool:
        """Send the verifications the agent asked for at this step; True if any."""
        asked = goal.take_asked()
        for obj_id in asked:
            obj = state.objects.get(obj_id)
            if obj is None:
                continue
            if self.gateway is None:
                self._fall_back(goal, obj_id, state, "no gateway")
                continue
            around = goal.around(obj, list(state.objects.values()))
            self._answers.ask(step, ("verify", obj_id, around),
                              self._verify(goal, obj_id, state, graph))
        return bool(asked)

    async def land(self, step: int, goal: InstanceGoal, state: MapState) -> None:
        """Fold in the parse and the verdicts due at ``step``."""
        for landed in await self._answers.land(step):
            kind, obj_id, around = landed.key
            try:
                reply = landed.result()
            except RpcError as exc:
                self.node.count(f"planner.{kind}_errors.{exc.code.value}")
                if kind == "verify":
                    self._fall_back(goal, obj_id, state, str(exc))
                continue
            if kind == "parse":
                self._set_goal(goal, reply.goal)
            else:
                goal.set_verdict(obj_id, reply.match, around)
                log.info("episode %s: instance %d %s by the gateway (%s)", state.episode_uid,
                         obj_id, "accepted" if reply.match else "rejected", reply.reason)

    # ---------------------------------------------------------------------------------------
    def _set_goal(self, goal: InstanceGoal, parsed: Goal) -> None:
        """The parse replaces the bare-category goal; the episode's category stays the
        target (the label rule), whatever the parse made of the text."""
        if not goal.active:
            return
        goal.goal = Goal(category=goal.goal.category, attributes=dict(parsed.attributes),
                         relations=list(parsed.relations), room=parsed.room,
                         text=goal.goal.text)

    def _fall_back(self, goal: InstanceGoal, obj_id: int, state: MapState, why: str) -> None:
        obj = state.objects.get(obj_id)
        if obj is None:
            return
        others = [o for o in state.objects.values() if o.id != obj_id]
        accepted = goal.fallback_verdict(obj, others)
        log.info("episode %s: instance %d %s by the map alone (verify failed: %s)",
                 state.episode_uid, obj_id, "accepted" if accepted else "rejected", why)

    async def _verify(self, goal: InstanceGoal, obj_id: int, state: MapState,
                      graph: GraphView | None):
        obj = state.objects[obj_id]
        xy = obj.centroid_xyz_m[:2]
        around = goal.around(obj, list(state.objects.values()))
        neighbours = [brief(state.objects[i]) for i in sorted(around)]
        room = ""
        if graph is not None:
            region = graph.region_of(graph.zone_at(xy))
            node = graph.nodes.get(region) if region else None
            room = node.description if node is not None else ""
        image = await self._keyframe(state, obj.keyframe_ids)
        return await self.gateway.verify(
            goal.goal.text, f"a {obj.color_name} {obj.label}".replace("  ", " "),
            image_jpeg=image, goal=goal.goal, candidate=brief(obj), neighbours=neighbours,
            room=room, viewpoint_xy_m=(state.pose.x, state.pose.y),
            deadline_s=goal.s.verify_wait_s)

    async def _keyframe(self, state: MapState, keyframe_ids: list[int]) -> bytes:
        """The latest keyframe that showed the instance; b"" if none or the mapper cannot
        give it (counted)."""
        if not keyframe_ids:
            return b""
        try:
            keyframe = await self.node.request(channel("mapper.keyframe"), KeyframeRequest(
                episode_uid=state.episode_uid, keyframe_id=max(keyframe_ids)),
                KEYFRAME_TIMEOUT_S)
        except RpcError as exc:
            self.node.count(f"planner.keyframe_errors.{exc.code.value}")
            return b""
        return keyframe.rgb_jpeg
