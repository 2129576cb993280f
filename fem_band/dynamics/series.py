"""A bounded record of a run: every accepted step is offered, at most ``capacity`` are kept.

A run may take up to 1e9 steps (``--max-steps``); keeping every state (17.6 kB a step
at the default resolution) would not fit in memory. :class:`Thinned` keeps a
uniform subsample in step number: while it has room it keeps every ``stride``-th
offered item; when full it drops every other kept item and doubles the stride.
So it always holds between ``capacity/2`` and ``capacity`` items spread evenly over
the whole run (the first offered item is always kept), and its memory is bounded
whatever the number of steps. The last state of a run is kept apart by the caller.
"""

from __future__ import annotations

from typing import Any


class Thinned:
    """Bounded, evenly thinned list of the items offered to :meth:`offer`."""

    def __init__(self, capacity: int):
        if int(capacity) < 2:
            raise ValueError(f"capacity = {capacity} must be at least 2")
        self.capacity = int(capacity)
        self.stride = 1  #: keep every stride-th offered item
        self.offered = 0  #: items offered so far
        self._items: list[Any] = []

    def offer(self, item: Any) -> bool:
        """Keep ``item`` if its index is a multiple of the stride; True if kept."""
        i = self.offered
        self.offered += 1
        if i % self.stride:
            return False
        if len(self._items) >= self.capacity:
            self._items = self._items[::2]  # indices 0, 2·stride, 4·stride, …
            self.stride *= 2
            if i % self.stride:
                return False
        self._items.append(item)
        return True

    def items(self) -> list[Any]:
        return list(self._items)

    def __len__(self) -> int:
        return len(self._items)


__all__ = ["Thinned"]
