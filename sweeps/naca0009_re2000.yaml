# A second wing: the NACA 0009 at Re 2000 (docs/cfd.md "Sweeps").  Eight flapping
# cases of a Latin-hypercube design over the envelope of the NACA 0012 data, case
# 1003's kinematics for comparison, the runs at rest that measure the vortex model's
# viscous constants, and a mesh study (L0 against L1 on r1003: the boundary layer is
# thinner at Re 2000).  `npam calibrate sweeps/naca0009_re2000` fits the models to it.
name: naca0009-re2000
description: NACA 0009 at Re 2000, LHS design over k, h0/c, theta0, theta_m, phi
output: naca0009_re2000
section: NACA 0009
reynolds: 2000
pivot: 0.25
mesh: L0
# Three periods, the last two phase-averaged (the first, the start from rest, never is):
# on the NACA 0012 (case 1003, L0) the mean Fz of periods 2-3 is 3.5 % below that of
# periods 2-6 and the mean Fx 1.3 % above it (npam_ros/data/reference/1003.json).
periods: 3
cases:
  - {name: r1003, k: 1.41, h0: 1.0, theta0_deg: 30, theta_m_deg: 10, phi_deg: 90}
design:
  method: lhs
  n: 8
  seed: 19
  prefix: d
  ranges:
    k: [0.8, 1.41]
    h0: [0.5, 1.0]
    theta0_deg: [20, 30]
    theta_m_deg: [0, 20]
    phi_deg: [30, 130]
rest:
  incidences_deg: [0, 5]
  periods: 4
mesh_study:            # L1 against L0 over the second period (both runs' common window)
  levels: [L1]
  cases: [r1003]
  periods: 2
