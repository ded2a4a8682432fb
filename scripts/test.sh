#!/usr/bin/env bash
# The project's test command:  bash scripts/test.sh [pytest arguments]
# (paths in the arguments are relative to the repo root).
# Sets up (quick when nothing changed), sources the environment and runs pytest, whose
# configuration is in the root setup.cfg. pytest's exit code is this script's; exit 5
# (no tests collected) is a failure too.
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

status=0
python -m pytest "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit 5): that is a failure" >&2
fi
exit "$status"
