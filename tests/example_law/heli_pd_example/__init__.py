"""A PD law for heli-afsmc, registered under the entry point group ``heli_afsmc.controllers`` as ``pd``."""

import math

import numpy as np
from numba import njit

from heli_common.paramspec import ParamSpec
from heli_controller_node.inversion import body_torques, thrust_and_attitude, wrap_angle
from heli_controller_node.law import HEAD_SIZE, ControlLaw


@njit(cache=True)
def pd_step(meas, ref, loops, params, state, outputs):
    """Position PD + acceleration feed-forward -> tilt-limited force; attitude PD -> Q."""
    kp, kd, kpa, kda, m, g, tan_tilt, ixx, iyy, izz, ixz = params[0], params[1], params[2], params[3], params[4], \
        params[5], params[6], params[7], params[8], params[9], params[10]
    a = [ref[6 + i] + kp * (ref[i] - meas[i]) + kd * (ref[3 + i] - meas[3 + i]) for i in range(3)]
    tm, phi_c, theta_c, _, _ = thrust_and_attitude(meas, ref[9], a[0], a[1], a[2], m, g, tan_tilt, outputs)
    a1 = kpa * (phi_c - meas[6]) - kda * meas[9]
    a2 = kpa * (theta_c - meas[7]) - kda * meas[10]
    a3 = kpa * wrap_angle(ref[9] - meas[8]) - kda * meas[11]
    outputs[0] = tm
    outputs[1], outputs[2], outputs[3] = body_torques(meas, a1, a2, a3, ixx, iyy, izz, ixz)


class PD(ControlLaw):
    """PD on position and attitude, through the project's nominal inversion."""

    name = "pd"
    SPECS = (ParamSpec("pd.kp", "float", 1.0, "Position P, 1/s^2", 0.0, 1e3),
             ParamSpec("pd.kd", "float", 1.8, "Position D, 1/s", 0.0, 1e3),
             ParamSpec("pd.kp_attitude", "float", 100.0, "Attitude P, 1/s^2", 0.0, 1e5),
             ParamSpec("pd.kd_attitude", "float", 18.0, "Attitude D, 1/s", 0.0, 1e3))
    kernel = pd_step

    def setup(self, config):
        s, p = config.sections["pd"], self.params
        law = np.array([s["kp"], s["kd"], s["kp_attitude"], s["kd_attitude"], p.m, p.g,
                        math.tan(math.radians(config.tilt_max_deg)), p.Ixx, p.Iyy, p.Izz, p.Ixz])
        return law, np.zeros(0), np.zeros(HEAD_SIZE)  # params, state (none), outputs
