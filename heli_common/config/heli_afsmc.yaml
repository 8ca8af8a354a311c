# heli-afsmc: the one parameter file. Every node loads its own section as ROS parameters
# (`--ros-args --params-file config/heli_afsmc.yaml`); the offline engine reads the same values.
# Units are SI (m, s, rad, N, N m). Vectors of 3 are per axis [x, y, z] for the position loop and
# per Euler angle [phi (roll), theta (pitch), psi (yaw)] for the attitude loop.
#
# Design choices (the paper gives none of these; see README "Design choices"):
# - "Shared" gains (c, k, command filter, rates, tilt limit) are identical for SMC and AFSMC.
# - The switching gain eta is NOT shared; each follows its own stability condition. Along a flight
#   S_dot = -k S - eta sw(S) - rho - d (d the wind, |d| <= D), and L = S^2 / 2 decreases on average
#   where LP(-sign(S) rho) <= eta - D, LP a 5 Hz zero-phase low-pass:
#     SMC   (3.35-3.37): rho = f - f_nominal with the cascade and saturation residuals
#     AFSMC (3.48):      rho = theta-tilde^T xi + eps, what the current f_hat leaves (not the
#                        paper's eps at the optimal weights), with the same residuals
#   D bounds the wind (5.50): 1 m/s^2 on x, y, z and 0 on the attitude channels.
#   `heli-afsmc bounds` checks them, `heli-afsmc bounds --design` sets them
#   (heli_afsmc/analysis/bounds.py): every plant of the design class (nominal, and m and the
#   rotor thrust coefficients at +-20 % (shared.design_uncertainty), alone and jointly: 9 plants)
#   is flown by the controller with its own eta; rho is reconstructed from each flight's sliding
#   variables, and the bound is max over t >= 15 s of LP(-sign(S) (rho - clip)), low-passed over
#   the whole record, clip the tilt limiter's share on x, y (it grows with eta: with it no eta
#   meets the condition; `bounds` prints it beside). Rule: eta = ceil(1.1 (bound + D), 0.1),
#   iterated from eta = ceil(1.1 D, 0.1) to a fixed point, never lowering a channel. SMC's values
#   are that fixed point (10 rounds); AFSMC's had not settled after 12 (z and theta still rising
#   by 0.1-0.7 per round): its values are the last eta flown, at which every channel meets
#   eta >= bound + D. At these gains both laws keep the desired force on the 35 deg tilt limit on
#   nearly every tick after 15 s (`bounds` warns). `heli-afsmc bounds --json F` shows each margin.

/**:
  ros__parameters:
    use_sim_time: true           # every node runs on the plant's /clock (the plant owns time)
    start_type_description_service: false  # not needed by the graph; one wait-set entity less per node
    # Simulation rates, Hz. physics_hz must be a multiple of control_hz, and control_hz a
    # multiple of approximation_hz and adaptation_hz (all loops tick on the control grid).
    rates:
      physics_hz: 1000
      control_hz: 500
      approximation_hz: 250
      adaptation_hz: 100

heli_controller_node:
  ros__parameters:
    controller: afsmc            # a registered law: afsmc | smc | ismc | pid | one a package registers (README "Controllers")
    state_input: plant           # the state the law reads: plant (/heli/pose, /heli/twist) | estimate (/heli/estimate/*; the graph engines set it with a sensor suite)
    compensation:
      delay_s: 0.0               # actuator transport delay the predictor looks ahead over, s (0: off, the paper; heli-afsmc design sets it from a profile)
      flapping_tau_s: 0.0        # flapping lag whose rate damping the command adds back, s (0: off, the paper)
    shared:
      c_position: [1.5, 1.5, 1.5]      # sliding-surface slope c of S = e_dot + c e, 1/s
      k_position: [2.0, 2.0, 2.0]      # linear reaching gain k (k S beside eta sign S), 1/s
      c_attitude: [15.0, 15.0, 10.0]   # 1/s
      k_attitude: [20.0, 20.0, 10.0]   # 1/s
      filter_omega: 30.0               # desired-attitude command filter triple pole, rad/s
      tilt_max_deg: 35.0               # bound on the desired thrust tilt from vertical, deg
      design_uncertainty: 0.2          # +- relative parameter uncertainty the SMC bound covers
      disturbance_bound: [1.0, 1.0, 1.0]  # D of (3.29), m/s^2, from eq (5.50)
    smc:
      eta_position: [11.0, 13.6, 11.6]  # m/s^2: the rule's fixed point, >= 1.1 (bound + D)
      eta_attitude: [18.0, 12.9, 9.0]   # rad/s^2 (D = 0 on attitude)
      boundary_layer: 0.0              # 0: sign(S); > 0: sat(S / boundary_layer)
    afsmc:
      eta_position: [10.1, 14.6, 5.7]   # m/s^2: the rule's last round (not settled) before d582dbe; at d582dbe `bounds` finds
      eta_attitude: [16.0, 12.0, 2.4]   # rad/s^2: eta >= bound + D on every channel, below the 10 % margin on z, theta (README "Switching gains")
      boundary_layer: 0.0
      gain_position: 60.0              # adaptation gain 1/rho of theta_dot = -(1/rho) S xi
                                       # (30-100 measured good here; 300 oscillates on x, y)
      gain_attitude: 300.0
      theta_max_position: 8.0          # projection bound on each weight, m/s^2
      theta_max_attitude: 30.0         # rad/s^2
      # Robust modifications of the adaptive law, off (0) in the paper's flight (heli_controller_node/kernel.py):
      sigma_modification: 0.0          # leakage sigma, 1/s: theta_dot = -(1/rho) S xi - sigma theta
      dead_zone_position: 0.0          # no learning while |S| <= this, m/s
      dead_zone_attitude: 0.0          # rad/s
      # Windup guard, off (the paper's law): hold a channel's weights while |S| is beyond the edge of
      # its fuzzy domain, max|e_dot centre| + c max|e centre| (sliding.AFSMC). On in config/servo.yaml.
      freeze_outside_domain: false
    ismc:                              # integral SMC: S = e_dot + c e + c_i int(e), int(e) started so that S(0) = 0
      eta_position: [10.8, 13.5, 11.4]  # m/s^2: the rule above, as for SMC and AFSMC (`heli-afsmc bounds --design`,
      eta_attitude: [18.2, 12.3, 8.0]   # rad/s^2: make gains): its fixed point (10 rounds), every channel at eta >= bound + D
      boundary_layer: 0.0              # as SMC's: 0: sign(S); > 0: sat(S / boundary_layer)
      c_i_position: [0.5625, 0.5625, 0.5625]  # 1/s^2, rule c_i = c^2 / 4 (c = shared.c_position 1.5): on S = 0,
                                       # e_dd + c e_dot + c_i e = 0 is critically damped, double pole at -c/2
      c_i_attitude: [56.25, 56.25, 25.0]      # 1/s^2, the same rule on shared.c_attitude [15, 15, 10]
    pid:                               # cascaded PID, ArduPilot-like (heli_controller_node/pid.py). Rule: the nominal
      # inversion makes each loop an integrator (m V_dot = F, J omega_dot = Q - omega x J omega, Table 2's m and J),
      # so a P gain is that loop's bandwidth w (rad/s); each inner loop is at least 3x its outer loop; the outer
      # loops take the sliding laws' shared slopes; a PI's zero sits a decade below its bandwidth (ki = w^2 / 10);
      # D = 0 (an integrator plant needs none, the feed-forwards carry the derivatives).
      kp_position: [1.5, 1.5, 1.5]     # w_pos = shared.c_position 1.5 rad/s
      kp_velocity: [4.5, 4.5, 4.5]     # w_vel = 3 w_pos
      ki_velocity: [2.025, 2.025, 2.025]  # w_vel^2 / 10
      imax_velocity: [3.43, 3.43, 1.96]   # m/s^2: x, y half the acceleration the tilt limit allows, g tan(35 deg) / 2;
                                       # z 0.2 g. Anti-windup beside the bound: x, y hold while tilt limited, z while floored
      kp_angle: [15.0, 15.0, 10.0]     # w_ang = shared.c_attitude [15, 15, 10] rad/s (>= 3 w_vel = 13.5)
      kp_rate: [45.0, 45.0, 30.0]      # w_rate = 3 w_ang
      ki_rate: [202.5, 202.5, 90.0]    # w_rate^2 / 10
      imax_rate: [45.0, 45.0, 30.0]    # rad/s^2: w_rate x 1 rad/s, the correction of a 1 rad/s rate error
    fuzzy:                             # 5 Gaussian sets per input, 25 rules per channel
      position_e_centers: [-1.0, -0.5, 0.0, 0.5, 1.0]        # m
      position_e_sigma: 0.25
      position_edot_centers: [-2.0, -1.0, 0.0, 1.0, 2.0]     # m/s
      position_edot_sigma: 0.5
      attitude_e_centers: [-0.2, -0.1, 0.0, 0.1, 0.2]        # rad
      attitude_e_sigma: 0.05
      attitude_edot_centers: [-1.0, -0.5, 0.0, 0.5, 1.0]     # rad/s
      attitude_edot_sigma: 0.25

heli_sim_node:
  ros__parameters:
    use_sim_time: false          # the plant publishes /clock from its own integer step count
    pace: 0.0                    # 0: lockstep (as fast as the graph allows); > 0: wall-clock paced, 1.0 = real time
    lockstep_timeout_s: 10.0     # wall seconds without an actuator command before a lockstep flight stops with an error
    start_timeout_s: 30.0        # wall seconds to wait for the graph's subscribers before the first step
    min_state_subscribers: 1     # subscribers of /heli/pose required before the first step (controller [+ recorder])
    require_subscribers: ""      # further start condition, "/topic=count,/topic=count": readers matched by the topic's writers, as each node announces them (the graph engines fill it in)
    wait_for_recorder: false     # start only once heli_bag_recorder announces (latched) that it has every topic
    start_settle_s: 0.3          # wall seconds to wait after the start condition holds (endpoint matching)
    retry_s: 1.0                 # wall seconds before re-publishing an unanswered step (lost-message recovery)
    stale_hold_s: 0.02           # paced: the last command is held; warned about once it is this old (sim s)
    stale_trim_s: 0.05           # paced: sim s without a command -> the full plant's hover trim (open loop)
    max_command_age_s: 0.1       # paced: commands older than this (sim s) are dropped, never applied
    # The scenario (scenario.*, plant_scale.*, actuators.*) comes from the flight's own params file
    # (heli_afsmc/engines/graph.py writes it from the scenario). actuators.profile ideal (the paper),
    # ardupilot_sitl, digital_servo or the legacy servo; each profile's figures are cited in
    # heli_common/scenario.py (ARDUPILOT_SITL, DIGITAL_SERVO, SERVO_DEFAULTS): ArduPilot TradHeli
    # SITL's 50 ms delay as its whole actuator lag and its flapping tau 0.068232 s; a digital servo's
    # 3 ms frame, 20 ms lag (an assumption) and transit per 60 deg; ranges in thrust and moment terms
    # around the hover trim (main thrust 0 to 2 g, tail thrust the trim +- the SITL's yaw authority,
    # flaps +-10 deg) mapped onto the model's units by the rotor maps. ROS parameters are finite:
    # rate_limit 0 and range bounds at +-1e6 mean none.

heli_bag_recorder:
  ros__parameters:
    output: "flight.mcap"        # bag file to write
    flush_interval_s: 1.0        # sim seconds between chunk flushes (crash safety: at most this much is lost on SIGKILL)
    writer_thread: false         # write on a thread of its own (slower here: the writing holds the GIL the executor thread needs)
    flight_info: ""              # YAML describing the flight (controller, scenario), stored in the bag (engines fill it in)
    end_s: 0.0                   # sim time of the final state: commands stamped from it on are not recorded (engines fill it in; 0: all)
    done_file: ""                # with end_s: written once the flight's last messages are taken (the processes engine waits for it)

heli_inverter_node:
  ros__parameters:
    # Actuator limits [min, max], rad: commands beyond are clamped, flagged and counted.
    # Wide: far outside any servo's travel (the paper's model asks a tail collective near 3 rad at
    # hover). Whether a flight reaches them is counted (actuator_clamps), not assumed.
    limits:
      theta_m: [-1.0, 2.0]
      theta_t: [-10.0, 10.0]
      a_s: [-1.5, 1.5]
      b_s: [-1.5, 1.5]
    # The lead through the modelled servo and flapping lags (heli_inverter_node/lead.py): off in the
    # paper's scenario; heli-afsmc design sets it from an actuator profile, with the limits as its range.
    lead:
      enabled: false
      tau_s: [0.0, 0.0, 0.0, 0.0]      # servo lag per actuator [theta_m, theta_t, a_s, b_s], s
      rate_limit: [0.0, 0.0, 0.0, 0.0] # servo rate limit per actuator, rad/s (0: none)
      flapping_tau_s: 0.0              # tip-path plane lag behind the cyclic servos, s
      tc_fraction: 0.5                 # the led chain follows with this fraction of its time constants
