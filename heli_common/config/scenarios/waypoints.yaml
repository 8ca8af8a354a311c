# The paper's start and wind on a waypoint route (waypoints.csv, beside this file: time-stamped
# positions and yaws, interpolated with continuous acceleration), and one scripted setpoint: at
# 65 s the reference leaves the last waypoint for (5, 5, 8) m, yaw 0.5 rad, on a smooth transition
# (trajectory_node/commanded.py has the bounds). A running graph takes the same from /heli/setpoint.
duration_s: 80.0
trajectory: {waypoints: waypoints.csv}
setpoints:
  - {t_s: 65.0, position: [5.0, 5.0, 8.0], yaw: 0.5}
