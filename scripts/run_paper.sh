#!/usr/bin/env bash
# The project's main job:  bash scripts/run_paper.sh [paper_experiment options]
# Sets up (quick when nothing changed), then runs the paper's experiment through the real
# nodes (composed in one process; --separate: one process each; simulation-time lockstep) and
# writes the report to out/paper/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
source scripts/env.sh
# paper_experiment belongs to auv_plant_sim (the studies stand on the simulator).
exec "$(python -c "from ament_index_python.packages import get_package_prefix as p; \
print(p('auv_plant_sim'))")/lib/auv_plant_sim/paper_experiment" "$@"
