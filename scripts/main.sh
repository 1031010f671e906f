#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the main job on the embedded default:
# NPAM on thesis case 1003, table on stdout, figure in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-43}
export MPLBACKEND=Agg
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
NPAM_SKIP_OPENFOAM=1 bash scripts/setup.sh
mkdir -p out
exec .venv/bin/npam predict --case 1003 --option 2 --e-model constant --plot out/npam_1003.png \
  --csv out/npam_1003.csv "$@"
