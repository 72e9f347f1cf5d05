"""Hostile inputs for one channel: what an outside peer (or a bug) could put on a key.

Four kinds, in turn, from one seeded RNG (the same ``seed`` gives the same inputs):

- ``bytes``:   random bytes, 0-4 KiB;
- ``shape``:   valid msgpack that is not the message (random nested maps, lists and
               scalars, or the channel's valid sample with a field dropped or retyped);
- ``extreme``: the channel's valid sample with one leaf set to an extreme of its kind
               (huge or negative integers, NaN and infinities, empty, very long or
               path-like strings, long lists, array headers that claim 2^30 cells);
- ``bomb``:    the sample with every compressed array's data replaced by a zlib bomb
               (a few KiB that inflate to 64 MiB), under its own shape or a huge one.

The valid samples are the golden messages (``tests/golden/samples.py``).
"""

from __future__ import annotations

import random
import zlib
from collections.abc import Iterator
from functools import cache
from typing import Any

import msgspec

KINDS = ("bytes", "shape", "extreme", "bomb")
EXTREME_INTS = (-1, 0, 2**31, 2**63 - 1, -(2**63), 10**12)
EXTREME_FLOATS = (float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 1e-300, -0.0,
                  9000.0)   # a pose 9 km away: inside the world limit, past any map
EXTREME_STRINGS = ("", "../../../../tmp/x", "/etc/passwd", "a" * 100_000, "\x00\x01",
                   "robot0/*/@rpc", "é" * 1000)


@cache
def bomb() -> bytes:
    """zlib of 64 MiB of zeros (about 64 KiB)."""
    return zlib.compress(bytes(64 << 20), 9)


def sample_tree(message: msgspec.Struct) -> Any:
    """The message as the plain msgpack tree a peer would send (bytes kept as bytes)."""
    return msgspec.msgpack.decode(msgspec.msgpack.encode(message))


def _paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(tree, dict):
        out = [prefix] if prefix else []
        for k, v in tree.items():
            out += _paths(v, (*prefix, k))
        return out
    if isinstance(tree, list):
        out = [prefix] if prefix else []
        for i, v in enumerate(tree[:4]):
            out += _paths(v, (*prefix, i))
        return out
    return [prefix]


def _get(tree: Any, path: tuple) -> Any:
    for k in path:
        tree = tree[k]
    return tree


def _set(tree: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    _get(tree, path[:-1])[path[-1]] = value
    return tree


def _extreme(rng: random.Random, value: Any) -> Any:
    if isinstance(value, bool):
        return rng.choice((None, 2, "true"))
    if isinstance(value, int):
        return rng.choice(EXTREME_INTS)
    if isinstance(value, float):
        return rng.choice(EXTREME_FLOATS)
    if isinstance(value, str):
        return rng.choice(EXTREME_STRINGS)
    if isinstance(value, bytes):
        return rng.choice((b"", b"\xff" * 10_000, bytes(rng.randrange(256) for _ in range(64))))
    if isinstance(value, list):
        item = value[0] if value else 0
        return rng.choice(([], [item] * 10_000, [value] * 3))
    if isinstance(value, dict):
        if {"dtype", "shape", "data"} <= set(value):   # an array header
            return {**value, "shape": rng.choice(([1 << 15, 1 << 15], [-1, 4], [0, 0],
                                                  [1 << 30], [2, 2, 2, 2, 2, 2, 2, 2])),
                    "dtype": rng.choice((value["dtype"], "<f8", "object", "|V8", ""))}
        return rng.choice(({}, {"x": 1}, None))
    return rng.choice((0, "", None))


def _random_tree(rng: random.Random, depth: int = 0) -> Any:
    roll = rng.random()
    if depth > 3 or roll < 0.4:
        return rng.choice((rng.randrange(-(2**40), 2**40), rng.random() * 1e6,
                           "x" * rng.randrange(50), None, True, b"\x00" * rng.randrange(20)))
    if roll < 0.7:
        return [_random_tree(rng, depth + 1) for _ in range(rng.randrange(6))]
    keys = ("episode_uid", "step", "shape", "data", "a", "")
    return {rng.choice(keys): _random_tree(rng, depth + 1) for _ in range(rng.randrange(6))}


def _bombed(tree: Any, rng: random.Random) -> Any:
    if isinstance(tree, dict):
        if {"dtype", "shape", "codec", "data"} <= set(tree):
            shape = rng.choice((tree["shape"], [1 << 13, 1 << 13], [1 << 16, 1 << 16]))
            return {**tree, "shape": shape, "data": bomb()}
        return {k: _bombed(v, rng) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_bombed(v, rng) for v in tree]
    return tree


def inputs(sample: msgspec.Struct, n: int, seed: int = 0) -> Iterator[tuple[str, bytes]]:
    """``n`` hostile payloads ``(kind, bytes)`` for a channel whose message ``sample`` is."""
    rng = random.Random(seed)
    base = sample_tree(sample)
    paths = _paths(base)
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        if kind == "bytes":
            payload = rng.randbytes(rng.randrange(4096))
        elif kind == "shape":
            if rng.random() < 0.5 or not isinstance(base, dict) or not base:
                tree = _random_tree(rng)
            else:
                tree = dict(base)
                key = rng.choice(list(tree))
                if rng.random() < 0.5:
                    del tree[key]
                else:
                    tree[key] = _random_tree(rng)
            payload = msgspec.msgpack.encode(tree)
        elif kind == "extreme":
            tree = sample_tree(sample)
            path = rng.choice(paths) if paths else ()
            tree = _set(tree, path, _extreme(rng, _get(tree, path)))
            payload = msgspec.msgpack.encode(tree)
        else:
            tree = _bombed(sample_tree(sample), rng)
            # a message without compressed arrays gets the bomb as its whole payload
            payload = msgspec.msgpack.encode(tree) if tree != base else bomb()
        yield kind, payload
