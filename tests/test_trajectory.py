"""Figure-8 reference (5.49): analytic derivatives, the 10 s kink, hover."""

import math

import numpy as np
import pytest

from trajectory_node.reference import Figure8, Hover, make_trajectory


@pytest.mark.parametrize("t", [0.0, 3.0, 9.9, 10.1, 17.3, 45.0, 119.0])
def test_derivatives_match_finite_differences(t):
    f = Figure8()
    h = 1e-5
    r = f(t)
    # Central differences: O(h^2) error ~1e-9 for these O(1) signals.
    np.testing.assert_allclose(r.velocity, (f(t + h).position - f(t - h).position) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(r.acceleration, (f(t + h).velocity - f(t - h).velocity) / (2 * h), atol=1e-6)


def test_path_is_continuous_but_velocity_steps_at_10s():
    f = Figure8()
    a, b = f(10.0 - 1e-9), f(10.0 + 1e-9)
    np.testing.assert_allclose(a.position, b.position, atol=1e-7)
    assert b.velocity[1] - a.velocity[1] == pytest.approx(40 * math.pi / 23, rel=1e-6)
    assert f(0.0).velocity[2] == pytest.approx(3.0)
    np.testing.assert_allclose(f(0.0).position, [0, 0, 0])


def test_vectorised_equals_scalar():
    f = Figure8()
    t = np.linspace(0, 120, 57)
    r = f(t)
    for i in (0, 20, 56):
        np.testing.assert_allclose(r.position[:, i], f(t[i]).position)


def test_the_figure8_is_the_c_librarys_exp_sin_and_cos_to_the_bit():
    """The reference is computed with :mod:`math` (libm), element by element, never numpy's own
    SIMD exp/sin/cos, which numpy picks by CPU (on AVX-512 they differ from libm's in the last bit
    for a few per cent of arguments, and with them every flight's figures). Exact: the same
    function of the same double, at every tick of the paper's 120 s flight."""
    f = Figure8()
    t = np.linspace(0.0, 120.0, 60001)
    r = f(t)
    wx, wy = 2.0 * math.pi / 23.0, 4.0 * math.pi / 23.0
    tau = [max(ti - 10.0, 0.0) for ti in t.tolist()]
    on = [1.0 if ti > 10.0 else 0.0 for ti in t.tolist()]
    assert r.position[0].tolist() == [o * 20.0 * (1.0 - math.cos(wx * s)) for o, s in zip(on, tau)]
    assert r.position[1].tolist() == [o * 10.0 * math.sin(wy * s) for o, s in zip(on, tau)]
    assert r.position[2].tolist() == [10.0 * (1.0 - math.exp(-0.3 * ti)) for ti in t.tolist()]
    for i in range(0, t.size, 4999):  # the graph's per-tick call has the offline array's bits
        assert f(float(t[i])).position.tolist() == r.position[:, i].tolist()


def test_hover_and_factory():
    r = Hover((1, 2, 3))(np.array([0.0, 5.0]))
    np.testing.assert_allclose(r.position[:, 1], [1, 2, 3])
    assert not r.velocity.any()
    with pytest.raises(ValueError, match="unknown"):
        make_trajectory("circle")


def test_soak_cycles_hover_and_two_figure8_loops():
    from trajectory_node.reference import Soak

    s = Soak()
    t = np.linspace(0, 400, 400001)
    r = s(t)
    # Continuous position (two 0.1 ms-apart samples differ by at most v_max * dt).
    assert np.abs(np.diff(r.position, axis=1)).max() < 6.0 * 1e-3
    hover = (t > 10) & (np.mod(t - 10, 76.0) < 30.0)
    assert np.abs(r.position[:2, hover]).max() == 0.0 and np.abs(r.velocity[:2, hover]).max() == 0.0
    np.testing.assert_allclose(s(50.0).position[:2], Figure8()(10.0 + 10.0).position[:2])  # 10 s into the loops
    for tt in (45.0, 87.0, 200.0):
        h = 1e-5
        np.testing.assert_allclose(s(tt).velocity, (s(tt + h).position - s(tt - h).position) / (2 * h), atol=1e-6)
