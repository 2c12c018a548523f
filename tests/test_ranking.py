import numpy as np
import pytest

from drake_grasp.ranking import RankingOptions, pareto_front, rank, score


def test_score_formula():
    assert score(10.0, 30.0) == pytest.approx(2.0)
    assert score(-5.0, 0.0) == pytest.approx(0.25)


def test_rank_picks_the_minimum_and_breaks_ties_by_index():
    wrist = [20.0, 0.0, 0.0, 5.0]
    diff = [0.0, 3.0, 3.0, 1.0]
    s, best = rank(wrist, diff)
    assert best == int(np.argmin(s))
    s2, best2 = rank([0.0, 0.0], [2.0, -2.0])
    assert best2 == 0 and s2[0] == s2[1]


def test_pareto_front():
    wrist = [0.0, 10.0, 5.0, 12.0, 0.0]
    diff = [9.0, 0.0, 5.0, 1.0, 9.5]
    assert pareto_front(wrist, diff).tolist() == [0, 1, 2]


def test_lexicographic_prefers_the_wrist_then_the_elevation():
    wrist = [0.5, 0.2, 8.0]
    diff = [4.0, 6.0, 0.0]
    s, best = rank(wrist, diff, RankingOptions(rule="lexicographic"))
    assert best == 0  # wrist angles within 1 deg tie; the smaller difference wins
    assert sorted(s.tolist()) == [0.0, 1.0, 2.0]


def test_empty():
    s, best = rank([], [])
    assert best is None and len(s) == 0
