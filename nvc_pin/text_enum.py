"""A string enumeration whose members read and print as their values (typed statuses that JSON
records and string comparisons keep as text)."""

from __future__ import annotations

from enum import Enum


class TextEnum(str, Enum):
    """An ``Enum`` of strings: ``Member == "value"``, ``str(Member) == f"{Member}" == "value"``."""

    def __str__(self) -> str:
        return self.value

    __format__ = str.__format__
