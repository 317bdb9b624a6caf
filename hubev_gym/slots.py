"""Slots of a batch: a numba typed list of per-member records (NamedTuples of arrays and
constants), built and written only by the cached kernels here, so making a batch compiles
nothing in a new process (a typed list's own methods, called from Python, would be compiled on
first use in every process)."""

from __future__ import annotations

import numba
from numba.typed import List


@numba.njit(cache=True)
def new_slots(item, n: int) -> List:
    """A typed list of ``n`` slots, each holding ``item`` (a record: every slot has its type)."""
    out = List()
    for _ in range(n):
        out.append(item)
    return out


@numba.njit(cache=True)
def set_slot(slots: List, k: int, item) -> None:
    """Slot ``k`` holds ``item`` (its arrays by reference, its constants by value)."""
    slots[k] = item
