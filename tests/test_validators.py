"""The decoders' checks: a good message in one pass, a bad one refused naming its first bad field."""

import math

import numpy as np
import pytest

from heli_common.ros import cdr, messages
from heli_common.ros.topics import BODY_FRAME, WORLD_FRAME
from heli_common.validation import (
    ACCEL_MAX_M_S2,
    ACTUATOR_MAX_RAD,
    POSITION_MAX_M,
    RATE_MAX_RAD_S,
    THRUST_MAX_N,
    TORQUE_MAX_NM,
    VELOCITY_MAX_M_S,
    BadMessageError,
)

Q = (0.0, 0.0, math.sin(0.25), math.cos(0.25))  # a unit quaternion: yaw 0.5 rad
# (decoder, frame, good values, field names, bound of each value; None: the quaternion's own rule)
CASES = [
    (messages.pose_values, WORLD_FRAME, (1.0, -2.0, 3.0, *Q), ["pose.position.x", "pose.position.y", "pose.position.z",
     "pose.orientation.x", "pose.orientation.y", "pose.orientation.z", "pose.orientation.w"], [POSITION_MAX_M] * 3 + [None] * 4),
    (messages.twist_values, WORLD_FRAME, (1.0, -2.0, 3.0, 0.1, -0.2, 0.3),
     [f"twist.{p}.{n}" for p in ("linear", "angular") for n in "xyz"], [VELOCITY_MAX_M_S] * 3 + [RATE_MAX_RAD_S] * 3),
    (messages.accel_values, WORLD_FRAME, (1.0, -2.0, 3.0, 0.0, 0.0, 0.0), ["accel.linear.x", "accel.linear.y", "accel.linear.z"],
     [ACCEL_MAX_M_S2] * 3),
    (messages.wrench_values, BODY_FRAME, (0.0, 0.0, 60.0, 0.1, -0.2, 0.3),
     [None, None, "wrench.force.z", "wrench.torque.x", "wrench.torque.y", "wrench.torque.z"], [None, None, THRUST_MAX_N] + [TORQUE_MAX_NM] * 3),
]


def _values(result):
    ns, v = result
    return ns, [np.asarray(x, dtype=float).tolist() for x in (v if isinstance(v, tuple) and not isinstance(v[0], float) else (v,))]


@pytest.mark.parametrize("decode,frame,good,fields,bounds", CASES, ids=lambda c: getattr(c, "__name__", None))
def test_a_good_message_decodes_to_its_values(decode, frame, good, fields, bounds):
    ns, v = _values(decode(cdr.encode_stamped(7_000_000, frame, good)))
    assert ns == 7_000_000
    flat = [x for part in v for x in (part if isinstance(part, list) else [part])]
    if decode is messages.pose_values:
        np.testing.assert_allclose(flat[3:], [0.0, 0.0, 0.5], atol=1e-12)  # euler from the quaternion, rounding only
        assert flat[:3] == list(good[:3])
    elif decode is messages.wrench_values:
        assert flat == list(good[2:])
    else:
        assert flat == list(good[:len(flat)])


@pytest.mark.parametrize("decode,frame,good,fields,bounds", CASES, ids=lambda c: getattr(c, "__name__", None))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "beyond"])
def test_each_bad_field_is_refused_by_name(decode, frame, good, fields, bounds, bad):
    for i, (field, bound) in enumerate(zip(fields, bounds)):
        if field is None:
            continue
        value = (1.5 if bound is None else 1.5 * bound) if bad == "beyond" else bad
        values = list(good)
        values[i] = value
        with pytest.raises(BadMessageError) as err:
            decode(cdr.encode_stamped(0, frame, values))
        assert err.value.field == field


@pytest.mark.parametrize("decode,frame,good,fields,bounds", CASES[1:], ids=lambda c: getattr(c, "__name__", None))
def test_values_at_their_bound_are_taken(decode, frame, good, fields, bounds):
    values = list(good)
    for i, bound in enumerate(bounds):
        values[i] = values[i] if bound is None else bound
    decode(cdr.encode_stamped(0, frame, values))  # no BadMessageError


def test_a_quaternion_that_is_not_unit_is_refused():
    with pytest.raises(BadMessageError) as err:
        messages.pose_values(cdr.encode_stamped(0, WORLD_FRAME, (0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.5)))
    assert err.value.field == "pose.orientation"


def test_joint_states_are_read_by_name_and_checked():
    names = ("theta_m", "theta_t", "a_s", "b_s")
    assert messages.joint_values(cdr.encode_joint_state(0, "", names, [0.8, 2.9, 0.01, -0.02]))[1] == (0.8, 2.9, 0.01, -0.02)
    shuffled = cdr.encode_joint_state(0, "", names[::-1], [-0.02, 0.01, 2.9, 0.8])
    assert messages.joint_values(shuffled)[1] == (0.8, 2.9, 0.01, -0.02)
    for bad in (math.nan, math.inf, 2 * ACTUATOR_MAX_RAD):
        with pytest.raises(BadMessageError) as err:
            messages.joint_values(cdr.encode_joint_state(0, "", names, [0.8, 2.9, bad, -0.02]))
        assert err.value.field == "position[a_s]"
    with pytest.raises(BadMessageError) as err:
        messages.joint_values(cdr.encode_joint_state(0, "", names[:3], [0.8, 2.9, 0.01]))
    assert err.value.field == "name[b_s]"
