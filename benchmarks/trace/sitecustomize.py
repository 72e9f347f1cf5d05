"""Per-step decision traces of the planner's follower, from outside the code that runs.

    PLANNER_TRACE_DIR=runs/trace PYTHONPATH=$PWD:$PWD/benchmarks/trace \\
        hsgnav eval ... --episode-id EPISODE --run fbe --workers 1 --out runs/x

With ``PLANNER_TRACE_DIR`` set to a folder (not an ``HSGNAV_`` name: the
services refuse unknown ones), every process that imports
``services.planner.follower`` (the planner's) appends one JSON line per decision to
``FOLDER/decisions-<pid>.jsonl``: the episode, step, pose, decision, the frontier pursued,
how many frontiers are candidates, looked at and unreachable, and the stall watchdog's
state; and, at steps where some instance's stable label is the target strongly enough
(the follower's rule), each such instance with its label scores and, for an agent with a
target rule (apexnav's fusion), its fused values, its views and whether the rule accepts
it. Python imports this file at start-up because it is on ``PYTHONPATH`` under the name
``sitecustomize``. Nothing under ``services/`` or ``hsgnav/`` changes, so a run traced
this way runs the same code as the runs it explains (``benchmarks/stand_in.py``). Without
the variable, it does nothing.
"""

from __future__ import annotations

import json
import os

FOLDER = os.environ.get("PLANNER_TRACE_DIR")


def _install(folder: str) -> None:
    from services.planner.follower import FrontierFollower

    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"decisions-{os.getpid()}.jsonl")
    act = FrontierFollower.act

    def traced(self, state):
        decision = act(self, state)
        m = self.m
        pose = state.pose
        line = {"episode": state.episode_uid, "step": state.step,
                "pose": [round(pose.x, 3), round(pose.y, 3), round(pose.yaw_rad, 3)],
                "action": decision.action, "reason": decision.reason,
                "frontier": m.frontier_id, "frontiers": len(state.frontiers),
                "looked_at": len(m.looked_at), "unreachable": len(m.unreachable),
                "plan": len(m.plan), "anchor_steps": getattr(m, "anchor_steps", None),
                "dead_spots": len(getattr(m, "dead_spots", ())),
                "collided": state.collided}
        stable = [o for o in state.objects.values()
                  if o.label == self.target
                  and o.label_scores.get(o.label, 0.0) >= self.s.min_target_score
                  and o.label_confidence >= self.s.min_target_confidence]
        if stable:
            rule = self.target_rule
            accepted = {o.id for o in (rule.targets(state, stable) if rule else stable)}
            fused = getattr(rule, "_fused", {})
            line["targets"] = [
                {"id": o.id, "scores": {k: round(v, 3) for k, v in o.label_scores.items()},
                 "accepted": o.id in accepted,
                 **({"fused": {k: round(v, 3) for k, v in fused[o.id][0].items()},
                     "views": fused[o.id][2]} if o.id in fused else {})}
                for o in stable]
        with open(path, "a", encoding="utf-8") as out:
            out.write(json.dumps(line) + "\n")
        return decision

    FrontierFollower.act = traced


if FOLDER:
    try:
        _install(FOLDER)
    except ImportError:   # a process of another project, or services not on the path:
        FOLDER = None     # no trace
