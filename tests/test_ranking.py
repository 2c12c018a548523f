from types import SimpleNamespace

import numpy as np
import pytest

import drake_grasp as dg
from drake_grasp.ranking import RankingOptions, pareto_front, rank, scores, values

PAPER = RankingOptions().criteria(paper_only=True)


def _cands(**columns):
    n = len(next(iter(columns.values())))
    return [SimpleNamespace(**{k: v[i] for k, v in columns.items()}) for i in range(n)]


def test_score_formula():
    crit = RankingOptions().criteria()
    assert [c.name for c in crit] == ["theta_6", "elevation_difference", "friction_cone", "gravity_torque"]
    c = _cands(
        wrist_joint_angle_deg=[30.0, 0.0],
        elevation_difference_deg=[10.0, -5.0],
        friction_cone_max_deg=[0.0, 10.0],
        gravity_torque=[0.0, -0.02],
    )
    np.testing.assert_allclose(scores(values(c, crit), crit), [2.0, 0.25 + 1.0 + 1.0])
    # The paper's rule: theta_6 and the difference only.
    np.testing.assert_allclose(scores(values(c, PAPER), PAPER), [2.0, 0.25])


def test_weights_and_scales_change_the_terms():
    o = RankingOptions(cone_weight=2.0, cone_scale_deg=5.0, torque_weight=0.0)
    crit = o.criteria()
    assert [c.name for c in crit] == ["theta_6", "elevation_difference", "friction_cone"]
    c = _cands(wrist_joint_angle_deg=[0.0], elevation_difference_deg=[0.0], friction_cone_max_deg=[5.0])
    assert scores(values(c, crit), crit)[0] == pytest.approx(2.0)


def test_rank_picks_the_minimum_and_breaks_ties_by_index():
    v = np.array([[20.0, 0.0], [0.0, 3.0], [0.0, 3.0], [5.0, 1.0]])
    s, best = rank(v, PAPER)
    assert best == int(np.argmin(s)) == 3
    s2, best2 = rank(np.array([[0.0, 2.0], [0.0, 2.0]]), PAPER)
    assert best2 == 0 and s2[0] == s2[1]


def test_pareto_front():
    v = np.array([[0.0, 9.0], [10.0, 0.0], [5.0, 5.0], [12.0, 1.0], [0.0, 9.5]])
    assert pareto_front(v).tolist() == [0, 1, 2]
    # A third criterion can rescue a candidate the first two dominate.
    v3 = np.hstack([v, [[1.0], [1.0], [1.0], [0.0], [1.0]]])
    assert pareto_front(v3).tolist() == [0, 1, 2, 3]


def test_lexicographic_prefers_the_wrist_then_the_elevation():
    v = np.array([[0.5, 4.0], [0.2, 6.0], [8.0, 0.0]])
    s, best = rank(v, PAPER, "lexicographic")
    assert best == 0  # wrist angles within 1 deg tie; the smaller difference wins
    assert sorted(s.tolist()) == [0.0, 1.0, 2.0]


def test_empty():
    s, best = rank(np.zeros((0, 2)), PAPER)
    assert best is None and len(s) == 0


@pytest.mark.parametrize("criterion", RankingOptions().criteria(), ids=lambda c: c.name)
def test_every_criterion_prefers_the_smaller_magnitude(criterion):
    # Two candidates equal in everything but this criterion: the smaller magnitude wins under
    # both rules, whatever the sign, and a larger scale makes the term smaller.
    crit = RankingOptions().criteria()
    base = {c.field: 0.0 for c in crit}
    small, large = dict(base), dict(base)
    small[criterion.field] = -0.5 * criterion.scale
    large[criterion.field] = 2.0 * criterion.scale
    v = values([SimpleNamespace(**large), SimpleNamespace(**small)], crit)
    for rule in ("score", "lexicographic"):
        assert rank(v, crit, rule)[1] == 1
    assert scores(v, crit)[1] == pytest.approx(0.25 * criterion.weight)
    assert criterion.unit in ("deg", "N m")


@pytest.mark.parametrize(
    "kwargs",
    [{"rule": "best"}, {"wrist_scale_deg": 0}, {"torque_scale": -1.0}, {"cone_weight": float("nan")}],
)
def test_bad_options(kwargs):
    with pytest.raises(dg.OptionsError):
        RankingOptions(**kwargs)
