"""IK on reachable pose targets: our pose IK (closed form where the arm has one, and numeric
alone), SNOPT alone, and the peers TRAC-IK, ikpy and pybullet (the optional ``bench``
extra), all judged by one forward-kinematics check: 1 mm and 1 deg, within the joint limits.

Every method solves the same targets, drawn from several seeds. The methods take turns in
blocks of a few targets (the order turning from block to block), so that the machine's drift
through the run moves them alike while each runs warm, as in a loop of its own calls.
"""

from __future__ import annotations

import re
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform

from drake_grasp.pose_ik import PoseIK
from drake_grasp.robots import get_robot, shipped_robots
from drake_grasp.station import Station, StationSetup, build_station

from .common import stats_ms

SEEDS = (0, 1, 2, 3)
TRACIK_TIMEOUT_S = 0.005
LIMIT_ROUNDING = 1e-6  # [rad] TRAC-IK keeps joint limits in single precision
WARM_UP = 5  # targets solved by every method before timing (one-time set-up)
BLOCK = 20  # targets one method solves in a row


def targets(station: Station, n: int, seed: int = 0) -> list:
    """n collision-free random postures (self and table) and their hand poses."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = rng.uniform(station.q_lower, station.q_upper)
        if station.min_distance(q, max_distance=0.0, real=True)[0] < 0:
            continue
        station.set_q(q)
        out.append((q, station.pose(station.robot.hand_frame)))
    return out


def seeded_targets(station: Station, n: int, seeds=SEEDS) -> list:
    """n targets in all, an equal share from each seed."""
    share = -(-n // len(seeds))
    return [t for s in seeds for t in targets(station, share, seed=s)][:n]


class Method:
    """A way to solve pose targets: ``solve(index, X_WH)`` returns (plant q or None, forward
    kinematics evaluations or None, SNOPT solves or None)."""

    def __init__(self, label: str, solve, note: str = ""):
        self.label, self.solve, self.note = label, solve, note


def ours(station: Station, label: str, **options) -> Method:
    ik = PoseIK(station, station.robot.hand_frame, **options)

    def solve(i, X):
        s = ik.solve(X, index=i)
        return s.q, s.fk_evaluations, s.snopt_solves

    if ik.form is not None:
        note = f"closed form: {ik.form.value}"
    elif ik.newton:
        note = "Newton steps, then SNOPT" + ("" if options.get("analytic") is False else " (no closed form)")
    else:
        note = f"up to {ik.snopt_restarts + 1} seeds"
    return Method(label, solve, note)


def _hand_link_pose(station, X_WH: RigidTransform) -> np.ndarray:
    frame = station.frame(station.robot.hand_frame)
    return X_WH.multiply(frame.GetFixedPoseInBodyFrame().inverse()).GetAsMatrix4()


NO_URDF = "not run: the peers load one URDF, and this robot is composed by Drake model directives"


def _urdf_with_world(station) -> Path:
    """The robot's URDF with a ``world`` link declared: KDL and pybullet want every joint's
    parent to be a link of the file, and ours weld their base to ``world``."""
    text = station.robot.model_file.read_text()
    text = re.sub(r"(<robot[^>]*>)", r'\1<link name="world"/>', text, count=1)
    path = Path(tempfile.mkdtemp()) / station.robot.model_file.name
    path.write_text(text)
    return path


def tracik(station) -> Method:
    try:
        from trac_ik import TracIK
    except ImportError:
        return Method("TRAC-IK", None, "pytracik not installed (pip install -e '.[bench]')")
    spec = station.robot
    tip = station.frame(spec.hand_frame).body().name()
    urdf = str(_urdf_with_world(station))
    solver = TracIK("world", tip, urdf, timeout=TRACIK_TIMEOUT_S, solver_type="Speed")
    home = np.asarray(spec.home_q, float)
    lo, hi = station.q_lower, station.q_upper

    def solve(i, X):
        T = _hand_link_pose(station, X)
        q = solver.ik(T[:3, 3], T[:3, :3], home)
        if q is None:
            return None, None, None
        q = station.q_full(np.asarray(q, float))
        clipped = np.clip(q, lo, hi)
        return (clipped if np.all(np.abs(clipped - q) <= LIMIT_ROUNDING) else q), None, None

    note = f"Speed, {TRACIK_TIMEOUT_S * 1000:g} ms; answers within {LIMIT_ROUNDING:g} rad of a limit clipped"
    return Method("TRAC-IK", solve, note)


def ikpy(station) -> Method:
    try:
        import ikpy.chain
    except ImportError:
        return Method("ikpy", None, "ikpy not installed (pip install -e '.[bench]')")
    spec = station.robot
    hand_body = station.frame(spec.hand_frame).body().name()
    root = station.plant.GetJointByName(spec.joint_names[0]).parent_body().name()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = ikpy.chain.Chain.from_urdf_file(str(spec.model_file), base_elements=[root])
        names = [link.name for link in chain.links]
        active = [n in spec.joint_names for n in names]
        chain = ikpy.chain.Chain.from_urdf_file(
            str(spec.model_file), base_elements=[root], active_links_mask=active
        )
    index = {n: i for i, n in enumerate(names)}
    home = np.zeros(len(names))
    for n, v in zip(spec.joint_names, spec.home_q, strict=True):
        home[index[n]] = v
    # ikpy starts at the root link: express the targets in it (the weld to the world is skipped).
    X_RW = station.plant.GetBodyByName(root).EvalPoseInWorld(station.plant_context).inverse().GetAsMatrix4()

    def solve(i, X):
        T = X_RW @ _hand_link_pose(station, X)
        sol = chain.inverse_kinematics_frame(T, initial_position=home, orientation_mode="all")
        return station.q_full(np.array([sol[index[n]] for n in spec.joint_names])), None, None

    return Method("ikpy", solve, f"end link {hand_body}")


def pybullet(station) -> tuple:
    """(Method, close) for pybullet's damped least squares (no joint limits)."""
    try:
        import pybullet as pb
    except ImportError:
        return Method("pybullet", None, "pybullet not installed (pip install -e '.[bench]')"), None
    from scipy.spatial.transform import Rotation

    spec = station.robot
    client = pb.connect(pb.DIRECT)
    body = pb.loadURDF(str(_urdf_with_world(station)), useFixedBase=True, physicsClientId=client)
    count = pb.getNumJoints(body, physicsClientId=client)
    info = [pb.getJointInfo(body, j, physicsClientId=client) for j in range(count)]
    joints = {i[1].decode(): i[0] for i in info}
    links = {i[12].decode(): i[0] for i in info}
    hand = links[station.frame(spec.hand_frame).body().name()]
    movable = [i[0] for i in info if i[2] != pb.JOINT_FIXED]
    order = [movable.index(joints[n]) for n in spec.joint_names]

    def solve(i, X):
        for n, v in zip(spec.joint_names, spec.home_q, strict=True):
            pb.resetJointState(body, joints[n], v, physicsClientId=client)
        T = _hand_link_pose(station, X)
        quat = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
        sol = pb.calculateInverseKinematics(
            body, hand, T[:3, 3].tolist(), quat.tolist(), maxNumIterations=1000,
            residualThreshold=1e-6, physicsClientId=client,
        )  # fmt: skip
        return station.q_full(np.array([sol[k] for k in order])), None, None

    return Method("pybullet", solve, "damped least squares; no joint limits"), lambda: pb.disconnect(client)


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def run(n: int = 1000, robots=None, peers: bool = True, probe=None, seeds=SEEDS) -> list:
    rows = []
    for name in robots or shipped_robots():
        station = build_station(StationSetup(get_robot(name)))
        tgts = seeded_targets(station, n, seeds)
        judge = PoseIK(station, station.robot.hand_frame, analytic=False)
        methods = [
            ours(station, "drake-grasp"),
            ours(station, "drake-grasp, numeric only", analytic=False),
            ours(station, "SNOPT alone", analytic=False, newton=False),
        ]
        closers = []
        if peers and station.robot.model_file.suffix.lower() != ".urdf":
            methods += [Method(label, None, NO_URDF) for label in ("TRAC-IK", "ikpy", "pybullet")]
        elif peers:
            pb_method, pb_close = pybullet(station)
            methods += [tracik(station), ikpy(station), pb_method]
            closers.append(pb_close)
        live = [m for m in methods if m.solve is not None]
        for i, (_, X) in enumerate(tgts[:WARM_UP]):
            for m in live:
                m.solve(i, X)
        at = probe.read(f"IK {name}") if probe else None
        times = {m.label: [] for m in live}
        ok = dict.fromkeys(times, 0)
        fk = {m.label: [] for m in live}
        snopt = {m.label: [] for m in live}
        for b, start in enumerate(range(0, len(tgts), BLOCK)):
            for m in live[b % len(live) :] + live[: b % len(live)]:
                for i in range(start, min(start + BLOCK, len(tgts))):
                    X = tgts[i][1]
                    t = time.perf_counter()
                    q, nfk, nsn = m.solve(i, X)
                    times[m.label].append(time.perf_counter() - t)
                    ok[m.label] += q is not None and judge.check(np.asarray(q, float), X)
                    fk[m.label].append(nfk)
                    snopt[m.label].append(nsn)
        for close in closers:
            if close:
                close()
        for m in methods:
            row = {"robot": name, "method": m.label, "targets": len(tgts), "seeds": list(seeds), "probe": at}
            if m.solve is not None:
                row.update({"success": ok[m.label] / len(tgts), **stats_ms(times[m.label])})
                row.update({"fk_per_target": _mean(fk[m.label]), "snopt_per_target": _mean(snopt[m.label])})
            row["note"] = m.note
            rows.append(row)
            print(f"  ik {name:<16} {m.label:<26} {row.get('success')}  {row.get('median_ms')}", flush=True)
    return rows
