"""Pose IK: closed-form branches against an independent plant's forward kinematics, the
detection of the closed form from the joint axes, the subproblems against their
definitions, and the numeric fallback (Newton, then one SNOPT program per solver)."""

import dataclasses

import numpy as np
import pytest
from conftest import tilted_robot
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

import drake_grasp as dg
from drake_grasp import subproblems as sp
from drake_grasp.analytic_ik import AnalyticIK, Chain, ClosedForm, wrap_into_limits
from drake_grasp.pose_ik import PoseIK
from drake_grasp.station import StationSetup, build_station

FORMS = {
    "humanoid_right": ClosedForm.SPHERICAL_SHOULDER,
    "humanoid_left": ClosedForm.SPHERICAL_SHOULDER,
    "humanoid7_right": ClosedForm.SRS,
    "ur5e": ClosedForm.THREE_PARALLEL,
}


class IndependentFK:
    """The hand frame's pose by a plant of its own (no scene graph), from named q."""

    def __init__(self, spec):
        self.plant = MultibodyPlant(0.0)
        Parser(self.plant).AddModels(str(spec.model_file))
        self.plant.Finalize()
        self.context = self.plant.CreateDefaultContext()
        self.frame = self.plant.GetFrameByName(spec.hand_frame)
        self.joints = [self.plant.GetJointByName(n) for n in spec.joint_names]

    def __call__(self, q_named) -> np.ndarray:
        for joint, v in zip(self.joints, q_named, strict=True):
            joint.set_angle(self.context, float(v))
        return self.frame.CalcPoseInWorld(self.context).GetAsMatrix4()


def reachable(station, n, seed):
    """Postures within the limits (named order) and their hand poses."""
    rng = np.random.default_rng(seed)
    qs = rng.uniform(
        station.q_lower[station.q_index], station.q_upper[station.q_index], (n, len(station.q_index))
    )
    out = []
    for q in qs:
        station.set_q(station.q_full(q))
        out.append((q, station.pose(station.robot.hand_frame)))
    return out


def pose_error(A, B) -> tuple:
    """Position [m] and rotation [rad] between two 4x4 poses."""
    R = A[:3, :3].T @ B[:3, :3]
    angle = np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), float(angle)


@pytest.fixture(scope="module", params=sorted(FORMS))
def arm(request):
    spec = dg.get_robot(request.param)
    station = build_station(StationSetup(spec))
    return request.param, station, IndependentFK(spec)


def test_closed_form_is_detected_from_the_axes(arm):
    name, station, _ = arm
    assert PoseIK(station, station.robot.hand_frame).form is FORMS[name]


def test_product_of_exponentials_matches_the_plant(arm):
    _, station, fk = arm
    chain = Chain.from_station(station, station.robot.hand_frame)
    for q, _ in reachable(station, 20, seed=5):
        assert np.abs(chain.fk(q) - fk(q)).max() < 1e-12
        # Read backwards, the chain gives the inverse pose at the reversed angles.
        assert np.abs(chain.reversed().fk(q[::-1]) @ fk(q) - np.eye(4)).max() < 1e-12


def test_joints_out_of_chain_order_have_no_chain():
    spec = dg.get_robot("humanoid_right")
    names = list(spec.joint_names)
    names[3], names[4] = names[4], names[3]  # elbow and forearm swapped: not the chain's order
    station = build_station(StationSetup(dataclasses.replace(spec, joint_names=tuple(names))))
    assert Chain.from_station(station, spec.hand_frame) is None
    assert PoseIK(station, spec.hand_frame).form is None


def test_every_branch_reaches_the_target_within_the_limits(arm):
    _, station, fk = arm
    ik = PoseIK(station, station.robot.hand_frame)
    lo, hi = station.q_lower[station.q_index], station.q_upper[station.q_index]
    found_original = 0
    for q, X in reachable(station, 25, seed=11):
        branches = ik.branches(X)
        assert branches, "a reachable target has a branch (at some swivel for seven joints)"
        for q_full in branches:
            qn = station.q_named(q_full)
            assert np.all(qn >= lo) and np.all(qn <= hi)
            dp, da = pose_error(fk(qn), X.GetAsMatrix4())
            assert dp < 1e-6 and da < 1e-6
        wrapped = [np.abs(np.angle(np.exp(1j * (station.q_named(b) - q)))).max() for b in branches]
        found_original += min(wrapped) < 1e-6
    if ik.form is not ClosedForm.SRS:  # a 7-joint arm's posture lies on its own swivel angle
        assert found_original == 25


def test_branch_counts_before_the_limits():
    # A generic target: 8 distinct exact solutions for the UR5e and the 6-joint humanoid, and
    # 8 per swivel angle for the 7-joint arm, when no joint limit applies.
    for name in ("ur5e", "humanoid_right", "humanoid7_right"):
        station = build_station(StationSetup(dg.get_robot(name)))
        chain = Chain.from_station(station, station.robot.hand_frame)
        n = chain.n
        ik = AnalyticIK(chain, np.full(n, -np.inf), np.full(n, np.inf), reference=np.zeros(n))
        q = np.array([0.4, -0.9, 1.1, 0.7, 0.5, -0.3, 0.2][:n])
        b = ik.solve(chain.fk(q), swivel=[0.3])
        assert b.valid.shape == (1, 8) and b.valid.all()
        distinct = {tuple(np.round(np.angle(np.exp(1j * x)), 6)) for x in b.q[0]}
        assert len(distinct) == 8
        residual = np.abs(chain.fk(b.q[0]) - chain.fk(q)).max()
        assert residual < 1e-9


def _offset_wrist_arm() -> Chain:
    """An industrial arm with a shoulder offset (axes 0 and 1 do not meet), parallel axes 1
    and 2 and a spherical wrist: the other variant of the spherical-wrist form."""
    z, y, x = np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]
    w = np.array([z, y, y, x, y, x])
    r = np.array(
        [[0, 0, 0], [0.025, 0, 0.4], [0.025, 0, 0.855], [0.5, 0, 0.89], [0.5, 0, 0.89], [0.5, 0, 0.89]]
    )
    M = np.eye(4)
    M[:3, 3] = [0.6, 0.0, 0.89]
    return Chain(w, r.astype(float), M)


def _chains():
    ur = Chain.from_station(build_station(StationSetup(dg.get_robot("ur5e"))), "hand_frame")
    hum = Chain.from_station(build_station(StationSetup(dg.get_robot("humanoid_right"))), "hand_frame")
    kuka = _offset_wrist_arm()
    return {
        "ur5e": (ur, ClosedForm.THREE_PARALLEL, False),
        "ur5e reversed": (ur.reversed(), ClosedForm.THREE_PARALLEL, True),
        "humanoid": (hum, ClosedForm.SPHERICAL_SHOULDER, True),
        "humanoid reversed": (hum.reversed(), ClosedForm.SPHERICAL_WRIST, False),
        "offset wrist": (kuka, ClosedForm.SPHERICAL_WRIST, False),
        "offset wrist reversed": (kuka.reversed(), ClosedForm.SPHERICAL_SHOULDER, True),
    }


def test_every_form_and_direction_solves_its_own_chain():
    rng = np.random.default_rng(7)
    for label, (chain, form, reverse) in _chains().items():
        ik = AnalyticIK(chain, np.full(6, -np.inf), np.full(6, np.inf), reference=np.zeros(6))
        assert (ik.form, ik.reverse) == (form, reverse), label
        for q in rng.uniform(-np.pi, np.pi, (10, 6)):
            b = ik.solve(chain.fk(q))
            assert b.valid.any(), label
            assert np.abs(chain.fk(b.q[0][b.valid[0]]) - chain.fk(q)).max() < 1e-9, label
            closest = np.abs(np.angle(np.exp(1j * (b.q[0][b.valid[0]] - q)))).max(axis=1).min()
            assert closest < 1e-6, label  # the posture the target came from is a branch


def test_solving_without_a_closed_form_is_a_model_error():
    chain = _offset_wrist_arm()
    r = chain.r.copy()
    r[5, 2] += 0.01  # the last axis 1 cm off the wrist centre
    bent = Chain(chain.w, r, chain.M)
    ik = AnalyticIK(bent, np.full(6, -np.inf), np.full(6, np.inf), reference=np.zeros(6))
    assert ik.form is None
    with pytest.raises(dg.ModelError, match="the arm has no closed form"):
        ik.solve(np.eye(4))


def test_swivel_angle_places_the_elbow():
    station = build_station(StationSetup(dg.get_robot("humanoid7_right")))
    chain = Chain.from_station(station, station.robot.hand_frame)
    ik = AnalyticIK(chain, np.full(7, -np.inf), np.full(7, np.inf), reference=np.zeros(7))  # no limits
    checked = 0
    for _, X in reachable(station, 10, seed=3):
        for swivel in np.radians([-60.0, 0.0, 45.0]):
            b = ik.solve(X.GetAsMatrix4(), swivel=[swivel])
            assert b.valid.all()
            # The swivel angle is the elbow elevation of every branch.
            for qn in b.q[0]:
                p_S, p_E, p_W = station.arm_points(station.q_full(qn))
                assert dg.elbow_elevation(p_S, p_E, p_W).signed == pytest.approx(swivel, abs=1e-9)
                checked += 1
    assert checked == 10 * 3 * 8


def test_wrap_into_limits_by_whole_turns():
    lo, hi = np.array([-1.0, -7.0]), np.array([1.0, 7.0])
    q, inside = wrap_into_limits(np.array([[0.5 + 2 * np.pi, 3.0], [2.0, 0.1]]), lo, hi, np.array([0.0, 6.0]))
    assert q[0] == pytest.approx([0.5, 3.0]) and inside[0]
    assert q[1, 1] == pytest.approx(0.1 + 2 * np.pi)  # the turn nearest the reference
    assert not inside[1]  # 2 rad is no turn away from [-1, 1]


def test_subproblems_against_their_definitions():
    rng = np.random.default_rng(0)
    for _ in range(20):
        k1, k2, h = (v / np.linalg.norm(v) for v in rng.normal(size=(3, 3)))
        a1, a2 = sp.Axis(k1), sp.Axis(k2)
        p = rng.normal(size=3)
        t = rng.uniform(-np.pi, np.pi, 2)
        q1 = sp.rotate(a1, t[0], p)
        assert sp.rotation(a1, t[0]) @ p == pytest.approx(q1)
        assert sp.sp1(a1, p, q1) == pytest.approx(t[0])
        q2 = sp.rotate(a1, t[0], sp.rotate(a2, t[1], p))
        th1, th2, exact = sp.SP2(a1, a2)(p, q2)
        assert exact
        for x1, x2 in zip(th1, th2, strict=True):
            assert sp.rotate(a1, x1, sp.rotate(a2, x2, p)) == pytest.approx(q2)
        c = rng.normal(size=3)
        d = np.linalg.norm(q1 - c)
        th, exact = sp.SP3(a1, p, c)(d)
        assert exact and all(np.linalg.norm(sp.rotate(a1, x, p) - c) == pytest.approx(d) for x in th)
        th, exact = sp.SP3(a1, p, c)(np.linalg.norm(p) + np.linalg.norm(c) + 1.0)
        assert not exact  # farther than any rotation reaches
        th, exact = sp.SP4(h, a1)(p, h @ q1)
        assert exact and all(h @ sp.rotate(a1, x, p) == pytest.approx(h @ q1) for x in th)


def test_model_without_a_closed_form_falls_back(tmp_path):
    spec = tilted_robot(tmp_path)
    station = build_station(StationSetup(spec))
    ik = PoseIK(station, spec.hand_frame)
    assert ik.form is None and ik.branches(station.pose(spec.hand_frame)) == []
    fk = IndependentFK(spec)
    from benchmarks.ik import targets

    solved = 0
    for i, (_, X) in enumerate(targets(station, 40, seed=2)):
        s = ik.solve(X, index=i)
        if s.ok:
            dp, da = pose_error(fk(station.q_named(s.q)), X.GetAsMatrix4())
            solved += dp < 1e-3 and da < np.radians(1.0)
            assert s.method in ("newton", "snopt") and s.fk_evaluations >= 1
    assert solved >= 39


@pytest.mark.parametrize(
    "options, method",
    [({}, "analytic"), ({"newton": False}, "analytic"), ({"analytic": False}, "newton")],
)
def test_solutions_by_independent_forward_kinematics(arm, options, method):
    name, station, fk = arm
    ik = PoseIK(station, station.robot.hand_frame, **options)
    if FORMS[name] is ClosedForm.SRS and not options:
        method = "newton"  # a 7-joint arm tries Newton steps before searching the swivel angle
    from benchmarks.ik import targets

    for i, (_, X) in enumerate(targets(station, 15, seed=4)):
        s = ik.solve(X, index=i)
        assert s.ok and s.method == method
        dp, da = pose_error(fk(station.q_named(s.q)), X.GetAsMatrix4())
        assert dp < 1e-3 and da < np.radians(1.0)
        lo, hi = station.q_lower, station.q_upper
        assert np.all(s.q >= lo - 1e-9) and np.all(s.q <= hi + 1e-9)


def test_snopt_reuses_one_program_with_updated_bounds():
    station = build_station(StationSetup(dg.get_robot("humanoid_right")))
    ik = PoseIK(station, station.robot.hand_frame, analytic=False, newton=False)
    fk = IndependentFK(station.robot)
    from benchmarks.ik import targets

    program = None
    for i, (_, X) in enumerate(targets(station, 6, seed=8)):
        s = ik.solve(X, index=i)
        assert s.ok and s.method == "snopt" and s.snopt_solves >= 1
        dp, _ = pose_error(fk(station.q_named(s.q)), X.GetAsMatrix4())
        assert dp < 1e-3
        program = program or ik._program
        assert ik._program is program  # built once
        lower = program[2][0].evaluator().lower_bound()
        assert lower == pytest.approx(X.translation() - 0.25e-3)  # the origin's box follows the target


def test_unreachable_target_is_reported_not_raised():
    station = build_station(StationSetup(dg.get_robot("ur5e")))
    ik = PoseIK(station, station.robot.hand_frame, newton_budget=20, snopt_restarts=0)
    s = ik.solve(RigidTransform([3.0, 0.0, 0.5]))
    assert not s.ok and s.method == "" and s.closed_form_batches == 1


def _seven_joint_chains() -> dict:
    """Synthetic 7-joint chains with a joint given: the first (a spherical wrist after it, or
    a spherical shoulder read backwards) or the last (the UR family's parallel axes, or a
    spherical wrist before it). (chain, which joint is given) by name."""
    rng = np.random.default_rng(12)

    def axes():
        w = rng.normal(size=(7, 3))
        return w / np.linalg.norm(w, axis=1, keepdims=True)

    M = np.eye(4)
    M[:3, :3] = sp.rotation(sp.Axis(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])), 1.1)
    M[:3, 3] = [0.05, -0.02, 0.12]
    P, W = [0.0, 0.0, 0.3], [0.4, 0.1, 0.6]
    r_wrist = np.array([[0.1, -0.2, 0.05], P, P, [0.2, 0.1, 0.5], W, W, W])
    r_shoulder = np.array([[0.1, -0.2, 0.05], P, P, P, [0.3, 0.1, 0.5], W, W])
    w_ur = np.array([[0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0], [0.6, 0, 0.8]], float)
    r_ur = np.array([[0, 0, 0], [0, 0, 0.1], [0.4, 0, 0.1], [0.8, 0.1, 0.1], [0.8, 0.2, 0], [0.8, 0.2, -0.1],
                     [0.9, 0.3, -0.2]])  # fmt: skip
    r_last = np.array([P, P, [0.3, 0.0, 0.4], W, W, W, [0.6, 0.2, 0.5]])
    return {
        "first given, spherical wrist": (Chain(axes(), r_wrist, M), 0),
        "first given, spherical shoulder": (Chain(axes(), r_shoulder, M), 0),
        "last given, three parallel": (Chain(w_ur, r_ur, M), 6),
        "last given, spherical wrist": (Chain(axes(), r_last, M), 6),
    }


@pytest.mark.parametrize("name", sorted(_seven_joint_chains()))
def test_a_given_joint_leaves_six_in_closed_form(name):
    chain, j = _seven_joint_chains()[name]
    ik = AnalyticIK(chain, np.full(7, -4.0), np.full(7, 4.0), reference=np.zeros(7))
    assert ik.form is ClosedForm.GIVEN_JOINT and ik._solver.first == (j == 0)
    rng = np.random.default_rng(13)
    q = rng.uniform(-np.pi, np.pi, (100, 7))
    X = chain.fk(q)
    given = np.column_stack([q[:, j], rng.uniform(-np.pi, np.pi, (100, 2))])
    b = ik.solve(X, swivel=given)
    assert b.q.shape == (100, 24, 7) and b.exact.sum() >= 100
    n, k = np.nonzero(b.exact)
    assert np.abs(chain.fk(b.q[n, k]) - X[n]).max() < 1e-9  # each exact branch holds the pose
    turned = np.angle(np.exp(1j * (b.q[n, k, j] - b.swivel[n, k])))
    assert np.abs(turned).max() < 1e-12  # at the angle given
    own = np.abs(np.angle(np.exp(1j * (b.q[:, :8] - q[:, None])))).max(-1).min(-1)
    assert (own < 1e-7).all()  # the posture itself among the branches at its own angle
    # The prefilter rules out only targets without an exact branch: the six's form solved on
    # every target gives the same exact branches.
    form = ik._solver
    every = form.solver.reaches
    form.solver.reaches = lambda R, p: np.ones(len(R), bool)
    try:
        b_all = ik.solve(X, swivel=given)
    finally:
        form.solver.reaches = every
    assert (b_all.exact == b.exact).all()
    assert np.allclose(b_all.q[b.exact], b.q[b.exact])


def _without_prune(ik, X, swivel=None):
    """``ik.solve`` with the spherical wrist's limit prune off (its form told no limits)."""
    form = getattr(ik._solver, "solver", ik._solver)
    limits, form.limits = form.limits, None
    try:
        return ik.solve(X, swivel=swivel)
    finally:
        form.limits = limits


def _same_branches(b, whole):
    assert (b.valid == whole.valid).all() and b.valid.any()
    assert np.allclose(b.q[b.valid], whole.q[whole.valid])
    assert (b.exact == whole.exact).all()
    near = lambda x: x.exact & (x.excess <= 0.25)  # noqa: E731  (grasp_branches.LIMIT_SLACK)
    assert (near(b) == near(whole)).all() and (b.excess[near(b)] == whole.excess[near(whole)]).all()


def test_the_limit_prune_leaves_every_branch_within_or_near_the_limits(arm):
    """Branches whose first angles lie well outside the limits are not completed; every branch
    within them, or near them, is what the whole solve gives, and so is each one's exactness."""
    _, station, _ = arm
    chain = Chain.from_station(station, station.robot.hand_frame)
    idx = station.q_index
    ik = AnalyticIK(chain, station.q_lower[idx], station.q_upper[idx])
    rng = np.random.default_rng(21)
    X = np.array([x.GetAsMatrix4() for _, x in reachable(station, 200, seed=21)])
    X[::2, :3, 3] += rng.normal(scale=0.05, size=(100, 3))  # some nearly reached, some not
    _same_branches(ik.solve(X), _without_prune(ik, X))


@pytest.mark.parametrize("name", sorted(_seven_joint_chains()))
def test_the_limit_prune_on_a_given_joints_six(name):
    chain, j = _seven_joint_chains()[name]
    rng = np.random.default_rng(22)
    lo = rng.uniform(-3.0, -0.5, 7)
    hi = lo + rng.uniform(1.0, 4.0, 7)  # some narrower than a turn, some wider
    ik = AnalyticIK(chain, lo, hi, reference=0.5 * (lo + hi))
    q = rng.uniform(lo, hi, (200, 7))
    X = chain.fk(q)
    given = np.column_stack([q[:, j], rng.uniform(lo[j], hi[j], (200, 2))])
    _same_branches(ik.solve(X, swivel=given), _without_prune(ik, X, given))
