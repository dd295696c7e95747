#!/usr/bin/env bash
# The lock (requirements.lock) is resolved for CPython 3.11 on Linux x86_64: say so plainly
# instead of letting pip fail on a wheel hash for another interpreter.
set -u
py=${1:-python3}
ver=$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null) || {
  echo "error: $py not found; the lock needs CPython 3.11 (make PYTHON=/path/to/python3.11)" >&2; exit 1; }
arch=$(uname -m)
if [[ "$ver" != "3.11" || "$arch" != "x86_64" ]]; then
  echo "error: requirements.lock is resolved for CPython 3.11 on x86_64, this is $ver on $arch;" \
       "use make PYTHON=/path/to/python3.11, or refresh the lock with 'make lock' on this platform" >&2
  exit 1
fi
