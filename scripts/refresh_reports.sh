#!/usr/bin/env bash
# Regenerate everything derived from the OpenFOAM reference data and the parameter table,
# after new cases land or a model changes: the thesis-tables report, the CFD status section,
# the extended- and vortex-model tables, figures and shipped constants, the moment and
# maneuver reports (and the moment constants), the bundled bags,
# config/estimator.yaml and the figures the README quotes.  Then review `git diff` and commit.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-57}"
NPAM=.venv/bin/npam
export WM_PROJECT_DIR="${WM_PROJECT_DIR:-/usr/share/openfoam}"
# rewrite every finished run's CSV/JSON with the current post-processing (e.g. new columns):
# the database (the 18 cases, the runs at rest, the off-grid runs, the L1 study of 1003 and
# 2000), the other L1 runs (the maneuver k-thm-down among them), the maneuvers and the
# periodic runs at their settings
$NPAM sweep sweeps/naca0012_re1000.yaml --postprocess-only --no-progress \
    | grep -v 'not finished' || true
$NPAM study cfd --cases 0004 0005 1005 2002 1003-a20 1003-h0.5 k-thm-down --level L1 \
    --postprocess-only --no-progress | grep -v 'not finished' || true
$NPAM study cfd --cases maneuvers --postprocess-only --no-progress | grep -v 'not finished' || true
$NPAM sweep sweeps/maneuver_settings.yaml --postprocess-only --no-progress \
    | grep -v 'not finished' || true
$NPAM report --out docs/dns_report.md --img-dir docs/img/dns
$NPAM study cfd-status --update-doc docs/cfd.md
$NPAM study extended --out docs/extended_results.md --img docs/img/extended \
    --write-constants npam_ros/data/extended_constants.json
$NPAM study vortex --out docs/vortex_results.md --img docs/img/vortex \
    --write-constants npam_ros/data/vortex_constants.json --jobs 2   # ~18 min from an empty cache
$NPAM study moment --out docs/moment_results.md --img docs/img/moment --jobs 2 \
    --write-constants npam_ros/data/extended_constants.json \
    --write-npam-cop npam_ros/data/npam_cop_constants.csv \
    --write-vortex-moment npam_ros/data/vortex_constants.json \
    --write-vortex-power npam_ros/data/vortex_power.json   # uses the vortex study's cache
$NPAM study maneuvers --out docs/maneuver_results.md --img docs/img/maneuvers \
    --march-windows 1,2,3,4,5,7,9,12,16 --march-periods 1,2,3,4,5 \
    --samples-per-period 67,33,17   # a few minutes
$NPAM params-file --out config/estimator.yaml
# prints the L1-against-L0 table that docs/cfd.md ("Choice of the base level") quotes
.venv/bin/python scripts/mesh_check.py
.venv/bin/python scripts/make_bags.py     # every bundled bag (bags/*.mcap) and bags/README.md
# the figures README.md, bags/README.md and docs/{extended_model,vortex_model,ros_interface}.md
# quote (markers), from the reports above, npam predict and replays of the bags over loopback
# DDS (a few minutes)
.venv/bin/python scripts/readme_figures.py --replays
