"""``evolve``: dataclasses.replace for the per-step hot path.

The simulation step copies its state dataclasses a dozen times per fighter (explicit state in, new state
out); ``dataclasses.replace`` re-runs ``__init__`` over every field each time. For plain and frozen
dataclasses without ``__post_init__`` the copy of the instance dictionary is the same thing, about ten
times cheaper.
"""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")


def evolve(obj: T, **changes: Any) -> T:
    """A copy of the dataclass instance ``obj`` with ``changes`` applied (fields only; no ``__post_init__`` re-run)."""
    fields = obj.__dataclass_fields__  # type: ignore[attr-defined]
    if not changes.keys() <= fields.keys():
        raise TypeError(f"{type(obj).__name__} has no field {sorted(changes.keys() - fields.keys())[0]!r}")
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    new.__dict__.update(changes)
    return new
