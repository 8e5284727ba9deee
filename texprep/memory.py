"""What memory this process may still take: the least of the machine's available memory, its
cgroup's limit and its address-space limit (RLIMIT_AS), read when asked. Used to refuse work
whose estimated peak would not fit before it starts (docs/bake.md, "Memory bound")."""

from __future__ import annotations

import os
import resource
from pathlib import Path


def _read(path: str) -> str | None:
    try:
        return Path(path).read_text().strip()
    except OSError:
        return None


def _meminfo_available() -> int | None:
    text = _read("/proc/meminfo") or ""
    for line in text.splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) * 1024
    return None


def _cgroup_room() -> int | None:
    for limit_file, used_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                  ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        limit, used = _read(limit_file), _read(used_file)
        if limit and limit.isdigit() and int(limit) < 1 << 60:
            return max(0, int(limit) - (int(used) if used and used.isdigit() else 0))
    return None


def _address_space_room() -> int | None:
    soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    status = _read(f"/proc/{os.getpid()}/status") or ""
    size = next((int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmSize:")), 0)
    return max(0, soft - size)


def available() -> tuple[int, str] | None:
    """(bytes this process may still allocate, what limits it), or None when nothing says."""
    found = [(n, why) for n, why in ((_meminfo_available(), "available memory"), (_cgroup_room(), "left under its cgroup's limit"),
                                     (_address_space_room(), "left under its address-space limit (ulimit -v)"))
             if n is not None]
    return min(found) if found else None


def gib(n: int | float) -> str:
    return f"{n / (1 << 30):.1f} GiB"
