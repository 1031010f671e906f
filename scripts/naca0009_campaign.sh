#!/usr/bin/env bash
# The second wing's campaign (docs/cfd.md "A second wing"): the NACA 0009 at Re 2000.
#
#   nohup nice -n 19 bash scripts/naca0009_campaign.sh [PID] >> out/naca0009.log 2>&1 &
#
# waits until process PID (an OpenFOAM queue already using the machine) has exited,
# then runs sweeps/naca0009_re2000.yaml on a local Dask cluster of $WORKERS workers
# (default 2: the runs at rest, the L1 mesh study and the eight design cases plus r1003)
# and, once every case has its result, `npam calibrate` on it (constants files and a
# report in sweeps/naca0009_re2000/calibrated/).  Everything is checkpointed: each case
# restarts from its last complete time directory in $NPAM_RUNS, finished cases are
# skipped and the calibration's vortex runs are cached, so re-running the same command
# after a stop (a killed session, a reboot) resumes where it stopped.
set -uo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST MPLBACKEND=Agg OPENBLAS_NUM_THREADS=1
export WM_PROJECT_DIR=${WM_PROJECT_DIR:-/usr/share/openfoam}
WORKERS=${WORKERS:-2}
SWEEP=sweeps/naca0009_re2000.yaml
OUT=sweeps/naca0009_re2000
stamp() { date '+%Y-%m-%d %H:%M:%S'; }

if [ -n "${1:-}" ]; then
  echo "$(stamp) campaign: waiting for process $1 to exit"
  while kill -0 "$1" 2>/dev/null; do sleep 60; done
fi
if [ ! -s out/bench_sweep.json ]; then
  echo "$(stamp) campaign: the engine benchmark (benchmarks/bench_sweep.py)"
  .venv/bin/python benchmarks/bench_sweep.py --json out/bench_sweep.json || true
fi
echo "$(stamp) campaign: npam sweep $SWEEP on $WORKERS workers"
.venv/bin/npam sweep "$SWEEP" --workers "$WORKERS" --no-progress --dashboard :0
rc=$?
echo "$(stamp) campaign: sweep exit $rc"
if [ "$rc" != 0 ]; then
  .venv/bin/npam sweep "$SWEEP" --status
  exit "$rc"
fi
echo "$(stamp) campaign: npam calibrate $OUT"
.venv/bin/npam calibrate "$OUT" --workers "$WORKERS" --no-progress --dashboard :0
rc=$?
echo "$(stamp) campaign: calibrate exit $rc"
exit "$rc"
