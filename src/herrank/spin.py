"""Waiting for another process without paying the machine's wake-up latency.

On small virtual machines a process that blocks (pipe ``recv``, semaphore ``acquire``) and is
woken soon after resumes late, because the idle vCPU has to be woken by the host first. A rollout step or an update waits like that several times, so the
waits that are expected to end within about a millisecond first spin on a non-blocking check.
"""

from __future__ import annotations

import time
from collections.abc import Callable

#: How long a wait spins before it blocks (seconds).
SPIN_S = 0.002


def spin(ready: Callable[[], bool], spin_s: float = SPIN_S) -> bool:
    """Call ``ready()`` until it is true or ``spin_s`` seconds have passed; its last answer."""
    if ready():
        return True
    end = time.perf_counter() + spin_s
    while time.perf_counter() < end:
        if ready():
            return True
    return False
