"""What the benchmark workers share: pinning a process to one CPU, and naming the machine."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any


def pin_one_cpu() -> int | None:
    """Pin this process to the lowest CPU it may use; that CPU, or None where not possible."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    except OSError:
        return None
    return cpu


def machine() -> dict[str, Any]:
    """Where the figures were taken."""
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu_count": os.cpu_count(),
        "cpu_model": model,
        "python": sys.version.split()[0],
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }
