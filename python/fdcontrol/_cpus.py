"""How many CPUs this process may use: the default count of its worker threads and
processes."""

from __future__ import annotations

import os


def usable_cpus() -> int:
    """The CPUs this process may run on: the size of its affinity mask (``taskset``, a
    cgroup's cpuset) where the system reports one, else ``os.cpu_count()``; at least 1.

    A CPU quota (a cgroup's ``cpu.max``) is not an affinity and is not seen."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity on this system (macOS, Windows)
        return os.cpu_count() or 1
