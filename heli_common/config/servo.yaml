# heli-afsmc: the smooth sliding laws (SMC, AFSMC, ISMC) designed for the `servo` actuator profile
# (scenario key `actuators: {profile: servo}`, heli_common/scenario.py), written by
#   heli-afsmc design --scenario config/scenarios/servo.yaml --no-compensation --out config/servo.yaml
# (heli_afsmc/analysis/loop_design.py). A test checks that this file is what that command writes: change the
# rules or the base file, then run the command again; do not edit the numbers.
# Use it as `--params` with that scenario: parameters not set here keep the defaults of config/heli_afsmc.yaml.
# The cascaded PID (section pid) has no sliding loop and reads nothing set here.
#
# The model (loop_design's doc): per channel the achieved over the commanded acceleration G(s):
#  hold: half a control period, 1 ms at 500 Hz, on every channel;
#  delay 0.05 s; servo lags theta_m 0.02 s, theta_t 0.02 s, a_s 0.02 s, b_s 0.02 s;
#  flapping tau_f 0.0682 s with the rotor's rate damping: a = 275.9 (roll), 147.4 (pitch) 1/s^2 of flap authority at hover, a tau_f = 18.8, 10.1 1/s;
#  compensation off.
# Inside its boundary layer a law is linear, v = c e' + K S with K = k + eta / phi (ISMC adds c_i int(e),
# AFSMC's adaptation is an integral gain on S), and its open loop is L = G C / s^2. The position loop's G is the
# command filter, the closed attitude loop and the thrust tilting with the tip-path plane (x, y), or the
# collective's path (z). Required of every loop of every law at every operating point (K from k, the switching
# term saturated, to k + eta / phi; AFSMC's integral from 0 to 1/rho): closed-loop stable (Nyquist), phase margin
# >= 45 deg, gain margin >= 2 (6 dB); on x and y the crossover at most 1/3 of the attitude loop's lowest
# (roll, pitch). Above each gain: per channel the crossover range over every law and operating point, the
# smallest margins (and the law that has them), and what stops the gain one grid step higher.

heli_controller_node:
  ros__parameters:
    shared:
      # x: crossover 0.105-0.161 rad/s, phase margin 63.1 deg (afsmc), gain margin 8.89 = 19.0 dB (afsmc), separation 3.61, static error to D 221 m; next step up: y separation 2.99 < 3 at c 0.046
      # y: crossover 0.104-0.187 rad/s, phase margin 59.7 deg (afsmc), gain margin 8.71 = 18.8 dB (afsmc), separation 3.1, static error to D 188 m; next step up: y separation 2.99 < 3 at c 0.046
      # z: crossover 3.55-3.64 rad/s, phase margin 59.1 deg (ismc), gain margin 6.7 = 16.5 dB (ismc), static error to D 0.33 m; the base file's
      c_position: [0.045, 0.045, 1.5]   # 1/s, rule 2: the base's c, scaled down only as far as the margins and the separation need
      k_position: [0.06, 0.06, 2.0]   # 1/s, rule 2: k in the base's proportion to c (k / c = 1.33, 1.33, 1.33)
      # phi: crossover 0.579-0.765 rad/s, phase margin 59.3 deg (ismc), gain margin 3.02 = 9.6 dB (ismc); next step up: smc gain margin 1.95 < 2 at lambda 3.3
      # theta: crossover 0.933-0.991 rad/s, phase margin 79.5 deg (ismc), gain margin 3.05 = 9.7 dB (ismc); next step up: smc gain margin 1.95 < 2 at lambda 2.9
      # psi: crossover 5.04-5.16 rad/s, phase margin 51.7 deg (ismc), gain margin 4.63 = 13.3 dB (ismc); next step up: afsmc phase margin 44.1 deg < 45 at lambda 2.6
      c_attitude: [3.2, 2.8, 2.5]   # 1/s, rule 1: c = k = lambda, the largest on the two-digit grid that keeps the margins
      k_attitude: [3.2, 2.8, 2.5]   # 1/s, rule 1
      filter_omega: 30.0   # rad/s, the base's; the position loop's model counts the filter
    smc:
      eta_position: [11.0, 13.6, 11.6]   # m/s^2, rule 6: configured, the base parameter file's
      eta_attitude: [18.0, 12.9, 9.0]   # rad/s^2, rule 6: configured, the base parameter file's
      boundary_layer: 230.0   # rule 3: max eta / k over the channels, y's 13.6 / 0.06, rounded up; eta / phi = 0.0478, 0.0591, 0.0504, 0.0783, 0.0561, 0.0391 1/s on x, y, z, phi, theta, psi
    afsmc:
      eta_position: [10.1, 14.6, 5.7]   # m/s^2, rule 6: configured, the base parameter file's
      eta_attitude: [16.0, 12.0, 2.4]   # rad/s^2, rule 6: configured, the base parameter file's
      boundary_layer: 250.0   # rule 3: max eta / k over the channels, y's 14.6 / 0.06, rounded up; eta / phi = 0.0404, 0.0584, 0.0228, 0.064, 0.048, 0.0096 1/s on x, y, z, phi, theta, psi
      gain_position: 0.0009   # 1/rho, rule 4: k^2 / 4 on the smallest k_position, 0.06
      gain_attitude: 1.5625   # 1/rho, rule 4: k^2 / 4 on the smallest k_attitude, 2.5
      freeze_outside_domain: true   # rule 4: the windup guard, for actuators that cannot follow every command
    ismc:
      eta_position: [10.8, 13.5, 11.4]   # m/s^2, rule 6: configured, the base parameter file's
      eta_attitude: [18.2, 12.3, 8.0]   # rad/s^2, rule 6: configured, the base parameter file's
      boundary_layer: 230.0   # rule 3: max eta / k over the channels, y's 13.5 / 0.06, rounded up; eta / phi = 0.047, 0.0587, 0.0496, 0.0791, 0.0535, 0.0348 1/s on x, y, z, phi, theta, psi
      c_i_position: [0.00050625, 0.00050625, 0.5625]   # 1/s^2, rule 5: c^2 / 4 on c_position
      c_i_attitude: [2.56, 1.96, 1.5625]   # 1/s^2, rule 5: c^2 / 4 on c_attitude
