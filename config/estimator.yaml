# npam_ros estimator defaults: the physical scale of the bundled bags.
#
# 30 mm chord, 0.1 m span, U_inf = 0.5 m/s in air (rho = 1.2 kg/m^3,
# nu = 1.5e-5 m^2/s): Re = U c / nu = 1000.  Nominal motion = thesis case 1003
# (theta_m = 10 deg, theta0 = 30 deg, phi = 90 deg) with h0/c = 1 (h0 = 0.03 m)
# and k = 1.41 -> f = k U / (2 pi c) = 3.740 Hz.
#
# Units: lengths m, speeds m/s, angles rad, times s, forces N.  The node loads
# this file when started without --params-file (installed copy:
# share/npam_ros/config/estimator.yaml); every value equals the built-in default
# (npam_ros/estimator_core.py: PARAMETERS).  "/**" matches any node name.
/**:
  ros__parameters:
    # geometry and flow
    chord: 0.03                     # airfoil chord c [m]
    span: 0.1                       # span b the force is reported for [m]
    pivot: 0.25                     # pitch axis, fraction of chord from the LE (extended model only)
    rho: 1.2                        # fluid density [kg/m^3]
    u_inf: 0.5                      # free-stream speed [m/s]
    u_inf_source: parameter         # parameter | topic (std_msgs/Float64 on u_inf)
    u_inf_timeout: 1.0              # topic value older than this -> use u_inf [s]
    # model
    model: npam                     # npam (thesis NPAM) | extended (docs/extended_model.md) | vortex (docs/vortex_model.md)
    option: 2                       # induced velocity: 1 (mean forces in) | 2 (iterate)
    extended_file: ''               # extended-model JSON; '' = shipped fit (model extended, vortex)
    vortex_file: ''                 # vortex-model JSON; '' = shipped choice (model vortex)
    kinematic_viscosity: 1.5e-5     # nu [m^2/s]: Re = U_inf c / nu (model vortex; air: 1.5e-5)
    e_model: constant               # constant | parabolic
    coefficient_source: case        # case | explicit | table
    case: '1003'                    # thesis case for coefficient_source = case
    cl_pos: 1.5176                  # explicit constants (defaults: case 1003)
    cl_neg: -0.4222
    k1: 0.0788
    k2: 3.064
    cd_pos: 0.8595
    cd_neg: 0.2307
    tolerance: 1.0e-8               # Option 2 tolerance on the mean forces (nondimensional)
    max_iterations: 200             # Option 2 iteration limit
    # Option 1 input mean forces [N], wing frame (x forward: thrust > 0; z up).
    # Default: the Option 2 self-consistent means of the nominal case at this scale.
    mean_force_x: 0.00017911564
    mean_force_z: 0.00048661142
    # nominal kinematics, used before the first complete period
    nominal_h0: 0.03                # [m]
    nominal_frequency: 3.740        # [Hz]
    nominal_theta_m: 0.17453292519943295   # 10 deg [rad]
    nominal_theta0: 0.5235987755982988     # 30 deg [rad]
    nominal_phi: 1.5707963267948966        # 90 deg [rad]
    beta: 0.0                       # stroke-plane tilt [rad]
    # stream handling
    pairing_tolerance: 0.002        # pitch neighbour within this of the plunge stamp [s]
    reversal_hysteresis: 0.01       # plunge-velocity band of a reversal [m/s]
    update_delay: 0.05              # stroke-end update applies this much later (stamp) [s]
    max_rel_rms: 0.1                # validity threshold of the identification fit
    frame_id: wing                  # REP-103: x forward, y left, z up
    # start-up only (read-only)
    plunge_joint: plunge
    pitch_joint: pitch
    use_joint_states: false         # true: both joints on joint_states
    qos_depth: 1000                 # state subscriptions: 1 s at 1 kHz
    qos_reliability: best_effort    # best_effort (matches any publisher) | reliable
    update_worker: process          # stroke updates in: process | thread | inline
    diagnostics_period: 1.0         # heartbeat period [s]
