"""Identifiers from the wire as file names: never a path unvalidated (issue 26).

A service that keeps files per episode (hsg's ``state_dir/{episode_uid}/``) takes the uid
from a message, which anyone on the fabric can send. :func:`child_dir` makes it a folder
under its base only if it is a plain name, and the resolved folder stays under the base.
"""

from __future__ import annotations

import re
from pathlib import Path

SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,159}")
MAX_ID = 120      # an id the sim accepts, so that the uids made of it stay plain names


def is_plain_id(name: str) -> bool:
    """Whether ``name`` may be an episode or scene id: a plain name of at most
    :data:`MAX_ID` characters."""
    return (isinstance(name, str) and len(name) <= MAX_ID and ".." not in name
            and SAFE_NAME.fullmatch(name) is not None)


def child_dir(base: str | Path, name: str, what: str = "episode_uid") -> Path:
    """``base / name``, or ValueError naming ``what`` unless ``name`` is 1–160 characters
    of letters, digits, ``.``, ``_`` and ``-`` starting with a letter or digit (no ``/``, no
    ``..``, nothing hidden) and the resolved path lies under the resolved ``base``."""
    if not isinstance(name, str) or not SAFE_NAME.fullmatch(name) or ".." in name:
        raise ValueError(f"{what}: {name!r} is not a plain name (1-160 of A-Z a-z 0-9 . _ -, "
                         "starting with a letter or digit, no '..')")
    root = Path(base).resolve()
    path = (root / name).resolve()
    if path.parent != root:
        raise ValueError(f"{what}: {name!r} leaves its folder {base}")
    return Path(base) / name
