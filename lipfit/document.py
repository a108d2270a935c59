"""Typed results: a stage's answer as a frozen dataclass that also reads as its JSON document.

A :class:`Document` subclass names its fields and types and says how it becomes JSON
(:meth:`Document.to_json`: the design contract's keys).  So that code written against the
documents keeps working, an instance is also a read-only mapping over that JSON
(``row["lipschitz"]["certified_upper"]``), built once per instance.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any


@dataclass(frozen=True)
class Document(Mapping[str, Any]):
    """The base of a typed result (see the module docstring)."""

    @abstractmethod
    def to_json(self) -> dict[str, Any]:
        """The JSON document (plain dicts, lists, numbers and strings)."""

    @cached_property
    def _document(self) -> dict[str, Any]:
        return self.to_json()

    def __getitem__(self, key: str) -> Any:
        return self._document[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._document)

    def __len__(self) -> int:
        return len(self._document)
