"""Worker processes that end when the process that started them does.

A `ProcessPoolExecutor` worker whose parent is killed (SIGTERM or SIGKILL to the benchmark, not
Ctrl-C to its whole process group) is left running the episode it has, and may then wait for work
that never comes, holding a core and gigabytes of memory: two such workers loaded this machine for
half an hour unseen and slowed the benchmarks run beside them, whose motion budgets are wall time.
Each worker here (the benchmarks' pools, `grasp.parallel`'s validation pool) watches its parent's
process id and exits as soon as it changes.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor

#: How often (s) a worker looks whether its parent is still there.
PARENT_POLL_S = 0.5


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of `workers` spawned processes (a fresh interpreter each: no renderer or event loop
    state inherited) that exit when this process ends, however it ends."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=exit_with_parent, initargs=(os.getpid(),))


def exit_with_parent(parent_pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """Start a daemon thread that ends this process (exit status 1) once its parent is no longer
    `parent_pid` (the parent died and the process was re-parented)."""

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(poll_s)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
