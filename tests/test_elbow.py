import numpy as np
import pytest

from drake_grasp import DegenerateArmError, elbow_elevation
from drake_grasp.elbow import elbow_on_circle

S = np.zeros(3)
W = np.array([0.5, 0.0, 0.0])  # wrist straight ahead (x) of the shoulder


@pytest.mark.parametrize(
    ("elbow", "expected_deg"),
    [
        ((0.25, 0.0, -0.1), 0.0),  # hanging below the S-W line
        ((0.25, 0.0, 0.1), 180.0),  # straight up
        ((0.25, 0.1, 0.0), 90.0),  # sideways to +y: n . (u x v) = x . (-z x y) = +1
        ((0.25, -0.1, 0.0), -90.0),
        ((0.25, 0.1, -0.1), 45.0),
    ],
)
def test_elevation_of_hand_built_points(elbow, expected_deg):
    e = elbow_elevation(S, np.array(elbow), W)
    assert e.signed_deg == pytest.approx(expected_deg, abs=1e-9)
    assert e.unsigned_deg == pytest.approx(abs(expected_deg), abs=1e-9)


def test_sign_flips_with_the_side():
    left = elbow_elevation(S, [0.2, 0.05, -0.05], W)
    right = elbow_elevation(S, [0.2, -0.05, -0.05], W)
    assert left.signed == pytest.approx(-right.signed)
    assert left.unsigned == pytest.approx(right.unsigned)


def test_vertical_shoulder_wrist_line_raises():
    with pytest.raises(DegenerateArmError, match="vertical"):
        elbow_elevation(S, [0.1, 0, -0.2], [0, 0, -0.5])


def test_straight_arm_raises():
    with pytest.raises(DegenerateArmError, match="straight"):
        elbow_elevation(S, [0.25, 0, 0], W)


def test_circle_is_the_inverse():
    for phi in np.linspace(-3.0, 3.0, 7):
        e = elbow_on_circle(S, [0.3, 0.2, -0.2], phi, 0.3, 0.28)
        assert np.linalg.norm(e - S) == pytest.approx(0.3)
        assert np.linalg.norm(e - [0.3, 0.2, -0.2]) == pytest.approx(0.28)
        assert elbow_elevation(S, e, [0.3, 0.2, -0.2]).signed == pytest.approx(phi)
