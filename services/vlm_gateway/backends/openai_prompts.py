"""The ``openai`` backend's prompts and JSON schemas (pure): the chat messages of each
procedure (:func:`caption_messages`, :func:`prior_messages`, ...), the repair turn that
follows an invalid answer, and the ``response_format`` schemas the JSON answers are asked
in. TextInstanceNav's goal prompt is :mod:`.goal_prompts`'. Part of the answer cache's
fingerprint is :data:`PROMPT_VERSION`: bump it on any edit that changes what is sent."""

from __future__ import annotations

import base64
import json
from typing import Any

from hsgnav.contracts.messages import (
    CaptionRequest,
    FrameDetection,
    FrameScoreRequest,
    ObjectBrief,
    ParseGoalRequest,
    PriorRequest,
    SummarizeRequest,
    VerifyRequest,
)
from services.vlm_gateway.backends.goal_prompts import goal_user_text, observed_lines

# Part of the cache fingerprint: bump on prompt edits. (Issue 25's additions change no
# prompt of a request that could be sent before them: no bump.)
PROMPT_VERSION = "openai-prompts/1"
PRIOR_SCHEMA_NAME = "prior_scores"
VERIFY_SCHEMA_NAME = "verify_verdict"
FRAME_SCHEMA_NAME = "frame_score"
IMAGE_URL_PREFIX = "data:image/jpeg;base64,"

Messages = list[dict[str, Any]]

_PLACE_SYSTEM = ("You describe places inside a house for a mobile robot's map. Answer with "
                 "plain text only: no lists, no markdown, no preamble.")
_JSON_SYSTEM = ("You help a mobile robot search a house for objects, using commonsense about "
                "homes. Answer with JSON only: no markdown, no text before or after it.")
PRIOR_SHAPE = ('{"scores": [{"id": "<candidate id>", "score": <number 0..1>, '
               '"reason": "<a few words>"}]}')
VERIFY_SHAPE = '{"match": <true or false>, "confidence": <number 0..1>, "reason": "<a few words>"}'
FRAME_SHAPE = '{"score": <number 0..1>, "reason": "<a few words>"}'


def describe_objects(objects: list[ObjectBrief]) -> str:
    """``"red chair x2, table"``: colour and label, repeated ones counted, in first-seen order."""
    counts: dict[str, int] = {}
    for obj in objects:
        name = f"{obj.color_name} {obj.label}".strip()
        counts[name] = counts.get(name, 0) + 1
    return ", ".join(name if n == 1 else f"{name} x{n}" for name, n in counts.items())


def _user(text: str, image_jpeg: bytes = b"") -> dict[str, Any]:
    """A user message; with an image, as content parts (image first, then the text)."""
    if not image_jpeg:
        return {"role": "user", "content": text}
    url = IMAGE_URL_PREFIX + base64.b64encode(image_jpeg).decode("ascii")
    return {"role": "user", "content": [{"type": "image_url", "image_url": {"url": url}},
                                        {"type": "text", "text": text}]}


def caption_messages(request: CaptionRequest) -> Messages:
    lines = [f"Describe this zone of a house in at most {request.max_words} words: name the "
             "likely room type (for example kitchen, bedroom, bathroom, hallway) and the "
             "salient objects in it."]
    if request.image_jpeg:
        lines.append("The image shows the zone.")
    if request.objects:
        lines.append(f"Objects detected in the zone: {describe_objects(request.objects)}.")
    if request.context:
        lines.append(f"Context: {request.context}")
    return [{"role": "system", "content": _PLACE_SYSTEM},
            _user("\n".join(lines), request.image_jpeg)]


def summarize_messages(request: SummarizeRequest) -> Messages:
    zones = "\n".join(f"{i}. {text}" for i, text in enumerate(request.texts, 1))
    lines = ["These are descriptions of the zones of one region of a house:", zones,
             f"Summarise them into one description of the region in at most "
             f"{request.max_words} words. Name the likely room type first, then the salient "
             "objects."]
    if request.context:
        lines.append(f"Context: {request.context}")
    return [{"role": "system", "content": _PLACE_SYSTEM}, _user("\n".join(lines))]


def prior_messages(request: PriorRequest) -> Messages:
    """The candidates go on one line as a JSON array of ``{"id", "description"}``."""
    candidates = json.dumps([{"id": c.id, "description": c.description}
                             for c in request.candidates], ensure_ascii=False)
    text = "\n".join([
        f"Target object: {request.target}",
        "For each candidate place below, estimate the probability (a number from 0 to 1) that "
        "the target object is located there, using commonsense about where such objects are "
        "usually found in homes. Judge each candidate on its own: the scores need not sum "
        "to 1.",
        "Candidates, as a JSON array of {\"id\", \"description\"}:",
        candidates,
        "Answer with JSON only, in exactly this shape, with every candidate id exactly once:",
        PRIOR_SHAPE,
    ])
    return [{"role": "system", "content": _JSON_SYSTEM}, _user(text)]


def verify_messages(request: VerifyRequest) -> Messages:
    lines = [f"Target instance: {request.target}"]
    if request.description.strip():
        lines.append(f"Found object: {request.description}")
    if request.image_jpeg:
        lines.append("The image shows the found object.")
    lines += observed_lines(request)
    lines += ["Is the found object the target instance? Check the category and every detail "
              "the target states (colour, material, size, nearby objects, room); a different "
              "category or a contradicting detail means no match. Give your confidence in "
              "your answer as a number from 0 to 1.",
              "Answer with JSON only, in exactly this shape:", VERIFY_SHAPE]
    return [{"role": "system", "content": _JSON_SYSTEM},
            _user("\n".join(lines), request.image_jpeg)]


def goal_messages(request: ParseGoalRequest) -> Messages:
    return [{"role": "system", "content": _JSON_SYSTEM}, _user(goal_user_text(request))]


def describe_detections(detections: list[FrameDetection]) -> str:
    """``"bed (0.92), lamp (0.60)"``: label and confidence, in detection order."""
    return ", ".join(f"{d.label} ({d.score:.2f})" for d in detections)


def frame_messages(request: FrameScoreRequest) -> Messages:
    """With the frame's image: the image and the prompt (detections as a hint, if any);
    without: the prompt against the list of what was detected in the frame."""
    seen = describe_detections(request.detections)
    if request.image_jpeg:
        lines = ["The image is the robot's current camera view."]
        if seen:
            lines.append(f"An object detector found in it: {seen}.")
    else:
        lines = ["You cannot see the robot's current camera view; an object detector found "
                 f"in it: {seen or 'nothing'}."]
    lines += [f"Target: {request.target}",
              f'Statement: "{request.prompt_text()}"',
              "How well does the statement describe the view? Give a score from 0 (not at "
              "all) to 1 (certainly): high when the target is in view, in between when what "
              "is in view usually stands near the target or in the rooms where it is found.",
              "Answer with JSON only, in exactly this shape:", FRAME_SHAPE]
    return [{"role": "system", "content": _JSON_SYSTEM},
            _user("\n".join(lines), request.image_jpeg)]


def repair_messages(messages: Messages, answer: str, problem: str) -> Messages:
    """The conversation again, plus the invalid answer and what was wrong with it."""
    return [*messages, {"role": "assistant", "content": answer},
            {"role": "user", "content": f"Your answer is invalid: {problem}. Answer again with "
                                        "the corrected JSON only, in the shape asked for."}]


def _unit_number() -> dict[str, Any]:
    return {"type": "number", "minimum": 0, "maximum": 1}


def prior_schema(ids: list[str]) -> dict[str, Any]:
    """JSON schema of a prior answer; ids limited to the candidates' for constrained decoding."""
    score = {"type": "object",
             "properties": {"id": {"type": "string", "enum": ids}, "score": _unit_number(),
                            "reason": {"type": "string"}},
             "required": ["id", "score", "reason"], "additionalProperties": False}
    return {"type": "object",
            "properties": {"scores": {"type": "array", "items": score,
                                      "minItems": len(ids), "maxItems": len(ids)}},
            "required": ["scores"], "additionalProperties": False}


VERIFY_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"match": {"type": "boolean"}, "confidence": _unit_number(),
                   "reason": {"type": "string"}},
    "required": ["match", "confidence", "reason"], "additionalProperties": False}


FRAME_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"score": _unit_number(), "reason": {"type": "string"}},
    "required": ["score", "reason"], "additionalProperties": False}
