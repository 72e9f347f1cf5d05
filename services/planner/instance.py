"""TextInstanceNav (issue 25): which mapped instance the text means, and the check before
the stop.

An episode with an ``instance_text`` has a :class:`~hsgnav.contracts.messages.Goal` (the
gateway's parse of the text; until it lands, or if it fails, the bare category). Of the
instances the follower's label rule accepts, :class:`InstanceGoal` keeps one at a time,
the best by :func:`match`, never one the gateway has rejected (while nothing new is mapped
around it: a verdict on a candidate whose related object had not been seen yet is asked
again once more of its surroundings is mapped, unless its map record contradicts the goal,
e.g. its colour), and, with ``verify`` on, never one whose mapped colour is a hue away from
the goal's (:func:`hue_contradicts`): the check would reject it for what the map already
shows, after an approach (such a candidate comes back when its colour vote turns; counted
once an instance as ``passed_over``); the follower approaches it,
and at the stop it asks :meth:`InstanceGoal.may_stop`: with ``verify`` on, only an instance
the gateway's ``verify`` accepted may be stopped at (the paper's VLM check), and until the
verdict lands the follower holds where it is (``Decision(..., "verify")``). ``verify`` off
is the ``no-verify`` setting: the best-matching candidate is stopped at as it is.

:func:`match` is the planner's own ranking from what the mapper measured, with no gateway:

    m(o) = (n_sat(o) - 2 · n_contra(o), -id)      (sorted, largest first)

over the goal's clauses that an instance's map record can show: its colour (the mapper's
colour name equals the goal's, up to the spellings in :data:`SAME_COLOUR`: satisfied;
another name: contradicted) and each ``near`` relation (a mapped instance of that category
within ``near_m`` of its centroid: satisfied; none mapped: unknown, since it may not have
been seen yet). Size, material, shape, on/under, left/right, the door and the room are left
to the verification, which sees more.

Passing a candidate over costs the check its look, so it takes a stronger contradiction
than the ranking: two chromatic names at least two steps apart on the hue circle
:data:`HUE_CIRCLE` (brown as a dark orange). Shading moves a colour along lightness (a white
bed in shadow is mapped grey, a dark purple black), not around the circle, so lightness
names (white, grey, black, beige), hue neighbours and names off the circle are left to the
verification.

Nothing here reads the generator's attribute records or the sim's ground truth: the text,
the mapper's instances and the gateway's answers are all it has.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import msgspec

from hsgnav.contracts.messages import Goal, ObjectBrief, ObjectInstance

log = logging.getLogger(__name__)
SAME_COLOUR = {"gray": "grey"}     # spellings of one colour name
SHADES = ("light", "pale", "dark", "deep")   # said before a colour; the mapper names none
HUE_CIRCLE = ("red", "orange", "yellow", "green", "teal", "blue", "purple", "pink")  # cyclic
HUE_OF = {"brown": "orange"}       # a dark orange


class InstanceSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``planner.instance.*``: TextInstanceNav's goal and check."""

    verify: bool = True              # ask the gateway's verify before stopping (paper)
    # with verify: a candidate whose mapped colour is a hue away is not approached
    pass_over_contradicted: bool = True
    near_m: float = 1.5              # a "near" relation: centroids this close
    neighbour_radius_m: float = 2.5  # the candidate's neighbours sent to verify
    parse_wait_s: float = 5.0        # deadline of parse_goal
    verify_wait_s: float = 10.0      # deadline of verify

    def __post_init__(self) -> None:
        for name in ("near_m", "neighbour_radius_m", "parse_wait_s", "verify_wait_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")


def _colour(name: str) -> str:
    """The colour a name says, without its shade ("light green" is green)."""
    words = [w for w in name.strip().lower().split() if w not in SHADES]
    name = " ".join(words)
    return SAME_COLOUR.get(name, name)


def hue_contradicts(goal_colour: str, mapped: str) -> bool:
    """Whether a mapped colour name is a hue away from the goal's: both on
    :data:`HUE_CIRCLE` (after :data:`HUE_OF`), two or more steps apart (module docstring)."""
    a, b = (HUE_OF.get(_colour(c), _colour(c)) for c in (goal_colour, mapped))
    if a not in HUE_CIRCLE or b not in HUE_CIRCLE:
        return False
    steps = abs(HUE_CIRCLE.index(a) - HUE_CIRCLE.index(b))
    return min(steps, len(HUE_CIRCLE) - steps) >= 2


def match(goal: Goal, obj: ObjectInstance, others: list[ObjectInstance],
          near_m: float) -> tuple[int, int]:
    """(satisfied, contradicted) clauses of ``goal`` that ``obj``'s map record shows
    (module docstring); ``others``: the other mapped instances."""
    sat = contra = 0
    colour = goal.attributes.get("color", "")
    if colour and obj.color_name:
        if _colour(colour) == _colour(obj.color_name):
            sat += 1
        else:
            contra += 1
    x, y = obj.centroid_xyz_m[:2]
    for relation in goal.relations:
        if relation.kind != "near":
            continue
        if any(o.label == relation.category
               and math.dist((x, y), o.centroid_xyz_m[:2]) <= near_m for o in others):
            sat += 1
    return sat, contra


def brief(obj: ObjectInstance) -> ObjectBrief:
    """An instance as the gateway's ``verify`` is told of it: label, colour (name and
    measured RGB), centroid, extent and base height (from its bounding box)."""
    lo, hi = obj.bbox_min_xyz_m, obj.bbox_max_xyz_m
    return ObjectBrief(label=obj.label, color_name=obj.color_name,
                       confidence=obj.label_confidence,
                       centroid_xy_m=(obj.centroid_xyz_m[0], obj.centroid_xyz_m[1]),
                       size_xyz_m=(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]),
                       base_z_m=lo[2],
                       color_rgb=tuple(float(c) for c in obj.color_rgb))


@dataclass
class InstanceGoal:
    """A :class:`~services.planner.agent.TargetRule` for TextInstanceNav (module
    docstring); inactive (every candidate passes, stops are free) for ObjectNav."""

    s: InstanceSettings = field(default_factory=InstanceSettings)

    def __post_init__(self) -> None:
        self.reset_goal(None)

    def reset_goal(self, goal: Goal | None) -> None:
        self.goal = goal                       # None: not a TextNav episode
        self.verdicts: dict[int, bool] = {}    # instance id -> the gateway's verdict
        # instance id -> the mapped instances around it when it was judged
        self.judged_with: dict[int, frozenset[int]] = {}
        self.asked: list[int] = []             # verifications to ask for (the service)
        self.passed_over: set[int] = set()     # ever passed over for a hue (counted once)
        self.counts = {"verified": 0, "rejected": 0, "reopened": 0, "verify_failed": 0,
                       "holds": 0, "passed_over": 0}

    # --- the TargetRule protocol -------------------------------------------------------
    def reset(self, task) -> None:
        text = getattr(task, "instance_text", None)
        self.reset_goal(Goal(category=task.target, text=text) if text else None)

    def observe(self, state) -> None:
        """Nothing to keep between steps: the map's instances are read in :meth:`targets`."""

    def targets(self, state, candidates: list[ObjectInstance]) -> list[ObjectInstance]:
        """The one candidate to go for: the best by :func:`match` of those not rejected
        (nor, with ``verify``, a hue away from the goal's colour)."""
        if self.goal is None or not candidates:
            return candidates
        others = list(state.objects.values())
        for o in candidates:
            if self.verdicts.get(o.id) is False and \
                    not self.around(o, others) <= self.judged_with.get(o.id, frozenset()) \
                    and match(self.goal, o, others, self.s.near_m)[1] == 0:
                del self.verdicts[o.id]        # more is mapped around it: judge it again
                self.counts["reopened"] += 1
        open_ = [o for o in candidates if self.verdicts.get(o.id) is not False]
        colour = self.goal.attributes.get("color", "")
        if colour and self.s.verify and self.s.pass_over_contradicted:
            away = {o.id for o in open_ if o.color_name and hue_contradicts(colour, o.color_name)}
            for o in open_:
                if o.id in away and o.id not in self.passed_over:
                    self.passed_over.add(o.id)
                    self.counts["passed_over"] += 1
                    log.info("episode %s: instance %d passed over: mapped %s, the goal says %s "
                             "(%d observations)", state.episode_uid, o.id,
                             o.color_name, colour, o.n_observations)
            open_ = [o for o in open_ if o.id not in away]
        if not open_:
            return []

        def rank(o: ObjectInstance) -> tuple[int, int]:
            sat, contra = match(self.goal, o, [p for p in others if p.id != o.id],
                                self.s.near_m)
            return sat - 2 * contra, -o.id

        return [max(open_, key=rank)]

    # --- the check before the stop -------------------------------------------------------
    @property
    def active(self) -> bool:
        return self.goal is not None

    def may_stop(self, obj: ObjectInstance) -> bool:
        """Whether the follower may stop at ``obj``: always for ObjectNav and without
        ``verify``; else once the gateway accepted it. Not yet asked: it is asked for
        (:attr:`asked`, the service's to send) and the follower holds."""
        if self.goal is None or not self.s.verify:
            return True
        verdict = self.verdicts.get(obj.id)
        if verdict is not None:
            return verdict
        if obj.id not in self.asked:
            self.asked.append(obj.id)
        self.counts["holds"] += 1
        return False

    def take_asked(self) -> list[int]:
        """The instances to verify, once each (the service sends them)."""
        out, self.asked = self.asked, []
        return out

    def around(self, obj: ObjectInstance, others: list[ObjectInstance]) -> frozenset[int]:
        """The ids of the mapped instances within ``neighbour_radius_m`` of ``obj``."""
        xy = obj.centroid_xyz_m[:2]
        return frozenset(o.id for o in others if o.id != obj.id and
                         math.dist(xy, o.centroid_xyz_m[:2]) <= self.s.neighbour_radius_m)

    def set_verdict(self, obj_id: int, accepted: bool,
                    judged_with: frozenset[int] = frozenset()) -> None:
        """The gateway's verdict on ``obj_id``, judged with ``judged_with`` around it."""
        self.verdicts[obj_id] = accepted
        self.judged_with[obj_id] = judged_with
        self.counts["verified" if accepted else "rejected"] += 1

    def fallback_verdict(self, obj: ObjectInstance, others: list[ObjectInstance]) -> bool:
        """The verdict when the gateway fails (counted): accepted unless the map record
        contradicts the goal."""
        self.counts["verify_failed"] += 1
        _, contra = match(self.goal, obj, others, self.s.near_m)
        accepted = contra == 0
        self.verdicts[obj.id] = accepted
        self.judged_with[obj.id] = self.around(obj, others)
        return accepted

    def summary(self) -> dict[str, int]:
        return {k: v for k, v in self.counts.items() if v}
