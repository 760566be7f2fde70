"""What the benchmarks print about the machine they ran on (imported by the scripts beside it,
which run as ``python benchmarks/NAME.py`` and so find this module on their own path)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def describe() -> str:
    """Host, CPU, core count, platform and Python, as one phrase."""
    return (f"{platform.node()}, {cpu_name()}, {os.cpu_count()} CPUs, {platform.platform()}, "
            f"Python {platform.python_version()}")
