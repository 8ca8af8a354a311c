# The legacy `servo` profile (kept so that earlier results replay): the 50 ms delay, a 20 ms servo
# lag and rate limits on top (which counts ArduPilot's lag twice), ranges from the paper's
# non-physical trims, and the main rotor's flapping (0.0682 s). Prefer ardupilot_sitl.yaml or
# digital_servo.yaml; heli_common/scenario.py SERVO_DEFAULTS says what is wrong with this one.
# Fly it with the servo-aware smooth laws: --params config/servo.yaml.
actuators:
  profile: servo
