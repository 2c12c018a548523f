from types import SimpleNamespace

import numpy as np
import pytest

import drake_grasp as dg
from drake_grasp import criteria
from drake_grasp.ranking import RankingOptions, pareto_front, rank, scores, values

PAPER = RankingOptions().weighted(paper_only=True)
ALL = RankingOptions().weighted()
FIXED = RankingOptions().weighted(elevation_fixed=True)  # an arm whose geometry fixes its elevation


def _cands(**columns):
    n = len(next(iter(columns.values())))
    return [SimpleNamespace(criteria={k: v[i] for k, v in columns.items()}) for i in range(n)]


def test_score_formula():
    assert [w.name for w in ALL] == ["theta_6", "elevation_difference", "friction_cone", "gravity_torque"]
    assert [w.name for w in PAPER] == ["theta_6", "elevation_difference"]
    # An arm that cannot choose its elevation is ranked elbow-down instead, in the strict rule too.
    assert [w.name for w in FIXED] == ["theta_6", "elbow_down", "friction_cone", "gravity_torque"]
    assert [w.name for w in RankingOptions().weighted(paper_only=True, elevation_fixed=True)] == [
        "theta_6",
        "elbow_down",
    ]
    c = _cands(
        theta_6=[30.0, 0.0],
        elevation_difference=[10.0, -5.0],
        friction_cone=[0.0, 10.0],
        gravity_torque=[0.0, -0.02],
    )
    np.testing.assert_allclose(scores(values(c, ALL), ALL), [2.0, 0.25 + 1.0 + 1.0])
    # The paper's rule: theta_6 and the difference only.
    np.testing.assert_allclose(scores(values(c, PAPER), PAPER), [2.0, 0.25])


def test_weights_and_scales_change_the_terms():
    o = RankingOptions(weights={"friction_cone": 2.0, "gravity_torque": 0.0}, scales={"friction_cone": 5.0})
    w = o.weighted()
    assert [c.name for c in w] == ["theta_6", "elevation_difference", "friction_cone"]
    c = _cands(theta_6=[0.0], elevation_difference=[0.0], friction_cone=[5.0])
    assert scores(values(c, w), w)[0] == pytest.approx(2.0)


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


@pytest.mark.parametrize("criterion", criteria.registered(), ids=lambda c: c.name)
def test_every_criterion(criterion):
    # Registered with a unit and a positive scale, and found by name.
    assert criterion.unit in ("deg", "N m") and criterion.scale > 0
    assert criteria.get(criterion.name) is criterion
    # Two candidates equal in everything but this criterion: the smaller magnitude wins under
    # both rules, whatever the sign, and its term is (value / scale)^2 (among the criteria of
    # the arms it ranks).
    fixed = criterion.arms == "fixed"
    w = RankingOptions().weighted(elevation_fixed=fixed)
    base = {c.name: 0.0 for c in w}
    small, large = dict(base), dict(base)
    small[criterion.name] = -0.5 * criterion.scale
    large[criterion.name] = 2.0 * criterion.scale
    v = values([SimpleNamespace(criteria=large), SimpleNamespace(criteria=small)], w)
    for rule in ("score", "lexicographic"):
        assert rank(v, w, rule)[1] == 1
    assert scores(v, w)[1] == pytest.approx(0.25)
    # Its weight 0 leaves it out.
    left = RankingOptions(weights={criterion.name: 0.0}).weighted(elevation_fixed=fixed)
    assert criterion.name not in [x.name for x in left]


@pytest.mark.parametrize("criterion", criteria.registered(), ids=lambda c: c.name)
def test_every_criterion_is_recorded_for_every_feasible_candidate(criterion, bottle_plan, ur5e_plan):
    plan = ur5e_plan if criterion.arms == "fixed" else bottle_plan
    feasible = plan.feasible
    assert feasible and all(criterion.name in c.criteria for c in feasible)
    assert criterion.name in [c["name"] for c in plan.criteria]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rule": "best"},
        {"scales": {"theta_6": 0}},
        {"weights": {"gravity_torque": -1.0}},
        {"weights": {"friction_cone": float("nan")}},
        {"weights": {"no_such": 1.0}},
        {"tie_deg": "1"},
    ],
)
def test_bad_options(kwargs):
    with pytest.raises(dg.OptionsError):
        RankingOptions(**kwargs)
