import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from zerodex.processes import worker_pool

PARENT = textwrap.dedent("""
    import os, sys, time
    from zerodex.processes import worker_pool

    if __name__ == "__main__":
        pool = worker_pool(2)
        pids = set()
        for f in [pool.submit(os.getpid) for _ in range(8)]:
            pids.add(f.result())
        futures = [pool.submit(time.sleep, 60) for _ in range(2)]  # both busy for a minute
        print(" ".join(str(p) for p in sorted(pids)), flush=True)
        time.sleep(60)
""")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie waiting for its new parent to reap it is gone for our purpose
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_when_the_benchmark_that_started_them_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        pids = [int(p) for p in line.split()]
        assert pids and all(_alive(p) for p in pids)
        proc.send_signal(signal.SIGKILL)  # no cleanup in the parent at all
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.2)
        assert not any(_alive(p) for p in pids), "a worker outlived its parent"
    finally:
        proc.kill()


def test_a_pool_runs_work_in_other_processes():
    with worker_pool(1) as pool:
        assert pool.submit(os.getpid).result(timeout=60) != os.getpid()
