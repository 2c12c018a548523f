"""IK on reachable pose targets: our production IK, a naive single-seed Drake solve, and the
peers ikpy and pybullet (the optional ``bench`` extra), all judged by one forward-kinematics
check: 1 mm and 1 deg, within the joint limits."""

from __future__ import annotations

import time

import numpy as np
from pydrake.math import RigidTransform

from drake_grasp.ik import PoseIK
from drake_grasp.robot import Station
from drake_grasp.robots import get_robot, shipped_robots

from .common import stats_ms


def targets(station: Station, n: int, seed: int = 0) -> list:
    """n collision-free random postures (self and table) and their hand poses."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = rng.uniform(station.q_lower, station.q_upper)
        if station.min_distance(q, max_distance=0.0)[0] < 0:
            continue
        station.set_q(q)
        out.append((q, station.pose(station.robot.hand_frame)))
    return out


def _judge(ik: PoseIK, q, X) -> bool:
    return ik.check(np.asarray(q, float), X)


def run_drake(station, tgts, restarts: int) -> dict:
    ik = PoseIK(station, station.robot.hand_frame, restarts=restarts)
    ok, times = 0, []
    for i, (_, X) in enumerate(tgts):
        t = time.perf_counter()
        success, q, _ = ik.solve(X, index=i)
        times.append(time.perf_counter() - t)
        ok += success and _judge(ik, q, X)
    return {"success": ok / len(tgts), **stats_ms(times)}


def _hand_link_pose(station, X_WH: RigidTransform) -> np.ndarray:
    frame = station.frame(station.robot.hand_frame)
    return X_WH.multiply(frame.GetFixedPoseInBodyFrame().inverse()).GetAsMatrix4()


def run_ikpy(station, tgts) -> dict:
    try:
        import ikpy.chain
    except ImportError:
        return {"note": "ikpy not installed (pip install -e '.[bench]')"}
    import warnings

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
    ik = PoseIK(station, spec.hand_frame)
    home = np.zeros(len(names))
    for n, v in zip(spec.joint_names, spec.home_q, strict=True):
        home[index[n]] = v
    # ikpy starts at the root link: express the targets in it (the weld to the world is skipped).
    X_RW = station.plant.GetBodyByName(root).EvalPoseInWorld(station.plant_context).inverse().GetAsMatrix4()
    ok, times = 0, []
    for _, X in tgts:
        T = X_RW @ _hand_link_pose(station, X)
        t = time.perf_counter()
        sol = chain.inverse_kinematics_frame(T, initial_position=home, orientation_mode="all")
        times.append(time.perf_counter() - t)
        q = station.q_full(np.array([sol[index[n]] for n in spec.joint_names]))
        ok += _judge(ik, q, X)
    return {"success": ok / len(tgts), **stats_ms(times), "note": f"end link {hand_body}"}


def run_pybullet(station, tgts) -> dict:
    try:
        import pybullet as pb
    except ImportError:
        return {"note": "pybullet not installed (pip install -e '.[bench]')"}
    spec = station.robot
    import re
    import tempfile
    from pathlib import Path

    # pybullet cannot read a joint to "world": drop the weld and place the root link instead.
    root = station.plant.GetJointByName(spec.joint_names[0]).parent_body()
    X_WR = root.EvalPoseInWorld(station.plant_context)
    text = re.sub(
        r'<joint name="[^"]*" type="fixed"><parent link="world"/>.*?</joint>', "", spec.model_file.read_text()
    )
    tmp = Path(tempfile.mkdtemp()) / spec.model_file.name
    tmp.write_text(text)
    client = pb.connect(pb.DIRECT)
    try:
        from scipy.spatial.transform import Rotation

        body = pb.loadURDF(
            str(tmp),
            basePosition=X_WR.translation().tolist(),
            baseOrientation=Rotation.from_matrix(X_WR.rotation().matrix()).as_quat().tolist(),
            useFixedBase=True,
            physicsClientId=client,
        )
        joints = {
            pb.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
            for j in range(pb.getNumJoints(body, physicsClientId=client))
        }
        links = {pb.getJointInfo(body, j, physicsClientId=client)[12].decode(): j for j in joints.values()}
        hand = links[station.frame(spec.hand_frame).body().name()]
        movable = [
            j
            for j in range(pb.getNumJoints(body, physicsClientId=client))
            if pb.getJointInfo(body, j, physicsClientId=client)[2] != pb.JOINT_FIXED
        ]
        order = [movable.index(joints[n]) for n in spec.joint_names]
        ik = PoseIK(station, spec.hand_frame)
        ok, times = 0, []
        for _, X in tgts:
            for n, v in zip(spec.joint_names, spec.home_q, strict=True):
                pb.resetJointState(body, joints[n], v, physicsClientId=client)
            T = _hand_link_pose(station, X)
            quat = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
            t = time.perf_counter()
            sol = pb.calculateInverseKinematics(
                body,
                hand,
                T[:3, 3].tolist(),
                quat.tolist(),
                maxNumIterations=1000,
                residualThreshold=1e-6,
                physicsClientId=client,
            )
            times.append(time.perf_counter() - t)
            q = station.q_full(np.array([sol[k] for k in order]))
            ok += _judge(ik, q, X)
    finally:
        pb.disconnect(client)
    return {"success": ok / len(tgts), **stats_ms(times), "note": "damped least squares; no joint limits"}


def run(n: int = 1000, robots=None, peers: bool = True, probe=None) -> list:
    rows = []
    for name in robots or shipped_robots():
        station = Station(get_robot(name))
        tgts = targets(station, n)
        at = probe.read(f"IK {name}") if probe else None
        methods = [
            ("drake-grasp (10 seeds)", lambda s=station, t=tgts: run_drake(s, t, 10)),
            ("Drake, one seed", lambda s=station, t=tgts: run_drake(s, t, 1)),
        ]
        if peers:
            methods += [
                ("ikpy", lambda s=station, t=tgts: run_ikpy(s, t)),
                ("pybullet", lambda s=station, t=tgts: run_pybullet(s, t)),
            ]
        for label, fn in methods:
            r = fn()
            rows.append({"robot": name, "method": label, "targets": n, **r, "probe": at})
            print(f"  ik {name:<16} {label:<24} {r.get('success')}", flush=True)
    return rows
