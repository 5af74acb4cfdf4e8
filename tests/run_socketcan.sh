#!/bin/bash
# Runs the SocketCAN tests (pytest -m socketcan) against a real vcan0 inside the project's
# VM (tools/vcan-vm: virtme-ng booting Debian's kernel), booted once.  The targets are
# built on the host first (under emulation guest CPUs are 10-50x slower); the JUnit report
# lands in OUT (default out/socketcan).  Exit status: pytest's inside the VM, or the VM's
# own failure (124 timeout, 125 no VM; see tools/vcan-vm/run).
#   tests/run_socketcan.sh [OUT]
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$(mkdir -p "${1:-$ROOT/out/socketcan}" && cd "${1:-$ROOT/out/socketcan}" && pwd)
rm -f "$OUT/socketcan.xml"  # a report from an earlier run must not count for this one
"$ROOT/tools/vcan-vm/setup" >/dev/null
export MBD_RT_TEST_BUILD="$OUT/build"
(cd "$ROOT/tests/targets" && "$ROOT/.venv/bin/python" -c '
import os
from rt_support import pi_controller
from mbd.targets.posix.build import build
build(pi_controller(), os.environ["MBD_RT_TEST_BUILD"])')
export MBD_HIL_TEST_WORK="$OUT/hil"  # the HIL tests' servo target, built here too
(cd "$ROOT/tests/hil" && "$ROOT/.venv/bin/python" -c '
import os
from hil_support import servo_loop
from mbd.hil.session import prepare_target
prepare_target(servo_loop(), os.environ["MBD_HIL_TEST_WORK"] + "/servo/target")')
# the host's compile cache, which the VM reads (read-only) for the builds it repeats
cache=$("$ROOT/.venv/bin/python" -c 'from mbd.codegen.toolchain.cache import cache_dir
print(cache_dir().parent)')
cd "$ROOT"
# the VM does not inherit this environment: the command names what the tests need
tools/vcan-vm/run --rw "$OUT" -- "MBD_RT_TEST_BUILD='$MBD_RT_TEST_BUILD'" \
  "MBD_HIL_TEST_WORK='$MBD_HIL_TEST_WORK'" "MBD_CACHE_DIR='$cache'" .venv/bin/pytest -q --color=no \
  -p no:cacheprovider -m socketcan "--junitxml='$OUT/socketcan.xml'" tests/targets tests/hil
