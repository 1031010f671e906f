# Periodic runs at the settings the combined change k-thm-down passes through
# (k 1.41 -> 1.10 and theta_m 10 -> 0 deg together, h0/c 1, theta0 30 deg,
# phi 90 deg): a quarter, half, three quarters and all of the way.  They
# measure how accurate a model is at each setting held steady, so that the
# strokes during a change can be judged against the settings they are flown
# at (docs/maneuver_results.md, "The settings the change passes through").
# The start setting is case 1003 of the database.
name: maneuver-settings
description: periodic runs at the settings of the k-thm-down maneuver
output: ../npam_ros/data/reference/settings
run_group: settings
section: NACA 0012
reynolds: 1000
pivot: 0.25
mesh: L0
# Six periods, as the maneuvers and the database: a run is scored as a
# maneuver is, on its strokes after the first period.
periods: 6
# Listed in the order they are run: the middle and the end first.
cases:
  - {name: kthm-50, k: 1.255, h0: 1.0, theta0_deg: 30, theta_m_deg: 5, phi_deg: 90}
  - {name: kthm-100, k: 1.10, h0: 1.0, theta0_deg: 30, theta_m_deg: 0, phi_deg: 90}
  - {name: kthm-25, k: 1.3325, h0: 1.0, theta0_deg: 30, theta_m_deg: 7.5, phi_deg: 90}
  - {name: kthm-75, k: 1.1775, h0: 1.0, theta0_deg: 30, theta_m_deg: 2.5, phi_deg: 90}
