"""The elbow-down criterion: it ranks arms whose geometry fixes the elevation."""

from types import SimpleNamespace

import pytest

from drake_grasp import criteria
from drake_grasp.ranking import RankingOptions, rank, values


def test_its_value_is_the_unsigned_elevation():
    c = criteria.get("elbow_down")
    assert c.arms == "fixed" and c.unit == "deg" and c.scale == 90.0
    for phi in (0.0, 37.5, 180.0):
        assert c.value(criteria.Posture(SimpleNamespace(elbow_elevation_deg=phi), None, None)) == phi


def test_elbow_down_wins_on_a_fixed_arm_only():
    fixed = RankingOptions().weighted(elevation_fixed=True)
    free = RankingOptions().weighted()
    assert "elbow_down" in [w.name for w in fixed] and "elbow_down" not in [w.name for w in free]
    assert "elevation_difference" not in [w.name for w in fixed]
    # Elbow up with the wrist straight against elbow down with the wrist turned 45 deg: elbow up
    # costs (180 / 90)^2 = 4, the wrist (45 / 30)^2 = 2.25.
    up = {"theta_6": 0.0, "elbow_down": 180.0, "friction_cone": 0.0, "gravity_torque": 0.0}
    down = {**up, "theta_6": 45.0, "elbow_down": 0.0}
    v = values([SimpleNamespace(criteria=up), SimpleNamespace(criteria=down)], fixed)
    scores, best = rank(v, fixed)
    assert best == 1 and scores.tolist() == pytest.approx([4.0, 2.25])
