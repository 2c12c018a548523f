"""Dense sampling of a timed motion and its checks: no joint and no point of the arm moves
more than the options allow between samples, every sample keeps its clearance (a scene graph
distance query, independent of the optimizer's sampled constraints), and the last stretch is
straight."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Role

from ..collision import shape_radius
from .errors import MotionPlanningError


class StepBound:
    """How far any point of the arm moves between two postures, bounded from each moving
    body's origin motion and its rotation times the radius of its geometry."""

    def __init__(self, station):
        self.station = station
        inspector = station.scene_graph.model_inspector()
        plant = station.plant
        self.radius = {}
        for b in (i for m in station.model_instances for i in plant.GetBodyIndices(m)):
            fid = plant.GetBodyFrameIdIfExists(b)
            if fid is None:
                continue
            r = 0.0
            for gid in inspector.GetGeometries(fid, Role.kProximity):
                X = inspector.GetPoseInFrame(gid)
                r = max(
                    r, np.linalg.norm(X.translation()) + shape_radius(inspector.GetShape(gid), unknown=1.0)
                )
            if r > 0:
                self.radius[plant.get_body(b)] = r

    def poses(self, q) -> list:
        self.station.set_q(q)
        ctx = self.station.plant_context
        return [(b.EvalPoseInWorld(ctx), r) for b, r in self.radius.items()]

    def step(self, qa, qb, pa=None, pb=None) -> tuple:
        """Largest joint step [deg] and bound on any arm point's motion [m] from qa to qb."""
        pa = pa or self.poses(qa)
        pb = pb or self.poses(qb)
        point = 0.0
        for (Xa, r), (Xb, _) in zip(pa, pb, strict=True):
            angle = Xa.rotation().inverse().multiply(Xb.rotation()).ToAngleAxis().angle()
            point = max(point, np.linalg.norm(Xb.translation() - Xa.translation()) + angle * r)
        return float(np.degrees(np.max(np.abs(qb - qa)))), point


def sample(bound: StepBound, path, s_of_t, duration: float, t0: float, o) -> tuple:
    """Times and postures of a timed path, refined until every step is within the limits."""

    def q_at(t):
        return path.value(float(s_of_t.value(t).ravel()[0])).ravel()

    ts = list(np.linspace(0.0, duration, max(2, int(np.ceil(duration / o.sample_period)) + 1)))
    qs = [q_at(t) for t in ts]
    poses = [bound.poses(q) for q in qs]
    i = 0
    while i < len(ts) - 1:
        dq, dp = bound.step(qs[i], qs[i + 1], poses[i], poses[i + 1])
        if (dq > o.max_joint_step_deg or dp > o.max_point_step) and ts[i + 1] - ts[i] > 1e-6:
            tm = 0.5 * (ts[i] + ts[i + 1])
            qm = q_at(tm)
            ts.insert(i + 1, tm)
            qs.insert(i + 1, qm)
            poses.insert(i + 1, bound.poses(qm))
            continue
        i += 1
    return np.array(ts) + t0, np.array(qs)


def clearance(station, q, pre_index: int, o) -> tuple:
    """The least clearance over the samples and its pair; raises where it is below
    ``check_clearance``. Returns ``(distance, pair)``."""
    least, closest, worst = np.inf, None, 0
    for i, qi in enumerate(q):
        dist, pair = station.min_distance(qi, max_distance=o.query_distance, real=True)
        if dist < least:
            least, closest, worst = dist, pair, i
    if least < o.check_clearance:
        where = "on the straight stretch" if worst >= pre_index else "between home and the pre-grasp"
        raise MotionPlanningError(
            f"the motion collides {where}: {closest[0]} and {closest[1]} at {least * 1000:.1f} mm",
            MotionPlanningError.COLLISION,
            stretch=MotionPlanningError.APPROACH if worst >= pre_index else MotionPlanningError.TRANSFER,
        )
    return float(least), closest


def deviation(station, hand, p_HP, c_H, q, q_grasp) -> float:
    """Largest distance [m] of the pinch point from the straight line of the approach."""
    st = station
    st.set_q(q_grasp)
    X_WH = hand.CalcPoseInWorld(st.plant_context)
    p_g, axis = X_WH.multiply(p_HP), X_WH.rotation().multiply(c_H)
    dev = 0.0
    for qi in q:
        st.set_q(qi)
        p = hand.CalcPoseInWorld(st.plant_context).multiply(p_HP) - p_g
        dev = max(dev, float(np.linalg.norm(p - (p @ axis) * axis)))
    return dev
