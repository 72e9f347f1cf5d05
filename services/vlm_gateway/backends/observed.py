"""``verify`` offline from what the agent observed (TextInstanceNav, issue 25).

With a parsed ``goal`` and the ``candidate`` in the request, the offline backend checks the
goal clause by clause against the candidate's map record, its mapped ``neighbours``, the
description of its ``room`` and the agent's ``viewpoint_xy_m``; no image is used.

**Category.** The candidate's label must name the goal's category (through the knowledge:
"couch" is a sofa) or a kind of it (an armchair for "chair"); anything else is no match,
confidence :data:`WRONG_CATEGORY_CONFIDENCE`. The prior odds of a match are then
o₀ = p₀ / (1 − p₀), with p₀ = :data:`BASE_SAME` (the category itself) or :data:`BASE_KIND`.

**Clauses.** Each attribute, relation and the room give one outcome with a factor L:

| outcome | L | when |
|---|---|---|
| confirmed | 3 | observed as stated |
| suggested | 2 | consistent, but weakly (a box's shape; a room guessed from its objects) |
| neutral | 1 | unobservable offline: not measured, no typical size, material, a doorway |
| missing | 0.5 | the related object is not among the mapped neighbours (it may be undetected) |
| absent | 0.15 | missing, the agent within 2 m of the candidate (it would be in view) |
| elsewhere | 0.35 | mapped, but not in the relation (too far, on the other side) |
| other room | 0.3 | the room description names other room types only |
| unlikely room | 0.6 | the description's objects make the goal's room unlikely (posterior ≤ 0.05) |
| contradicted | — | an observation against the clause: no match, confidence 0.85 |

p = o₀ · Π L / (1 + o₀ · Π L), clipped to [0.02, 0.98]; match iff p ≥ 0.5, and the
confidence is that of the verdict (p for a match, 1 − p for none). So one missing relation
with nothing confirmed rejects (p = 0.48), and a confirmed clause outweighs it.

The rules (constants below):
- ``color``: the candidate's ``color_name`` (else the description's colour) against the
  goal's, both as knowledge colours ("grey" is gray): equal → confirmed; colours the
  knowledge lists as near (blue/teal) → neutral; another → contradicted.
- ``size``: the measured extent (long side, short side, height of ``size_xyz_m``) over the
  category's typical one (:mod:`..goal_words`); the scale r is the geometric mean of the
  ratios, leaving out dimensions typically under :data:`THIN_M` (a tv's depth is noise).
  small / short / narrow (r, height, long side): ≤ 0.85 confirmed, ≥ 1.25 contradicted;
  large / tall / long / wide (r, height, long side, long side): ≥ 1.15 confirmed, ≤ 0.7
  contradicted (partial views shrink boxes, so the bounds are not symmetric). No typical
  size or no measurement → neutral.
- ``material``: unobservable offline (no vision) → neutral, unless the description states
  one (same → confirmed, another → contradicted).
- ``shape``: the footprint's aspect a = long / short. round / square: a ≤ 1.15 suggested,
  a ≥ 1.6 contradicted; rectangular / oval: a ≥ 1.3 suggested, a ≤ 1.08 contradicted;
  others (L-shaped) neutral.
- ``near``: a neighbour of the category (or a kind of it) whose footprint is within
  :data:`NEAR_GAP_M` of the candidate's (axis-aligned boxes around the centroids), or whose
  centroid is within :data:`NEAR_CENTROID_M` when a size is missing → confirmed; mapped but
  farther → elsewhere; none → missing.
- ``on`` / ``under`` (need centroids, sizes and base heights): stacked means either
  centroid within the other's footprint grown by :data:`STACK_MARGIN_M`. on X: stacked with
  an X whose top is within :data:`ON_TOLERANCE_M` of the candidate's base → confirmed; the
  candidate's base at the floor (≤ :data:`FLOOR_Z_M`) while X is no flat object (a rug) →
  contradicted. under X: stacked with an X and its top at most 0.1 m above X's base (under
  a window), or inside the footprint of a floor-standing X and 0.1 m below its top (under a
  table) → confirmed; resting on a stacked X (base within the tolerance of its top or
  above) → contradicted. Otherwise elsewhere / missing as for near.
- ``left_of`` / ``right_of``: as seen from ``viewpoint_xy_m`` looking at the candidate
  (the agent's viewpoint stands in for the room's doorway, which the agent does not know),
  in the world frame (x, y, z up): with f the viewing direction and l = (−f_y, f_x) its
  left, s = (c − n) · l for each neighbour n of the category within :data:`SIDE_RANGE_M`.
  s ≥ :data:`SIDE_MIN_M` (s ≤ −SIDE_MIN_M for right_of) for one → confirmed; the other way
  for all → elsewhere (not a contradiction: the viewpoint is only a stand-in); else
  neutral; none in range → missing.
- ``beside_door``: checked as near a mapped door when one is mapped; otherwise neutral
  (doorways are not mapped objects offline).
- ``room``: the goal's room as a knowledge room type against the ``room`` description: it
  names it → confirmed; names only others → other room (the description is the agent's
  guess, not an observation, so no contradiction); names none: its objects' posterior
  ≥ 0.5 → suggested, ≤ 0.05 → unlikely room, else neutral. No description → neutral.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hsgnav.contracts.messages import GoalRelation, ObjectBrief, VerifyRequest
from services.vlm_gateway.backends.base import Verdict
from services.vlm_gateway.goal_parse import DOOR_OBJECTS
from services.vlm_gateway.goal_words import AttributeWord, GoalWords
from services.vlm_gateway.knowledge import Knowledge, tokens

BASE_SAME = 0.65
BASE_KIND = 0.6
WRONG_CATEGORY_CONFIDENCE = 0.9
REJECT_CONFIDENCE = 0.85
FACTORS = {"confirmed": 3.0, "suggested": 2.0, "neutral": 1.0, "missing": 0.5,
           "absent": 0.15, "elsewhere": 0.35, "other room": 0.3, "unlikely room": 0.6}
CLOSE_VIEW_M = 2.0              # a relation's object unmapped from this close: absent
# a shade against the measured lightness L*: (confirmed at or past, contradicted past)
SHADE_L = {"light": (60.0, 45.0), "dark": (40.0, 55.0)}
THIN_M = 0.15
SMALLER = (0.85, 1.25)          # (confirmed at or below, contradicted at or above)
LARGER = (1.15, 0.7)            # (confirmed at or above, contradicted at or below)
SIZE_RULES = {                  # size value -> (measure, direction)
    "small": ("scale", SMALLER), "short": ("height", SMALLER), "narrow": ("long", SMALLER),
    "large": ("scale", LARGER), "tall": ("height", LARGER), "long": ("long", LARGER),
    "wide": ("long", LARGER),
}
SQUARE_SHAPES = frozenset({"round", "square"})
OBLONG_SHAPES = frozenset({"rectangular", "oval"})
NEAR_GAP_M = 1.0
NEAR_CENTROID_M = 1.5
STACK_MARGIN_M = 0.15
ON_TOLERANCE_M = 0.2
UNDER_MARGIN_M = 0.1
FLOOR_Z_M = 0.05
SIDE_RANGE_M = 3.0
SIDE_MIN_M = 0.2
ROOM_SUGGESTED_MIN = 0.5
ROOM_UNLIKELY_MAX = 0.05


@dataclass(frozen=True)
class Clause:
    outcome: str              # a key of FACTORS, or "contradicted"
    note: str


def verify_observed(words: GoalWords, request: VerifyRequest) -> Verdict:
    """The verdict on ``request.candidate`` for ``request.goal`` (module docstring)."""
    kn = words.knowledge
    goal, cand = request.goal, request.candidate
    assert goal is not None and cand is not None
    want, seen = _object(kn, goal.category), _object(kn, cand.label)
    if seen == want:
        p0, head = BASE_SAME, f"{kn.display(seen)} is the goal's category"
    elif kn.is_kind_of(seen, want):
        p0, head = BASE_KIND, f"{kn.display(seen)} is a kind of {kn.display(want)}"
    else:
        return Verdict(False, WRONG_CATEGORY_CONFIDENCE,
                       f"the candidate is {kn.display(seen)}, not {kn.display(want)}")
    clauses = [_attribute(words, key, value, want, cand, request.description)
               for key, value in goal.attributes.items()]
    close = _close(cand, request.viewpoint_xy_m)
    clauses += [_absent_if_close(_relation(words, rel, cand, request), close)
                for rel in goal.relations]
    if goal.room:
        clauses.append(_room(kn, goal.room, request.room))
    against = [c for c in clauses if c.outcome == "contradicted"]
    if against:
        return Verdict(False, REJECT_CONFIDENCE, "; ".join([head, *(c.note for c in against)]))
    odds = p0 / (1.0 - p0) * math.prod(FACTORS[c.outcome] for c in clauses)
    p = min(0.98, max(0.02, odds / (1.0 + odds)))
    notes = [head, *(f"{c.note} ({c.outcome})" for c in clauses)]
    match = p >= 0.5
    return Verdict(match, round(p if match else 1.0 - p, 3), "; ".join(notes) + f" -> {p:.2f}")


def _close(cand: ObjectBrief, viewpoint: tuple[float, float] | None) -> bool:
    """Whether the agent looks at the candidate from within :data:`CLOSE_VIEW_M`."""
    return (viewpoint is not None and cand.centroid_xy_m is not None
            and math.dist(viewpoint, cand.centroid_xy_m) <= CLOSE_VIEW_M)


def _absent_if_close(clause: Clause, close: bool) -> Clause:
    """A related object not mapped while the agent stands at the candidate is ``absent``:
    it would be in view (dev set, session 19: "the dark green plant next to the lamp" was
    accepted at the first green plant, with no lamp near it)."""
    if close and clause.outcome == "missing":
        return Clause("absent", clause.note + f", seen from within {CLOSE_VIEW_M:g} m")
    return clause


def _object(kn: Knowledge, label: str) -> str:
    return kn.canonical_object(label) or "_".join(tokens(label))


def _is(kn: Knowledge, label: str, category: str) -> bool:
    name = _object(kn, label)
    return name == category or kn.is_kind_of(name, category)


# --- attributes --------------------------------------------------------------------------


def _attribute(words: GoalWords, key: str, value: str, category: str, cand: ObjectBrief,
               description: str) -> Clause:
    shade, _, base = value.strip().lower().partition(" ")
    if key == "color" and shade in SHADE_L and base:   # "light green": the shade stays
        canonical = words.canonical(key, base)
        if canonical is None:
            return Clause("neutral", f"{key} {value}: unknown word")
        return _color(words.knowledge, f"{shade} {canonical}", cand, description)
    canonical = words.canonical(key, value)
    if canonical is None:
        return Clause("neutral", f"{key} {value}: unknown word")
    if key == "color":
        return _color(words.knowledge, canonical, cand, description)
    if key == "size":
        return _size(words, canonical, category, cand)
    if key == "shape":
        return _shape(canonical, cand)
    stated = [a.value for a in _described(words, description) if a.attribute == "material"]
    if not stated:
        return Clause("neutral", f"material {canonical}: not observable offline")
    if stated[0] == canonical:
        return Clause("confirmed", f"material {canonical}: described so")
    return Clause("contradicted", f"material {canonical}: described as {stated[0]}")


def _described(words: GoalWords, description: str) -> list[AttributeWord]:
    raw = tokens(description)
    return [a for i in range(len(raw)) if (a := words.find(raw, i)) is not None]


def lightness(rgb: tuple[float, float, float]) -> float:
    """CIE L* (0 black .. 100 white) of an sRGB colour in [0, 1]."""
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4
           for c in (min(1.0, max(0.0, v)) for v in rgb)]
    y = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    return 116.0 * y ** (1.0 / 3.0) - 16.0 if y > 216 / 24389 else y * 24389 / 27


def _shade(shade: str, want: str, cand: ObjectBrief) -> Clause:
    """"light" / "dark" against the measured colour's lightness L* (:data:`SHADE_L`)."""
    if cand.color_rgb is None:
        return Clause("neutral", f"{shade} {want}: lightness not measured")
    lum = lightness(cand.color_rgb)
    confirm, contradict = SHADE_L[shade]
    if (lum >= confirm) if shade == "light" else (lum <= confirm):
        return Clause("confirmed", f"{shade} {want}: L* {lum:.0f}")
    if (lum < contradict) if shade == "light" else (lum > contradict):
        return Clause("contradicted", f"{shade} {want}: L* {lum:.0f}")
    return Clause("neutral", f"{shade} {want}: L* {lum:.0f}, in between")


def _color(kn: Knowledge, want: str, cand: ObjectBrief, description: str) -> Clause:
    shade, _, base = want.partition(" ")
    if shade in SHADE_L and base:
        hue = _color(kn, base, cand, description)
        if hue.outcome == "contradicted":
            return hue
        tone = _shade(shade, base, cand)
        if tone.outcome == "contradicted":
            return tone
        if hue.outcome == "confirmed" and tone.outcome == "confirmed":
            return Clause("confirmed", f"{hue.note}; {tone.note}")
        return Clause("neutral" if hue.outcome != "confirmed" else "suggested",
                      f"{hue.note}; {tone.note}")
    seen = kn.canonical_color(cand.color_name) if cand.color_name else None
    if seen is None:
        head = kn.parse(description).head
        seen = head.color if head is not None else None
    if seen is None:
        return Clause("neutral", f"color {want}: not measured")
    if seen == want:
        return Clause("confirmed", f"color {want}: seen {seen}")
    if kn.colors_near(want, seen):
        return Clause("neutral", f"color {want}: seen {seen}, a similar colour")
    return Clause("contradicted", f"color {want}: seen {seen}")


def _extent(cand: ObjectBrief) -> tuple[float, float, float] | None:
    if cand.size_xyz_m is None:
        return None
    sx, sy, sz = cand.size_xyz_m
    if min(sx, sy, sz) <= 0:
        return None
    return max(sx, sy), min(sx, sy), sz


def _size(words: GoalWords, value: str, category: str, cand: ObjectBrief) -> Clause:
    typical = words.typical_size(category)
    extent = _extent(cand)
    if value not in SIZE_RULES:
        return Clause("neutral", f"size {value}: not measurable")
    if typical is None:
        return Clause("neutral", f"size {value}: no typical size of "
                      f"{words.knowledge.display(category)}")
    if extent is None:
        return Clause("neutral", f"size {value}: not measured")
    measure, (first, second) = SIZE_RULES[value]
    ratios = [e / t for e, t in zip(extent, typical, strict=True)]
    if measure == "scale":
        kept = [r for r, t in zip(ratios, typical, strict=True) if t >= THIN_M]
        r = math.prod(kept) ** (1.0 / len(kept))
    else:
        index = 2 if measure == "height" else 0
        if typical[index] < THIN_M:
            return Clause("neutral", f"size {value}: {measure} not measurable")
        r = ratios[index]
    note = f"size {value}: {measure} {r:.2f} of typical"
    smaller = (first, second) == SMALLER
    if (r <= first) if smaller else (r >= first):
        return Clause("confirmed", note)
    if (r >= second) if smaller else (r <= second):
        return Clause("contradicted", note)
    return Clause("neutral", note)


def _shape(value: str, cand: ObjectBrief) -> Clause:
    extent = _extent(cand)
    if extent is None or value not in SQUARE_SHAPES | OBLONG_SHAPES:
        return Clause("neutral", f"shape {value}: not measurable")
    aspect = extent[0] / extent[1]
    note = f"shape {value}: footprint {aspect:.2f}:1"
    if value in SQUARE_SHAPES:
        return Clause("suggested" if aspect <= 1.15 else
                      "contradicted" if aspect >= 1.6 else "neutral", note)
    return Clause("suggested" if aspect >= 1.3 else
                  "contradicted" if aspect <= 1.08 else "neutral", note)


# --- relations ---------------------------------------------------------------------------


def _footprint(o: ObjectBrief) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) of the axis-aligned footprint; None without centroid or size."""
    if o.centroid_xy_m is None or o.size_xyz_m is None:
        return None
    (x, y), (sx, sy, _) = o.centroid_xy_m, o.size_xyz_m
    return x - sx / 2, y - sy / 2, x + sx / 2, y + sy / 2


def _near(a: ObjectBrief, b: ObjectBrief) -> tuple[bool, float] | None:
    """(near, distance): footprint gap when both have sizes, else centroid distance."""
    if a.centroid_xy_m is None or b.centroid_xy_m is None:
        return None
    fa, fb = _footprint(a), _footprint(b)
    if fa is None or fb is None:
        d = math.dist(a.centroid_xy_m, b.centroid_xy_m)
        return d <= NEAR_CENTROID_M, d
    dx = max(0.0, fa[0] - fb[2], fb[0] - fa[2])
    dy = max(0.0, fa[1] - fb[3], fb[1] - fa[3])
    d = math.hypot(dx, dy)
    return d <= NEAR_GAP_M, d


def _inside(xy: tuple[float, float], box: tuple[float, float, float, float],
            margin: float) -> bool:
    return (box[0] - margin <= xy[0] <= box[2] + margin
            and box[1] - margin <= xy[1] <= box[3] + margin)


def _relation(words: GoalWords, rel: GoalRelation, cand: ObjectBrief,
              request: VerifyRequest) -> Clause:
    kn = words.knowledge
    if rel.kind == "beside_door":
        doors = [n for n in request.neighbours if _object(kn, n.label) in DOOR_OBJECTS]
        near = [r for n in doors if (r := _near(cand, n)) is not None and r[0]]
        if near:
            return Clause("confirmed", f"beside a door ({near[0][1]:.1f} m)")
        return Clause("neutral", "beside the door: doorways are not mapped offline")
    category = _object(kn, rel.category)
    label = f"{rel.kind.replace('_', ' ')} {kn.display(category)}"
    matching = [n for n in request.neighbours if _is(kn, n.label, category)]
    if cand.centroid_xy_m is None:
        return Clause("neutral", f"{label}: candidate position not measured")
    if rel.kind == "near":
        dists = [r for n in matching if (r := _near(cand, n)) is not None]
        if any(near for near, _ in dists):
            return Clause("confirmed", f"{label}: {min(d for ok, d in dists if ok):.1f} m")
        if dists:
            return Clause("elsewhere", f"{label}: mapped {min(d for _, d in dists):.1f} m away")
        return Clause("missing", f"{label}: none among {len(request.neighbours)} mapped "
                      "neighbours")
    if rel.kind in ("on", "under"):
        return _vertical(words, rel.kind, category, label, cand, matching)
    return _side(rel.kind, label, cand, matching, request.viewpoint_xy_m)


def _vertical(words: GoalWords, kind: str, category: str, label: str, cand: ObjectBrief,
              matching: list[ObjectBrief]) -> Clause:
    box = _footprint(cand)
    if box is None or cand.base_z_m is None:
        return Clause("neutral", f"{label}: candidate extent not measured")
    base = cand.base_z_m
    top = base + cand.size_xyz_m[2]
    if kind == "on" and base <= FLOOR_Z_M and words.is_flat(category) is False:
        return Clause("contradicted", f"{label}: it stands on the floor")
    measured = [n for n in matching if _footprint(n) is not None and n.base_z_m is not None]
    for n in measured:
        nbox = _footprint(n)
        n_top = n.base_z_m + n.size_xyz_m[2]
        stacked = (_inside(cand.centroid_xy_m, nbox, STACK_MARGIN_M)
                   or _inside(n.centroid_xy_m, box, STACK_MARGIN_M))
        if not stacked:
            continue
        resting = base >= n_top - ON_TOLERANCE_M
        if kind == "on" and abs(base - n_top) <= ON_TOLERANCE_M:
            return Clause("confirmed", f"{label}: its base {base:.2f} m, the top {n_top:.2f} m")
        if kind == "under":
            if resting:
                return Clause("contradicted", f"{label}: it rests on the "
                              f"{words.knowledge.display(category)}")
            if top <= n.base_z_m + UNDER_MARGIN_M or (
                    n.base_z_m <= FLOOR_Z_M and _inside(cand.centroid_xy_m, nbox, 0.0)
                    and top <= n_top - UNDER_MARGIN_M):
                return Clause("confirmed", f"{label}: its top {top:.2f} m below")
    if matching:
        return Clause("elsewhere", f"{label}: mapped, not {kind} it")
    return Clause("missing", f"{label}: none mapped")


def _side(kind: str, label: str, cand: ObjectBrief, matching: list[ObjectBrief],
          viewpoint: tuple[float, float] | None) -> Clause:
    if viewpoint is None:
        return Clause("neutral", f"{label}: no viewpoint")
    cx, cy = cand.centroid_xy_m
    fx, fy = cx - viewpoint[0], cy - viewpoint[1]
    length = math.hypot(fx, fy)
    if length < 0.1:
        return Clause("neutral", f"{label}: seen from on top of it")
    lx, ly = -fy / length, fx / length
    sign = 1.0 if kind == "left_of" else -1.0
    sides = [sign * ((cx - n.centroid_xy_m[0]) * lx + (cy - n.centroid_xy_m[1]) * ly)
             for n in matching if n.centroid_xy_m is not None
             and math.dist((cx, cy), n.centroid_xy_m) <= SIDE_RANGE_M]
    if not sides:
        return Clause("missing", f"{label}: none mapped within {SIDE_RANGE_M:g} m")
    if max(sides) >= SIDE_MIN_M:
        return Clause("confirmed", f"{label}: {max(sides):.1f} m to that side as seen")
    if max(sides) <= -SIDE_MIN_M:
        return Clause("elsewhere", f"{label}: on the other side as seen")
    return Clause("neutral", f"{label}: in line as seen")


# --- room ----------------------------------------------------------------------------------


def _room(kn: Knowledge, goal_room: str, description: str) -> Clause:
    rooms = kn.parse(goal_room).rooms
    if not rooms:
        return Clause("neutral", f"room {goal_room}: unknown to the gateway")
    want = next(iter(rooms))
    label = f"room {kn.display(want)}"
    if not description.strip():
        return Clause("neutral", f"{label}: not described")
    d = kn.parse(description)
    if d.rooms:
        if want in d.rooms:
            return Clause("confirmed", f"{label}: described so")
        named = ", ".join(kn.display(r) for r in d.rooms)
        return Clause("other room", f"{label}: described as {named}")
    if not d.objects:
        return Clause("neutral", f"{label}: nothing recognised in its description")
    p = kn.room_posterior(d.objects)[want]
    if p >= ROOM_SUGGESTED_MIN:
        return Clause("suggested", f"{label}: its objects suggest it ({p:.2f})")
    if p <= ROOM_UNLIKELY_MAX:
        return Clause("unlikely room", f"{label}: its objects make it unlikely ({p:.2f})")
    return Clause("neutral", f"{label}: its objects say little ({p:.2f})")
