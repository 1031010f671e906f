# npam_ros estimator defaults: the physical scale of the bundled bags.
#
# 30 mm chord, 0.1 m span, U_inf = 0.5 m/s in air (rho = 1.2 kg/m^3,
# nu = 1.5e-5 m^2/s): Re = U c / nu = 1000.  Nominal motion = thesis case 1003
# (theta_m = 10 deg, theta0 = 30 deg, phi = 90 deg) with h0/c = 1 (h0 = 0.03 m)
# and k = 1.41 -> f = k U / (2 pi c) = 3.740 Hz.
#
# Units: lengths m, speeds m/s, angles rad, times s, forces N.  The node loads
# this file when started without --params-file (installed copy:
# share/npam_ros/config/estimator.yaml).  Generated from the parameter table
# (npam_ros/estimator/parameters.py: PARAMETERS) by `npam params-file`: every
# value is the built-in default.  "/**" matches any node name.
/**:
  ros__parameters:
    # airfoil chord c [m]
    chord: 0.03
    # span b the force is reported for [m]
    span: 0.1
    # pitch axis (fraction of chord from the leading edge); NPAM forces do not depend on it,
    #   the extended model's added-mass and rotational terms do; the torque is the pitching
    #   moment about it
    pivot: 0.25
    # fluid density [kg/m^3]
    rho: 1.2
    # free-stream speed used when u_inf_source is parameter, and as fallback when the u_inf
    #   topic is silent [m/s]
    u_inf: 0.5
    # where U_inf comes from: parameter | topic (std_msgs/Float64 on u_inf)
    u_inf_source: parameter
    # a u_inf topic value older than this is stale; the parameter is used instead [s]
    u_inf_timeout: 1.0
    # force model: npam (thesis NPAM, constants per coefficient_source) | extended (NPAM
    #   momentum core + added mass, rotational circulation, Wagner lag; global constants from
    #   extended_file) | vortex (extended model plus the discrete-vortex model of vortex_file:
    #   time-marched on the measured states or a periodic correction per identified motion, see
    #   vortex_path)
    model: npam
    # induced velocity from: 1 (the mean_force_* inputs) or 2 (the self-consistent iteration);
    #   NPAM Option 1/2 with model npam
    option: 2
    # extended-model file (JSON, npam_ros.models.constants); '' = the shipped fit on our
    #   OpenFOAM cases
    extended_file: ''
    # vortex-model parameters (JSON, npam_ros.models.constants); '' = the shipped choice on our
    #   OpenFOAM cases (model vortex)
    vortex_file: ''
    # how model vortex runs onboard: table (the periodic correction of the identified harmonic
    #   motion, computed in the background, added at the plunge phase) | march (the vortex
    #   model time-marched on the measured states: no periodic assumption, follows a motion
    #   that changes every stroke)
    vortex_path: march
    # vortex_path march: chords downstream beyond which vortices are frozen (they keep
    #   circulation and impulse and move with U_inf): bounds the wake and the cost per step
    march_far_wake: 8.0
    # vortex_path march: D [chords] of the wake's amalgamation: successive same-sign vortices
    #   of one edge more than 1 + D chords downstream merge (circulation and impulse kept)
    #   while they stand for at most 1 + floor((x - 1)/D) shed vortices; 0 = no merging
    march_merge_distance: 0.5
    # vortex_path march: model steps per period of the identified motion (a step at the first
    #   sample at or after each time of the schedule t0 + j T/steps: whole sample intervals, on
    #   average T/steps; with samples sparser than the steps, each step at its own time on the
    #   state interpolated between the two samples)
    march_steps_per_period: 125
    # vortex_path march: steps over which the marched correction (vortex - extended force) is
    #   averaged, newest last (a causal moving mean: the point-vortex wake's scatter averaged,
    #   the extended model's fast part kept); 1 = the newest step alone
    march_window: 4
    # vortex_path march: periods over which the marched vortex force is averaged at the same
    #   phase while the motion repeats (the point-vortex wake's scatter from period to period
    #   averaged, as the periodic table does); a period whose motion differs by more than
    #   march_repeat_tolerance, and the first period after a start, are not used; 1 = the
    #   newest period alone
    march_periods: 5
    # vortex_path march, march_periods > 1: the largest difference between the motion now and
    #   one period before, as a fraction of its amplitude in each of h, hdot, theta, thetadot,
    #   for which the earlier period is averaged in
    march_repeat_tolerance: 0.02
    # plunge and pitch accelerations of the extended model's added mass: harmonic (from the
    #   identified motion: no delay, exact for harmonic motion) | causal (backward differences
    #   of the measured rates, smoothed over two samples: any motion)
    accelerations: harmonic
    # kinematic viscosity nu of the fluid: the vortex model's skin friction uses Re = U_inf c /
    #   nu [m^2/s]
    kinematic_viscosity: 1.5e-05
    # efficiency model: constant | parabolic
    e_model: constant
    # constants from: case (named thesis case) | explicit (cl_pos..cd_neg) | table (thesis case
    #   nearest the identified theta_m, phi)
    coefficient_source: case
    # thesis case name for coefficient_source = case
    case: '1003'
    # explicit Cl for alpha_eff > 0
    cl_pos: 1.5176
    # explicit Cl for alpha_eff < 0
    cl_neg: -0.4222
    # explicit parabolic drag K1
    k1: 0.0788
    # explicit parabolic drag K2 (alpha in rad)
    k2: 3.064
    # explicit mean Cd for alpha_eff > 0
    cd_pos: 0.8595
    # explicit mean Cd for alpha_eff < 0
    cd_neg: 0.2307
    # Option 2 fixed-point tolerance on the mean forces (nondimensional)
    tolerance: 1.0e-08
    # Option 2 iteration limit
    max_iterations: 200
    # Option 1 input mean force along wing x (forward, thrust > 0); default: the Option 2 self-
    #   consistent mean of the nominal case 1003 at the default scale [N]
    mean_force_x: 0.00017911564
    # Option 1 input mean force along wing z (up); default as mean_force_x [N]
    mean_force_z: 0.00048661142
    # nominal plunge amplitude, used before the first complete period [m]
    nominal_h0: 0.03
    # nominal flapping frequency [Hz]
    nominal_frequency: 3.74
    # nominal mean pitch [rad]
    nominal_theta_m: 0.17453292519943295
    # nominal pitch amplitude [rad]
    nominal_theta0: 0.5235987755982988
    # nominal pitch phase ahead of plunge [rad]
    nominal_phi: 1.5707963267948966
    # stroke-plane tilt from vertical toward downstream [rad]
    beta: 0.0
    # largest stamp distance of a pitch sample used to interpolate the pitch at a plunge stamp
    #   [s]
    pairing_tolerance: 0.002
    # longest stretch of plunge stamps a plunge sample waits for its pitch before it is dropped
    #   as unpaired (bounds the memory when the pitch stream stops); a replay sets it longer
    #   than its bag, so that an estimator starved of CPU pairs every sample it is delivered
    #   [s]
    pairing_max_wait: 0.5
    # plunge-velocity band a reversal must cross (noise rejection) [m/s]
    reversal_hysteresis: 0.01
    # when a stroke-end update takes effect: next_stroke (at the following stroke end: the
    #   update has a whole stroke to run) | delay (update_delay after its stroke end);
    #   deterministic either way
    update_at: next_stroke
    # with update_at = delay: stamp delay after a stroke end at which the new update is applied
    #   [s]
    update_delay: 0.05
    # longest wait of the sample path for an update not yet computed at its apply point; after
    #   it the update is late (a fault), the update in use goes on and the late one applies
    #   when it is computed (a replay waits the maximum) [s]
    update_timeout: 0.05
    # largest normalised residual RMS of a valid identification
    max_rel_rms: 0.1
    # the plausibility envelope, in multiples of the configured scale: a sample with |h| > F
    #   max(nominal_h0, chord), |hdot| > F v, |theta| > pi or |thetadot| > F (2 pi
    #   nominal_frequency nominal_theta0 + v / chord) is rejected, and a wrench beyond F^2 rho
    #   v^2 chord span / 2 is not published (v = u_inf + 2 pi nominal_frequency nominal_h0, the
    #   nominal peak air speed)
    plausibility_factor: 20.0
    # frame_id of the published wrenches (REP-103: x forward, y left, z up)
    frame_id: wing
    # joint name of the plunge (prismatic, up +) in JointState (start-up only)
    plunge_joint: plunge
    # joint name of the pitch (nose up +) in JointState (start-up only)
    pitch_joint: pitch
    # take both joints from one joint_states topic instead of plunge_state and pitch_state
    #   (start-up only)
    use_joint_states: false
    # depth of the state subscriptions (1 s at 1 kHz) (start-up only)
    qos_depth: 1000
    # state subscriptions: best_effort (sensor data; matches any publisher) | reliable (start-
    #   up only)
    qos_reliability: best_effort
    # where stroke updates run: process (a worker process: no GIL shared with the sample path)
    #   | thread | inline (start-up only)
    update_worker: process
    # the heartbeat turns WARN when a state stream was never seen or is silent for longer,
    #   ERROR when state arrives but no wrench was published for longer [s]
    health_timeout: 1.0
    # period of the heartbeat diagnostics [s] (start-up only)
    diagnostics_period: 1.0
