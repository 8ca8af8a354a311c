# The paper's scenario on ArduPilot's TradHeli SITL actuators: its 50 ms servo delay as the whole
# actuator lag (no servo lag or rate limit on top), its main-rotor flapping (tau 0.068232 s, lagging
# the body rate), and limits set in thrust and moment terms around the hover trim (main thrust
# 0 to 2 g, tail thrust the trim +- the SITL's yaw authority, flaps +-10 deg). Every figure is
# cited in heli_common/scenario.py (ARDUPILOT_SITL).
actuators:
  profile: ardupilot_sitl
