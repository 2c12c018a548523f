"""The wider look: in a scene with obstacles, a poor best score has the couples the first look
left out planned too; empty scenes never take it."""

import dataclasses

import numpy as np
import pytest
from conftest import REPO, grasp_planned

import drake_grasp as dg
from drake_grasp.candidates import Code

CLUTTER = REPO / "models" / "scenes" / "clutter.yaml"


def test_a_poor_best_in_a_scene_has_the_left_out_couples_planned():
    o = dg.PlanOptions(plan_motion=False, closer_look=None)  # the wider look alone
    first = dg.plan_scene(CLUTTER, options=dataclasses.replace(o, wider_look_score=None))
    wide = dg.plan_scene(CLUTTER, options=o)
    assert first.best.score > o.wider_look_score
    assert not any("exceeded" in n for n in first.notes)
    assert any(n.startswith(f"the best score {first.best.score:.3g} exceeded 1:") for n in wide.notes)
    assert wide.best.score < first.best.score
    assert wide.counts["feasible"] > first.counts["feasible"]
    # It only adds: what the first look planned is planned alike.
    for a, b in zip(first.candidates, wide.candidates, strict=True):
        if a.code != Code.NOT_PLANNED:
            assert b.code == a.code
            if a.q is not None:
                np.testing.assert_allclose(b.q, a.q, atol=1e-9)


def test_empty_scenes_never_take_it():
    # The UR5e's criteria are above their scales for every posture (its elbow's elevation is
    # fixed), so a score over 1 says nothing about obstacles there.
    plan = grasp_planned("ur5e")[0]
    assert plan.best.score > 1.0
    assert not any("exceeded" in n for n in plan.notes)


def test_its_threshold_is_checked():
    with pytest.raises(dg.OptionsError, match="wider_look_score must be at least 0 or None"):
        dg.PlanOptions(wider_look_score=-1.0)
