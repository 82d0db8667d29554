"""Registries: named families of interchangeable parts (robots, controllers, integrators,
velocity estimators), with errors that name the input, what exists and the fix (style of
``qpsolvers.solve_problem``)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from .exceptions import UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Name -> entry, in registration order.

    Args:
        kind: what the entries are ("controller", ...), for messages.
        fix: how to add one, said when a name is unknown.
    """

    def __init__(self, kind: str, fix: str = ""):
        self.kind = kind
        self.fix = fix
        self._entries: dict[str, T] = {}

    def register(self, name: str, entry: T | None = None) -> Callable[[T], T] | T:
        """Add ``entry`` under ``name``; without ``entry``, a decorator."""
        def add(obj: T) -> T:
            if name in self._entries:
                raise ValueError(f"{self.kind} {name!r} is registered already")
            self._entries[name] = obj
            return obj

        return add if entry is None else add(entry)

    def unregister(self, name: str) -> T:
        """Remove ``name`` and return its entry (a registration made for one experiment, undone).

        Raises:
            UnknownNameError: unknown name; lists every known name.
        """
        entry = self.get(name)
        del self._entries[name]
        return entry

    def get(self, name: str) -> T:
        """The entry of ``name``.

        Raises:
            UnknownNameError: unknown name; lists the nearest and every known name, and the fix.
        """
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise UnknownNameError(self.kind, name, self._entries, self.fix) from None

    def names(self) -> list[str]:
        """Every registered name, in registration order."""
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        try:
            return name in self._entries
        except TypeError:  # an unhashable "name" (a list) is no name
            return False

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)
