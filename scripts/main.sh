#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the main job on the embedded default:
# replay bags/case_1003.mcap -> estimators (NPAM, and the extended and vortex models beside
# it) -> recorder, processes on loopback DDS; then compare each recorded wrench with the
# reference and plot.  Output: a table on stdout; out/demo/{recorded.mcap,ct_cz.png,
# models.png,*.log}.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-43}
export MPLBACKEND=Agg
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
NPAM_SKIP_OPENFOAM=1 bash scripts/setup.sh
exec .venv/bin/npam demo "$@"
