"""The gateway's checks of every backend's answer, whatever the backend claims to enforce.

A failed check is ``INVALID_ANSWER`` naming the backend and what was wrong; nothing is
clamped or repaired here (the ``openai`` backend has its own repair turn before this).
"""

from __future__ import annotations

import math

from hsgnav.contracts.messages import (
    ErrorCode,
    Goal,
    ParseGoalRequest,
    PriorRequest,
    PriorScore,
)
from services.vlm_gateway.backends.base import FrameScore, Verdict
from services.vlm_gateway.errors import GatewayError


def check_scores(request: PriorRequest, scores: list[PriorScore], backend: str) -> None:
    """One score in [0, 1] per candidate, in the request's order."""
    ids = [c.id for c in request.candidates]
    if [s.id for s in scores] != ids:
        raise GatewayError(ErrorCode.INVALID_ANSWER, f"{backend}: prior ids "
                           f"{[s.id for s in scores]} do not match the candidates {ids}")
    for s in scores:
        if not 0.0 <= s.score <= 1.0:
            raise GatewayError(ErrorCode.INVALID_ANSWER,
                               f"{backend}: prior score {s.score} of '{s.id}' not in [0, 1]")


def check_verdict(verdict: Verdict, backend: str) -> None:
    """A confidence in [0, 1]."""
    if not 0.0 <= verdict.confidence <= 1.0:
        raise GatewayError(ErrorCode.INVALID_ANSWER, f"{backend}: confidence "
                           f"{verdict.confidence} not in [0, 1]")


def check_frame_score(answer: FrameScore, backend: str) -> None:
    """A finite number in [0, 1] and a string reason."""
    score = answer.score
    if (not isinstance(score, int | float) or isinstance(score, bool)
            or not math.isfinite(score) or not 0.0 <= score <= 1.0):
        raise GatewayError(ErrorCode.INVALID_ANSWER,
                           f"{backend}: frame score {score!r} not a number in [0, 1]")
    if not isinstance(answer.reason, str):
        raise GatewayError(ErrorCode.INVALID_ANSWER, f"{backend}: frame score reason "
                           f"{answer.reason!r} is not a string")


def check_goal(request: ParseGoalRequest, goal: Goal, backend: str) -> None:
    """A valid :class:`Goal` (known attribute keys and relation kinds) that keeps the
    request's category when it gives one."""
    try:
        goal.validate()
    except ValueError as exc:
        raise GatewayError(ErrorCode.INVALID_ANSWER, f"{backend}: goal {exc}") from None
    if request.category.strip() and goal.category != request.category.strip():
        raise GatewayError(ErrorCode.INVALID_ANSWER, f"{backend}: goal category "
                           f"'{goal.category}' is not the request's '{request.category}'")
