# The paper's scenario on a class of digital helicopter servos: a 333 Hz frame (3 ms), a 20 ms
# small-signal lag, 0.08 s/60 deg cyclic and collective servos and a 0.04 s/60 deg tail servo, the
# main rotor's flapping (lagging the body rate), and limits set in thrust and moment terms around
# the hover trim. Every figure, and which are stated assumptions, is in heli_common/scenario.py
# (DIGITAL_SERVO).
actuators:
  profile: digital_servo
