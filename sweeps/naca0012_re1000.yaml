# The shipped NACA 0012 reference database (npam_ros/data/reference, docs/cfd.md):
# the 18 cases of the thesis's table 3.1, the runs at rest the vortex model's
# viscous constants come from, the three off-grid validation runs and the L1
# mesh study of cases 1003 and 2000.  `npam sweep sweeps/naca0012_re1000.yaml`
# regenerates it (finished results are skipped; --postprocess-only rewrites them
# from the run directories; 8.2 core-hours from scratch, as their JSONs record).
name: naca0012-re1000
description: NACA 0012 at Re 1000, the thesis's grid (k 1.41, h0/c 1, theta0 30 deg)
output: ../npam_ros/data/reference
run_group: ''            # run directories $NPAM_RUNS/<level>/<case>, as the database always had
section: NACA 0012
reynolds: 1000
pivot: 0.25
mesh: L0
periods: 6
named: [all, 1003-k0.8, 1003-h0.5, 1003-a20]
rest:
  incidences_deg: [0, 5, 20, 40]
  periods: 4
mesh_study:
  levels: [L1]
  cases: ['1003', '2000']
