"""The ``openai`` backend's TextInstanceNav prompts and answer checks (issue 25); pure.

- ``parse_goal``: the instance text (and the caller's category, to keep) in one user
  message asking for JSON of :data:`GOAL_SHAPE`, with a JSON schema for ``response_format``
  (every key required, ``""`` for an attribute the text does not state, so that strict
  structured output works on every server). The answer is checked by :func:`check_goal`:
  an object with a string ``category``; ``attributes`` an object whose keys are among
  ``GOAL_ATTRIBUTES`` with string values; ``relations`` a list of ``{"kind", "category"}``
  with ``kind`` in ``GOAL_RELATIONS`` and a category for every kind but ``beside_door``;
  ``room`` a string. Absent ``attributes`` / ``relations`` / ``room`` are empty (a server
  without structured output may leave them out); anything else is an :class:`AnswerError`
  (one repair turn, then ``invalid_answer``). Values are then read through the gateway's
  vocabulary where it knows them: categories as the knowledge's objects ("couch" →
  ``sofa``), colours ("grey" → ``gray``), sizes / materials / shapes ("wooden" → ``wood``),
  the room as a room type ("study" → ``office``); words it does not know are kept,
  lower-cased. The request's category, when given, is the goal's.
- ``verify``: :func:`observed_lines`, the goal's clauses and what the agent observed (the
  candidate's label, colour, extent and base, its mapped neighbours with distances, its
  room's description, the viewpoint) as text beside the image.
"""

from __future__ import annotations

import math
from typing import Any

from hsgnav.contracts.messages import (
    GOAL_ATTRIBUTES,
    GOAL_RELATIONS,
    Goal,
    GoalRelation,
    ObjectBrief,
    ParseGoalRequest,
    VerifyRequest,
)
from services.vlm_gateway.goal_words import GoalWords
from services.vlm_gateway.knowledge import tokens

GOAL_SCHEMA_NAME = "instance_goal"
GOAL_SHAPE = ('{"category": "<object category>", "attributes": {"color": "", "size": "", '
              '"material": "", "shape": ""}, "relations": [{"kind": "<' + "|".join(GOAL_RELATIONS)
              + '>", "category": "<other object>"}], "room": "<room type or empty>"}')

GOAL_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "category": {"type": "string"},
        "attributes": {"type": "object",
                       "properties": {key: {"type": "string"} for key in GOAL_ATTRIBUTES},
                       "required": list(GOAL_ATTRIBUTES), "additionalProperties": False},
        "relations": {"type": "array", "items": {
            "type": "object",
            "properties": {"kind": {"type": "string", "enum": list(GOAL_RELATIONS)},
                           "category": {"type": "string"}},
            "required": ["kind", "category"], "additionalProperties": False}},
        "room": {"type": "string"},
    },
    "required": ["category", "attributes", "relations", "room"],
    "additionalProperties": False}


class GoalAnswerError(ValueError):
    """A goal answer that failed validation; the message says what was wrong."""


def goal_user_text(request: ParseGoalRequest) -> str:
    lines = [f"Instance text: {request.text}"]
    if request.category.strip():
        lines.append(f"Known category (keep it): {request.category.strip()}")
    lines += [
        "A robot must find the one object this text describes in a house. Parse the text: "
        "the object's category (a short noun in snake_case, e.g. armchair, tv_monitor, "
        "coffee_table); its attributes as stated (color, size such as small or tall, "
        "material such as wood or metal, shape such as round; \"\" when not stated); its "
        "relations to other objects, each a kind among " + ", ".join(GOAL_RELATIONS)
        + " and the other object's category (beside_door: category \"\"); and the room "
        "it is said to be in (\"\" when none). Leave out what the text does not say.",
        "Answer with JSON only, in exactly this shape:", GOAL_SHAPE]
    return "\n".join(lines)


def _word(value: str) -> str:
    return " ".join(value.lower().split())


def check_goal(answer: Any, request: ParseGoalRequest, words: GoalWords) -> Goal:
    """The answer as a :class:`Goal` (module docstring); :class:`GoalAnswerError` if not."""
    if not isinstance(answer, dict):
        raise GoalAnswerError('expected an object {"category", "attributes", "relations", '
                              '"room"}')
    problems: list[str] = []
    kn = words.knowledge
    category = answer.get("category")
    if not isinstance(category, str) or not (category.strip() or request.category.strip()):
        problems.append("category must be a non-empty string")
        category = ""
    attributes: dict[str, str] = {}
    raw_attributes = answer.get("attributes", {})
    if not isinstance(raw_attributes, dict):
        problems.append("attributes must be an object")
        raw_attributes = {}
    for key, value in raw_attributes.items():
        if key not in GOAL_ATTRIBUTES:
            problems.append(f"unknown attribute '{key}' (known: {', '.join(GOAL_ATTRIBUTES)})")
        elif not isinstance(value, str):
            problems.append(f"attribute {key} must be a string")
        elif value.strip():
            attributes[key] = words.canonical(key, value) or _word(value)
    relations: list[GoalRelation] = []
    raw_relations = answer.get("relations", [])
    if not isinstance(raw_relations, list):
        problems.append("relations must be a list")
        raw_relations = []
    for i, rel in enumerate(raw_relations):
        kind = rel.get("kind") if isinstance(rel, dict) else None
        other = rel.get("category", "") if isinstance(rel, dict) else None
        if kind not in GOAL_RELATIONS:
            problems.append(f"relations[{i}].kind must be one of {', '.join(GOAL_RELATIONS)}")
        elif not isinstance(other, str) or (kind != "beside_door" and not other.strip()):
            problems.append(f"relations[{i}].category must name the other object")
        else:
            name = "" if kind == "beside_door" else (kn.canonical_object(other)
                                                     or "_".join(tokens(other)))
            relations.append(GoalRelation(kind=kind, category=name))
    room = answer.get("room", "")
    if not isinstance(room, str):
        problems.append("room must be a string")
        room = ""
    if problems:
        raise GoalAnswerError("; ".join(problems[:5]))
    if request.category.strip():
        category = request.category.strip()
    else:
        category = kn.canonical_object(category) or "_".join(tokens(category))
    room_type = next(iter(kn.parse(room).rooms), None) if room.strip() else None
    unique = list({(r.kind, r.category): r for r in relations}.values())
    return Goal(category=category, attributes=attributes, relations=unique,
                room=room_type or _word(room), text=request.text)


# --- verify --------------------------------------------------------------------------------


def goal_clauses(goal: Goal) -> str:
    """``"category armchair; color blue; size small; near bookshelf; room office"``."""
    parts = [f"category {goal.category}"]
    parts += [f"{key} {value}" for key, value in goal.attributes.items()]
    parts += ["beside a door" if r.kind == "beside_door"
              else f"{r.kind.replace('_', ' ')} {r.category}" for r in goal.relations]
    if goal.room:
        parts.append(f"room {goal.room}")
    return "; ".join(parts)


def _brief(obj: ObjectBrief) -> str:
    parts = [f"{obj.color_name} {obj.label}".strip()]
    if obj.size_xyz_m is not None:
        sx, sy, sz = obj.size_xyz_m
        parts.append(f"{sx:.2f} x {sy:.2f} x {sz:.2f} m")
    if obj.base_z_m is not None:
        parts.append(f"base {obj.base_z_m:.2f} m above the floor")
    if obj.centroid_xy_m is not None:
        parts.append(f"at ({obj.centroid_xy_m[0]:.2f}, {obj.centroid_xy_m[1]:.2f}) m")
    return ", ".join(parts)


def observed_lines(request: VerifyRequest) -> list[str]:
    """The parsed goal and the agent's observations as prompt lines (none without them)."""
    lines: list[str] = []
    if request.goal is not None:
        lines.append(f"Parsed target: {goal_clauses(request.goal)}")
    cand = request.candidate
    if cand is not None:
        lines.append(f"Observed candidate: {_brief(cand)}")
    if request.neighbours:
        def entry(n: ObjectBrief) -> str:
            if cand is not None and cand.centroid_xy_m and n.centroid_xy_m:
                return f"{_brief(n)} ({math.dist(cand.centroid_xy_m, n.centroid_xy_m):.1f} m away)"
            return _brief(n)
        lines.append("Mapped objects around it: " + "; ".join(entry(n) for n in
                                                              request.neighbours))
    if request.room.strip():
        lines.append(f"Its room, as the robot described it: {request.room.strip()}")
    if request.viewpoint_xy_m is not None:
        x, y = request.viewpoint_xy_m
        lines.append(f"The robot sees it from ({x:.2f}, {y:.2f}) m; judge left and right as "
                     "seen from there (x, y in metres, z up).")
    if lines:
        lines.append("Check each clause against the image and these observations; a clause "
                     "that neither can show neither confirms nor rejects.")
    return lines
