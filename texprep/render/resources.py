"""GPU objects kept between frames: a turntable, a contact sheet or a benchmark draws the same
mesh, material and environment many times, and llvmpipe pays for every allocation, upload and
mipmap build (docs/render.md, "Frame time").

Entries are keyed by the Python objects they were made from (a Mesh, a MaterialPack, a
Lighting, an Environment), held through weak references: an entry whose object died, or the
least recently used one past the byte budget, is released at the next lookup, never from a
finaliser (GL calls stay in the caller's order). Inside ``frame()`` nothing the frame has looked
up is released before the frame ends: an 8192² frame's targets exceed the budget by themselves,
and releasing its own index buffer to make room broke the draw (issue 22, B9).
"""

from __future__ import annotations

import contextlib
import weakref
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from typing import Any

BUDGET = 512 * 1024 * 1024  # bytes of textures and buffers kept alive between frames
_entries: OrderedDict[tuple, tuple[tuple, Any, list, int]] = OrderedDict()  # key -> (refs, value, gl objects, bytes)
_total = 0
_pinned: set[tuple] = set()  # keys the frame being drawn holds
_depth = 0  # frames open (a pbr frame draws inside render())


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
        _pin(key)
        return hit[1]
    if hit is not None:
        _pinned.discard(key)
        _release(key)
    value, objects, nbytes = build()
    _entries[key] = (tuple(weakref.ref(o) for o in owners), value, objects, nbytes)
    _total += nbytes
    _pin(key)
    for old in [k for k in _entries if k != key and k not in _pinned]:  # the newest entry always stays
        if _total <= BUDGET:
            break
        _release(old)
    return value


def _pin(key: tuple) -> None:
    if _depth:
        _pinned.add(key)


@contextlib.contextmanager
def frame() -> Iterator[None]:
    """Draw one frame: what it looks up stays until it ends, then the budget is restored (trim)."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if not _depth:
            _pinned.clear()
            trim()


def trim() -> None:
    """After a frame: release entries, oldest first, until the budget holds (an 8192² frame's
    targets are not kept); inside a frame, what it holds stays."""
    for key in [k for k in _entries if k not in _pinned]:
        if _total <= BUDGET:
            break
        _release(key)
    if _pinned:
        return
    while _total > BUDGET and _entries:
        _release(next(iter(_entries)))


def clear() -> None:
    """Release everything (tests; a process that is done drawing)."""
    _pinned.clear()
    for key in list(_entries):
        _release(key)


class _Anchor:
    """A weakly referenceable owner for entries that belong to the process (render targets)."""


PROCESS = _Anchor()
