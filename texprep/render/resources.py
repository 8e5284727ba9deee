"""GPU objects kept between frames: a turntable, a contact sheet or a benchmark draws the same
mesh, material and environment many times, and llvmpipe pays for every allocation, upload and
mipmap build (docs/render.md, "Frame time").

Entries are keyed by the Python objects they were made from (a Mesh, a MaterialPack, a
Lighting, an Environment), held through weak references: an entry whose object died, or the
least recently used one past the byte budget, is released at the next lookup, never from a
finaliser (GL calls stay in the caller's order).
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

BUDGET = 512 * 1024 * 1024  # bytes of textures and buffers kept alive between frames
_entries: OrderedDict[tuple, tuple[tuple, Any, list, int]] = OrderedDict()  # key -> (refs, value, gl objects, bytes)
_total = 0


def _alive(refs: tuple, owners: Sequence[object]) -> bool:
    return len(refs) == len(owners) and all(r() is o for r, o in zip(refs, owners, strict=True))


def _release(key: tuple) -> None:
    global _total
    _, _, objects, nbytes = _entries.pop(key)
    for o in objects:
        o.release()
    _total -= nbytes


def purge() -> None:
    """Release every entry whose owners died."""
    for key, (refs, *_rest) in list(_entries.items()):
        if any(r() is None for r in refs):
            _release(key)


def cached(kind: str, owners: Sequence[object], build: Callable[[], tuple[Any, list, int]], *extra: Any) -> Any:
    """The value ``build()`` made for these live ``owners`` (and ``extra`` hashables) before, or a
    new one; ``build`` returns (value, GL objects to release with it, their bytes)."""
    global _total
    purge()
    key = (kind, *(id(o) for o in owners), *extra)
    hit = _entries.get(key)
    if hit is not None and _alive(hit[0], owners):
        _entries.move_to_end(key)
        return hit[1]
    if hit is not None:
        _release(key)
    value, objects, nbytes = build()
    _entries[key] = (tuple(weakref.ref(o) for o in owners), value, objects, nbytes)
    _total += nbytes
    while _total > BUDGET and len(_entries) > 1:  # the newest entry always stays
        _release(next(iter(_entries)))
    return value


def trim() -> None:
    """After a frame: release entries, oldest first, until the budget holds (an 8192² frame's
    targets are not kept)."""
    while _total > BUDGET and _entries:
        _release(next(iter(_entries)))


def clear() -> None:
    """Release everything (tests; a process that is done drawing)."""
    for key in list(_entries):
        _release(key)


class _Anchor:
    """A weakly referenceable owner for entries that belong to the process (render targets)."""


PROCESS = _Anchor()
