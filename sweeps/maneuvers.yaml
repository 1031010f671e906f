# The maneuver catalogue around case 1003 (motions that change in the middle of the
# run, docs/cfd.md "Maneuver cases"), into npam_ros/data/reference/maneuvers.
# Periods count strokes (psi / 2 pi).
name: maneuvers
output: ../npam_ros/data/reference
run_group: ''
section: NACA 0012
reynolds: 1000
mesh: L0
periods: 6
named: [maneuvers]
