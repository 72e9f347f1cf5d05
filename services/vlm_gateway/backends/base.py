"""What every backend implements.

A backend answers the procedures from the typed wire requests and returns plain
results; the service adds the cache, the queue, deadlines and :class:`AnswerMeta`.
``deadline`` is an absolute ``time.monotonic()`` instant: a backend must give up (raise
``GatewayError(ErrorCode.TIMEOUT, ...)``) rather than run past it. A backend that does not
offer a procedure leaves it out of ``procedures``; the service refuses such a route at start.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hsgnav.contracts.messages import (
    CaptionRequest,
    EmbedRequest,
    FrameScoreRequest,
    Goal,
    ParseGoalRequest,
    PriorRequest,
    PriorScore,
    SummarizeRequest,
    VerifyRequest,
)

PROCEDURES = ("caption", "summarize", "prior", "verify", "embed", "frame_score", "parse_goal")


@dataclass(frozen=True)
class Verdict:
    match: bool
    confidence: float      # in [0, 1]
    reason: str


@dataclass(frozen=True)
class FrameScore:
    score: float           # in [0, 1]
    reason: str


class Backend(Protocol):
    name: str              # "offline", "openai", "minilm"
    model: str             # recorded in every answer and in the cache key
    procedures: frozenset[str]

    async def caption(self, request: CaptionRequest, deadline: float) -> str: ...

    async def summarize(self, request: SummarizeRequest, deadline: float) -> str: ...

    async def prior(self, request: PriorRequest, deadline: float) -> list[PriorScore]:
        """One score in [0, 1] per candidate, in the request's order."""
        ...

    async def verify(self, request: VerifyRequest, deadline: float) -> Verdict: ...

    async def embed(self, texts: list[str], deadline: float) -> np.ndarray:
        """float32 array (len(texts), dim) with L2-normalised rows."""
        ...

    async def frame_score(self, request: FrameScoreRequest, deadline: float) -> FrameScore:
        """One score in [0, 1] of the whole frame against ``request.prompt_text()``."""
        ...

    async def parse_goal(self, request: ParseGoalRequest, deadline: float) -> Goal:
        """The instance text as a goal (TextInstanceNav); the request's category kept."""
        ...

    def state(self) -> str:
        """Circuit-breaker state: "closed" (healthy), "open" or "half_open"."""
        ...

    async def aclose(self) -> None: ...


def unit_rows(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero), as float32."""
    vectors = np.asarray(vectors, dtype=np.float32)
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return (vectors / np.where(norms > 0, norms, 1.0)).astype(np.float32)


__all__ = ["PROCEDURES", "Backend", "FrameScore", "Verdict", "unit_rows", "EmbedRequest"]
