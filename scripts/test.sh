#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite: lint, then pytest on two workers
# (pytest-xdist, one test file per worker at a time; NPAM_TEST_WORKERS=0 runs it in one process).
# As root without OpenFOAM, setup.sh apt-installs Debian's openfoam (about 490 MiB) for the
# CFD tests and says so first; NPAM_SKIP_OPENFOAM=1 leaves out the install and those tests.
# A tool that could not be installed deselects its tests, and the run says so first.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
export MPLBACKEND=Agg
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}  # small BLAS calls
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export WM_PROJECT_DIR=${WM_PROJECT_DIR:-/usr/share/openfoam}
bash scripts/setup.sh
if [ "${NPAM_SKIP_OPENFOAM:-0}" != 1 ] && ! command -v pimpleFoam >/dev/null 2>&1; then
  echo "test: OpenFOAM is not installed: the openfoam tests are deselected (NPAM_SKIP_OPENFOAM=1)"
  export NPAM_SKIP_OPENFOAM=1
fi
if [ ! -x .venv/bin/ros2 ]; then
  echo "test: the ROS 2 command-line tools are not installed: their tests are deselected" \
       "(NPAM_SKIP_ROS2CLI=1)"
  export NPAM_SKIP_ROS2CLI=1
fi
.venv/bin/python -m flake8 npam_ros test benchmarks scripts
.venv/bin/python -m pytest -q -n "${NPAM_TEST_WORKERS:-2}" --dist loadfile "$@"
