# heli-afsmc: the servo-aware smooth laws, for actuators with the `servo` profile (scenario key
# `actuators: {profile: servo}`; heli_common/scenario.py SERVO_DEFAULTS). Use it as
# `--params config/servo.yaml`: parameters not set here keep the defaults of config/heli_afsmc.yaml.
# The sliding laws (SMC, AFSMC, ISMC) share every gain set here; their switching gains eta stay
# those of config/heli_afsmc.yaml (the bound procedure sets them, not this file). The cascaded PID
# (section pid) has no switching term and reads nothing set here: it has no smooth variant.
#
# Every value follows from the servo profile by a stated rule (not fitted to a flight):
#   tau_sum = delay + servo tau + flapping tau, the lags in series on a channel's path
#           = 0.05 + 0.02 + 0.0682 = 0.1382 s for roll and pitch (cyclic servos, then the rotor's
#             tip-path plane), 0.05 + 0.02 = 0.07 s for yaw (tail servo, no flapping).
#   Attitude (rule 1): c = k = lambda = 1 / (4 tau_sum): the loop's double pole at lambda puts its
#     crossover near 2 lambda = 1 / (2 tau_sum), where the lags cost about 0.5 rad (29 deg) of
#     phase -> roll, pitch 1.8 rad/s; yaw 3.6 rad/s. The position loop keeps config/heli_afsmc.yaml's
#     gains (the paper gives no gains; that file states the rule of each).
#   Boundary layer (rule 2, Slotine's balance): inside the layer (|S| < phi) the switching term is
#     the linear gain eta / phi, so there the smooth laws are linear controllers of S (no
#     switching); phi = max over channels of eta_SMC / k keeps it at most the linear gain k for
#     SMC (with the parameter file's etas), and ISMC takes SMC's layer: position 13.6 / 2.0 = 6.8, attitude
#     18.0 / 1.8 = 10, 9.0 / 3.6 = 2.5 -> phi = 10 (two significant digits).
#   Adaptation (rule 3): f_hat = theta^T xi integrates S with a gain (1/rho) sum(xi^2) <= 1/rho, so
#     with the reaching gain k the sliding variable obeys S'' + k S' + (1/rho) sum(xi^2) S = ...;
#     1/rho = k^2 / 4 keeps that loop at least critically damped -> position 2.0^2 / 4 = 1.0,
#     attitude 1.8^2 / 4 = 0.81 (one gain for the three angles: the smallest k).
#   Windup guard (rule 4): on (afsmc.freeze_outside_domain; heli_controller_node/sliding.py AFSMC).
#   ISMC's integral (rule 5): the parameter file's rule c_i = c^2 / 4 (critically damped on S = 0) on
#     the attitude c of rule 1 -> roll, pitch 1.8^2 / 4 = 0.81, yaw 3.6^2 / 4 = 3.24 -> 3.2; the
#     position c, and so c_i_position, stay the parameter file's.
# The fuzzy sets' domain edges move with c (|S| <= max|e_dot centre| + c max|e centre|).

heli_controller_node:
  ros__parameters:
    shared:
      c_attitude: [1.8, 1.8, 3.6]
      k_attitude: [1.8, 1.8, 3.6]
    smc:
      boundary_layer: 10.0
    ismc:
      boundary_layer: 10.0
      c_i_attitude: [0.81, 0.81, 3.2]
    afsmc:
      boundary_layer: 10.0
      gain_position: 1.0
      gain_attitude: 0.81
      freeze_outside_domain: true
