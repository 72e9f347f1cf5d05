"""Calling the VLM/LLM gateway from another service (hsg, planner) or a tool.

Each call takes a deadline in seconds. The gateway answers within it (a reply or a typed
error); the Zenoh request itself waits ``margin_s`` longer, so that a gateway that is down
or wedged still ends in :class:`~hsgnav.runtime.node.RpcError` (``timeout`` or
``unavailable``) shortly after the deadline. Callers catch ``RpcError`` and fall back:
``error.code`` says why (``timeout``, ``overloaded``, ``backend_unavailable``,
``invalid_answer``, ``bad_request``, ``unavailable``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hsgnav.contracts import messages as m
from hsgnav.contracts.registry import channel
from hsgnav.runtime.node import Node


class GatewayClient:
    def __init__(self, node: Node, *, deadline_s: float = 10.0, margin_s: float = 1.0,
                 robot: str | None = None) -> None:
        if deadline_s <= 0:
            raise ValueError("deadline_s: must be positive")
        self.node = node
        self.deadline_s = deadline_s
        self.margin_s = margin_s
        self.robot = robot

    def _deadline(self, deadline_s: float | None) -> tuple[int, float]:
        d = self.deadline_s if deadline_s is None else deadline_s
        return max(1, round(d * 1000)), d + self.margin_s

    async def _call(self, name: str, request: m.Message, timeout_s: float):
        return await self.node.request(channel(f"vlm_gateway.{name}"), request, timeout_s,
                                       robot=self.robot)

    async def caption(self, *, image_jpeg: bytes = b"",
                      objects: Sequence[m.ObjectBrief] = (), context: str = "",
                      max_words: int = 40, deadline_s: float | None = None) -> m.CaptionReply:
        ms, timeout = self._deadline(deadline_s)
        return await self._call("caption", m.CaptionRequest(
            image_jpeg=image_jpeg, objects=list(objects), context=context, max_words=max_words,
            deadline_ms=ms), timeout)

    async def summarize(self, texts: Sequence[str], *, context: str = "", max_words: int = 40,
                        deadline_s: float | None = None) -> m.SummarizeReply:
        ms, timeout = self._deadline(deadline_s)
        return await self._call("summarize", m.SummarizeRequest(
            texts=list(texts), context=context, max_words=max_words, deadline_ms=ms), timeout)

    async def prior(self, target: str, candidates: dict[str, str], *,
                    deadline_s: float | None = None) -> m.PriorReply:
        """``candidates`` maps node id -> description; scores come back in that order."""
        ms, timeout = self._deadline(deadline_s)
        return await self._call("prior", m.PriorRequest(
            target=target, deadline_ms=ms,
            candidates=[m.PriorCandidate(id=k, description=v) for k, v in candidates.items()]),
            timeout)

    async def verify(self, target: str, description: str, *, image_jpeg: bytes = b"",
                     goal: m.Goal | None = None, candidate: m.ObjectBrief | None = None,
                     neighbours: Sequence[m.ObjectBrief] = (), room: str = "",
                     viewpoint_xy_m: tuple[float, float] | None = None,
                     deadline_s: float | None = None) -> m.VerifyReply:
        ms, timeout = self._deadline(deadline_s)
        return await self._call("verify", m.VerifyRequest(
            target=target, description=description, image_jpeg=image_jpeg, deadline_ms=ms,
            goal=goal, candidate=candidate, neighbours=list(neighbours), room=room,
            viewpoint_xy_m=viewpoint_xy_m), timeout)

    async def parse_goal(self, text: str, category: str = "", *,
                         deadline_s: float | None = None) -> m.ParseGoalReply:
        """The instance text as a :class:`~hsgnav.contracts.messages.Goal` (issue 25)."""
        ms, timeout = self._deadline(deadline_s)
        return await self._call("parse_goal", m.ParseGoalRequest(
            text=text, category=category, deadline_ms=ms), timeout)

    async def embed(self, texts: Sequence[str], *,
                    deadline_s: float | None = None) -> tuple[np.ndarray, m.AnswerMeta]:
        ms, timeout = self._deadline(deadline_s)
        reply = await self._call("embed", m.EmbedRequest(texts=list(texts), deadline_ms=ms),
                                 timeout)
        return reply.vectors.to_numpy(), reply.meta

    async def frame_score(self, target: str, *, detections: Sequence[m.FrameDetection] = (),
                          image_jpeg: bytes = b"", prompt: str = "",
                          deadline_s: float | None = None) -> m.FrameScoreReply:
        """One score in [0, 1] of a frame (its detections and/or image) for ``target``;
        an empty ``prompt`` is "Seems like there is a {target} ahead."."""
        ms, timeout = self._deadline(deadline_s)
        return await self._call("frame_score", m.FrameScoreRequest(
            target=target, prompt=prompt, detections=list(detections), image_jpeg=image_jpeg,
            deadline_ms=ms), timeout)

    async def stats(self, timeout_s: float = 5.0) -> m.GatewayStats:
        return await self._call("stats", m.GatewayStatsRequest(), timeout_s)
