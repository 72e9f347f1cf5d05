"""Errors shared by every file format and message contract."""

from __future__ import annotations


class FormatError(ValueError):
    """A file or message that does not follow its format.

    ``field`` is a dotted path to the offending field (``objects[3].size``), so that a
    user can find it in their file without reading our code.
    """

    def __init__(self, field: str, problem: str, *, source: str = "") -> None:
        self.field = field
        self.problem = problem
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}field '{field}': {problem}")
