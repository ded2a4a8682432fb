#!/usr/bin/env bash
# The project's test command:  bash scripts/test.sh [pytest arguments]
# (paths in the arguments are relative to the repo root).
# Sets up (quick when nothing changed), sources the environment and runs pytest, whose
# configuration is in the root setup.cfg, in two rounds:
#   1. every test but the `timing` ones on AUV_TEST_WORKERS pytest-xdist workers (default: one
#      per CPU; 0 = in this process). Most tests wait on DDS discovery and on processes, so
#      the workers overlap that waiting. Each worker takes its own block of 10 ROS domains
#      (test/ros_helpers.py: ROS_DOMAIN_ID=D gives worker k D+10k..D+10k+9, or set the block
#      starts with AUV_TEST_DOMAINS=A,B,...), so workers never see each other.
#   2. the `timing` tests (they would bound a wall-clock latency), alone, in this process. None
#      is marked today: the tests check behaviour by conditions, counts, order and the nodes'
#      own stamps, with timeouts that only catch a hang, and the latencies are measured by
#      bench/latency.py; the round runs only when some test file carries the mark.
# With -m among the arguments the selection is yours: one round, on the workers.
# The exit code is the first failing round's; exit 5 (no tests collected) is a failure too,
# unless only the timing round found none.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash scripts/setup.sh
source scripts/env.sh

CORE_MODULES=(auv_depth_control.exceptions auv_depth_control.model auv_depth_control.fuzzy
  auv_depth_control.lead auv_depth_control.pid auv_depth_control.dual_loop
  auv_depth_control.setpoint auv_depth_control.autopilot auv_depth_control.lockstep
  auv_depth_control.parameters.schema auv_depth_control.observer auv_depth_control.reference
  auv_depth_control.frames auv_plant_sim.simulator)

# Lint (ruff: the ament style, ruff.toml) and the types of the pure core's public API (mypy).
ruff check --quiet .
mypy_args=()
for m in "${CORE_MODULES[@]}"; do mypy_args+=(-m "$m"); done
mypy --config-file setup.cfg "${mypy_args[@]}" > /dev/null \
  || { mypy --config-file setup.cfg "${mypy_args[@]}"; exit 1; }

# Byte-code caches on (a shell may carry PYTHONDONTWRITEBYTECODE=1): otherwise every worker
# and every node process compiles the project's modules again, and pytest rewrites every test
# module's asserts again (collection: 6.3 s CPU without the cache, 2.7 s with it, per worker
# and round). The __pycache__ folders are git-ignored.
unset PYTHONDONTWRITEBYTECODE

# One BLAS/OpenMP thread per process: the workers and the nodes they start already fill the
# CPUs, and OpenBLAS's extra threads spin while they wait (measured: a least-squares fit test
# took 10.5 s CPU with its default 2 threads, 4.1 s with one, for the same result).
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} \
  MKL_NUM_THREADS=${MKL_NUM_THREADS:-1}

# The CPUs this process may use (nproc would answer OMP_NUM_THREADS, set to 1 just above).
workers=${AUV_TEST_WORKERS:-$(python3 -c 'import os; print(len(os.sched_getaffinity(0)))')}
xdist=()
if [ "$workers" -gt 0 ]; then xdist=(-n "$workers" --dist worksteal); fi

own_marks=0
own_paths=0
for a in "$@"; do
  case "$a" in -m|-m*) own_marks=1 ;; esac
  if [ -e "${a%%::*}" ]; then own_paths=1; fi
done
# The timing round collects only the files that hold timing tests (unless paths are given).
timing_files=()
if [ "$own_paths" -eq 0 ]; then
  mapfile -t timing_files < <(grep -l -E 'pytest\.mark\.timing' \
    test/test_*.py auv_plant_sim/test/test_*.py auv_depth_control/test/test_*.py || true)
fi

status=0
if [ "$own_marks" -eq 1 ]; then
  python -m pytest "${xdist[@]}" "$@" || status=$?
else
  python -m pytest "${xdist[@]}" -m 'not timing' "$@" || status=$?
  timing=0
  if [ "$own_paths" -eq 1 ] || [ "${#timing_files[@]}" -gt 0 ]; then
    python -m pytest -m timing "$@" "${timing_files[@]}" || timing=$?
  fi
  if [ "$timing" -eq 5 ] && [ "$status" -ne 5 ]; then timing=0; fi   # none among the paths
  if [ "$status" -eq 0 ]; then status=$timing; fi
fi
if [ "$status" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit 5): that is a failure" >&2
fi
exit "$status"
