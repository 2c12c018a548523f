import numpy as np
import pytest
from conftest import REPO

import drake_grasp as dg
from drake_grasp.humans.soechting import SoechtingFlanders

TARGET = np.array([0.0, 0.40, -0.20])  # 40 cm forward, 20 cm below the shoulder


def test_soechting_flanders_by_hand():
    # R = 44.7214 cm, chi = 0, psi = atan2(-20, 40) = -26.5651 deg:
    # SE = -4.0 + 1.10 R + 0.90 psi = 21.2849 deg, SY = 13.2 + 0.11 psi = 10.2778 deg,
    # EE = 39.4 + 0.54 R - 1.06 psi = 91.7085 deg, EY = -10.0 - 0.35 psi = -0.7022 deg.
    arm = SoechtingFlanders().arm(TARGET)
    assert arm.angles_deg["SE"] == pytest.approx(21.2849, abs=1e-3)
    assert arm.angles_deg["SY"] == pytest.approx(10.2778, abs=1e-3)
    assert arm.angles_deg["EE"] == pytest.approx(91.7085, abs=1e-3)
    assert arm.angles_deg["EY"] == pytest.approx(-0.7022, abs=1e-3)
    # Elbow = 0.3 (sin SE sin SY, sin SE cos SY, -cos SE) = (0.01943, 0.10715, -0.27954) m.
    np.testing.assert_allclose(arm.p_BE, [0.019430, 0.107155, -0.279536], atol=1e-5)
    # The elbow is 1.9 cm out to the right of the vertical plane through S and the target:
    # the elevation (section 6) is -5.49 deg.
    assert np.degrees(SoechtingFlanders().elevation(TARGET)) == pytest.approx(-5.4916, abs=1e-3)


def test_accurate_set():
    arm = SoechtingFlanders(coefficients="accurate").arm(TARGET)
    # SY = 67.7 + 1.00 chi - 0.68 R = 37.2895 deg; SE = -6.7 + 1.09 R + 1.10 psi = 12.8247 deg.
    assert arm.angles_deg["SY"] == pytest.approx(37.2895, abs=1e-3)
    assert arm.angles_deg["SE"] == pytest.approx(12.8247, abs=1e-3)


def test_left_arm_mirrors():
    right, left = SoechtingFlanders(side="right"), SoechtingFlanders(side="left")
    p = np.array([0.1, 0.35, -0.15])
    mirrored = p * [-1, 1, 1]
    np.testing.assert_allclose(left.arm(mirrored).p_BE, right.arm(p).p_BE * [-1, 1, 1], atol=1e-12)
    assert left.elevation(mirrored) == pytest.approx(-right.elevation(p))


def test_scaling_to_human_size():
    model = SoechtingFlanders()
    ref = dg.HumanReference(model, robot_arm_length=0.58, human_arm_length=0.60)
    assert ref.elevation(TARGET * 0.58 / 0.60) == pytest.approx(model.elevation(TARGET))


def test_extrapolation_flag():
    model = SoechtingFlanders()
    assert not model.extrapolating(TARGET)
    assert model.extrapolating([0, 0.9, 0])
    assert model.extrapolating([0, -0.3, 0])


def test_response_surface_recovers_a_quadratic_model():
    rng = np.random.default_rng(3)
    p_W = rng.uniform([-0.2, 0.2, -0.3], [0.2, 0.5, 0.1], size=(60, 3))
    true = dg.HumanReference(SoechtingFlanders(), 0.6)  # any smooth map works
    p_E = np.array([SoechtingFlanders().arm(p).p_BE for p in p_W])
    fit = dg.ResponseSurface.fit(np.zeros_like(p_W), p_E, p_W)
    errs = [abs(fit.elevation(p) - true.elevation(p)) for p in p_W]
    assert np.degrees(max(errs)) < 2.0


def test_unknown_coefficients():
    with pytest.raises(dg.OptionsError, match="unknown coefficient set 'nope'"):
        SoechtingFlanders(coefficients="nope")


MODELS = [*dg.humans.names(), "fitted"]


def _model(name, tmp_path, side="right"):
    """A registered model, or (``fitted``) a response surface fitted, saved and read back."""
    if name != "fitted":
        return dg.human_model(name, side=side)
    rng = np.random.default_rng(3)
    p_BR = rng.uniform([-0.2, 0.2, -0.3], [0.2, 0.5, 0.1], size=(60, 3))
    p_BE = np.array([SoechtingFlanders().arm(p).p_BE for p in p_BR])
    path = dg.ResponseSurface.fit(np.zeros_like(p_BR), p_BE, p_BR).save(tmp_path / "fitted.json")
    return dg.human_model(str(path), side=side)


@pytest.mark.parametrize("name", MODELS)
def test_every_human_model(name, tmp_path):
    right, left = _model(name, tmp_path), _model(name, tmp_path, side="left")
    rng = np.random.default_rng(0)
    for p in rng.uniform([-0.15, 0.25, -0.25], [0.15, 0.45, 0.05], size=(10, 3)):
        e = right.elevation(p)
        assert np.isfinite(e) and -np.pi <= e <= np.pi
        # A left arm is the mirror image: the mirrored target gives the negated elevation.
        assert left.elevation(p * [-1, 1, 1]) == pytest.approx(-e, abs=1e-9)
        assert right.extrapolating(p) in (True, False)


@pytest.mark.parametrize("name", MODELS)
def test_every_human_model_plans(name, tmp_path):
    model = name if name != "fitted" else str(_model_file(tmp_path))
    o = dg.PlanOptions(plan_motion=False, human=model, max_candidates=4)
    plan = dg.plan_grasp(REPO / "models" / "objects" / "box.obj", options=o)
    assert plan.options["human"] == model
    for c in plan.feasible:
        # The recorded human elevation is the model's, for the robot's wrist at human size.
        assert np.isfinite(c.human_elbow_elevation_deg)


def _model_file(tmp_path):
    _model("fitted", tmp_path)
    return tmp_path / "fitted.json"


def test_fitted_model_round_trip(tmp_path):
    fitted = _model("fitted", tmp_path)
    again = dg.ResponseSurface.load(tmp_path / "fitted.json")
    p = np.array([0.05, 0.35, -0.1])
    assert again.elevation(p) == pytest.approx(fitted.elevation(p))
    assert again.extrapolating([0.0, 0.9, 0.0])


def test_unknown_human_model():
    with pytest.raises(dg.OptionsError, match=r"unknown human model 'nobody'; choose from elbow-down"):
        dg.PlanOptions(human="nobody")
    with pytest.raises(dg.OptionsError, match="human model file not found"):
        dg.human_model("/no/such/model.json")
