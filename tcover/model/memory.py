"""What memory this process has, and sizes for messages: the two helpers every memory check
uses (the terrain's load check, :mod:`tcover.model.terrain`, and the build's,
:func:`tcover.model.problem.check_memory`)."""

from __future__ import annotations

import os


def available_memory() -> int:
    """Bytes of memory available to this process (``MemAvailable``, else physical memory)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def format_bytes(count: int) -> str:
    """A memory size for messages: GiB, or a larger binary unit for absurd sizes."""
    size, unit = count / 2**30, "GiB"
    for larger in ("TiB", "PiB", "EiB"):
        if size < 1024:
            break
        size, unit = size / 1024, larger
    return f"{size:.1f} {unit}"
