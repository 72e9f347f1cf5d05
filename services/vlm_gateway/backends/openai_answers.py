"""The ``openai`` backend's answer checks (pure): an answer is parsed (bare JSON or in a
```` ```json ```` fence, after any ``<think>...</think>`` block) and checked against what
was asked (types, ranges with nothing clamped, every candidate id exactly once); a failure
is an :class:`AnswerError` whose message says what was wrong, for the repair turn."""

from __future__ import annotations

import json
import re
from typing import Any

from hsgnav.contracts.messages import Goal, ParseGoalRequest, PriorScore
from services.vlm_gateway.backends.base import FrameScore, Verdict
from services.vlm_gateway.backends.goal_prompts import GoalAnswerError, check_goal
from services.vlm_gateway.goal_words import GoalWords, default_words

ANSWER_QUOTE_CHARS = 80     # how much of an invalid answer an error message quotes


class AnswerError(ValueError):
    """A model answer that failed validation; the message says what was wrong."""


_FENCE = re.compile(r"```(?:json)?\s*(.*?)\s*```", re.DOTALL | re.IGNORECASE)


def strip_thinking(text: str) -> str:
    """The answer without a reasoning block: text after the last ``</think>``; an
    unterminated ``<think>`` (cut off while reasoning) leaves nothing."""
    if "</think>" in text:
        text = text.rsplit("</think>", 1)[1]
    elif text.lstrip().startswith("<think>"):
        return ""
    return text.strip()


def _clip(text: str) -> str:
    return text if len(text) <= ANSWER_QUOTE_CHARS else text[:ANSWER_QUOTE_CHARS] + "…"


def parse_json_answer(text: str) -> Any:
    """The JSON value of an answer, bare or inside a ```json fence."""
    body = strip_thinking(text)
    if not body:
        raise AnswerError("the answer is empty")
    try:
        return json.loads(body)
    except json.JSONDecodeError:
        fenced = _FENCE.search(body)
        if fenced:
            try:
                return json.loads(fenced.group(1))
            except json.JSONDecodeError:
                pass
    raise AnswerError(f"the answer is not JSON: {_clip(body)!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_unit(value: Any, where: str, problems: list[str]) -> None:
    if not _is_number(value):
        problems.append(f"{where} must be a number, got {_clip(json.dumps(value))}")
    elif not 0.0 <= value <= 1.0:       # False for NaN too
        problems.append(f"{where} = {value} is not in [0, 1]")


def _check_reason(value: Any, where: str, problems: list[str]) -> None:
    if not isinstance(value, str):
        problems.append(f"{where} must be a string")


def _raise_if(problems: list[str]) -> None:
    if problems:
        shown = problems[:5] + ([f"and {len(problems) - 5} more"] if len(problems) > 5 else [])
        raise AnswerError("; ".join(shown))


def check_prior(answer: Any, ids: list[str]) -> list[PriorScore]:
    """One score per candidate id, in ``ids`` order; keys beyond the schema are ignored."""
    if not isinstance(answer, dict) or not isinstance(answer.get("scores"), list):
        raise AnswerError('expected an object {"scores": [...]}')
    problems: list[str] = []
    known = set(ids)
    seen: set[str] = set()
    found: dict[str, PriorScore] = {}
    for i, entry in enumerate(answer["scores"]):
        cid = entry.get("id") if isinstance(entry, dict) else None
        if not isinstance(cid, str):
            problems.append(f"scores[{i}] must be an object with a string id")
            continue
        if cid not in known:
            problems.append(f"'{cid}' is not a candidate id")
        elif cid in seen:
            problems.append(f"'{cid}' appears more than once")
        seen.add(cid)
        score, reason = entry.get("score"), entry.get("reason", "")
        before = len(problems)
        _check_unit(score, f"score of '{cid}'", problems)
        _check_reason(reason, f"reason of '{cid}'", problems)
        if len(problems) == before and cid in known:
            found.setdefault(cid, PriorScore(id=cid, score=float(score), reason=reason))
    missing = [cid for cid in ids if cid not in seen]
    if missing:
        problems.append(f"missing candidate ids: {', '.join(repr(c) for c in missing)}")
    _raise_if(problems)
    return [found[cid] for cid in ids]


def check_verdict(answer: Any) -> Verdict:
    if not isinstance(answer, dict):
        raise AnswerError('expected an object {"match", "confidence", "reason"}')
    problems: list[str] = []
    match = answer.get("match")
    if not isinstance(match, bool):
        problems.append(f"match must be true or false, got {_clip(json.dumps(match))}")
    _check_unit(answer.get("confidence"), "confidence", problems)
    reason = answer.get("reason", "")
    _check_reason(reason, "reason", problems)
    _raise_if(problems)
    return Verdict(match=match, confidence=float(answer["confidence"]), reason=reason)


def check_goal_answer(answer: Any, request: ParseGoalRequest,
                      words: GoalWords | None = None) -> Goal:
    """:func:`.goal_prompts.check_goal`, its failures as :class:`AnswerError`."""
    try:
        return check_goal(answer, request, words or default_words())
    except GoalAnswerError as exc:
        raise AnswerError(str(exc)) from None


def check_frame_score(answer: Any) -> FrameScore:
    if not isinstance(answer, dict):
        raise AnswerError('expected an object {"score", "reason"}')
    problems: list[str] = []
    _check_unit(answer.get("score"), "score", problems)
    reason = answer.get("reason", "")
    _check_reason(reason, "reason", problems)
    _raise_if(problems)
    return FrameScore(score=float(answer["score"]), reason=reason)
