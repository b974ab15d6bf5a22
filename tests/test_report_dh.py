"""The report's DH model (Table 1, appendix 1.1-1.2) against its closed form and our profile's FK."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from armscript.robot import load_robot

ROBOT = load_robot()
D0, A1, A2, A3 = 76.5, math.hypot(24, 128), 124.0, 126.0
ALPHA0 = math.atan2(128, 24)


def dh_product(t0, t1, t2, t3):
    """M0 M1 M2 M3 M4 as written in the report's appendix 1.1."""
    c, s = math.cos, math.sin
    m0 = np.array([[c(t0), -s(t0), 0, 0], [s(t0), c(t0), 0, 0], [0, 0, 1, D0], [0, 0, 0, 1]])
    m1 = np.array([[c(t1), -s(t1), 0, 0], [0, 0, -1, 0], [s(t1), c(t1), 0, 0], [0, 0, 0, 1]])
    m2 = np.array([[c(t2), -s(t2), 0, A1], [s(t2), c(t2), 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    m3 = np.array([[c(t3), -s(t3), 0, A2], [s(t3), c(t3), 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    m4 = np.array([[1, 0, 0, A3], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    return m0 @ m1 @ m2 @ m3 @ m4


def closed_form(t0, t1, t2, t3):
    """The report's equations (1)-(3)."""
    c, s = math.cos, math.sin
    reach = c(t1 + t2 + t3) * A3 + c(t1 + t2) * A2 + c(t1) * A1
    return np.array([c(t0) * reach, s(t0) * reach,
                     s(t1 + t2 + t3) * A3 + s(t1 + t2) * A2 + s(t1) * A1 + D0])


angles = st.floats(-math.pi, math.pi)


@settings(max_examples=200, deadline=None)
@given(angles, angles, angles, angles)
def test_equations_1_to_3_agree_with_the_dh_matrix_product(t0, t1, t2, t3):
    np.testing.assert_allclose(dh_product(t0, t1, t2, t3)[:3, 3], closed_form(t0, t1, t2, t3), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(angles, angles, angles, angles)
def test_report_dh_angles_map_onto_the_profile_convention(t0, t1, t2, t3):
    # docs/kinematics.md: q1 = theta0, q2 = alpha0 - theta1, q3 = -alpha0 - theta2, q4 = -theta3
    q = np.array([[t0, ALPHA0 - t1, -ALPHA0 - t2, -t3]])
    pos, pitch = ROBOT.fk(q)
    np.testing.assert_allclose(pos[0], dh_product(t0, t1, t2, t3)[:3, 3], atol=1e-9)
    assert math.remainder(math.radians(pitch[0]) - (t1 + t2 + t3), 2 * math.pi) == pytest_approx0()


def pytest_approx0():
    import pytest

    return pytest.approx(0, abs=1e-9)
