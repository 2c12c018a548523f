"""The hand alone at a grasp: which rotations about the closing axis are collision-free.

A couple fixes the pinch point g and the closing axis +-y_G and leaves the rotation psi
about y_G free (METHOD.md section 4). Before any IK, the hand's own geometry (palm, fingers,
pads) is placed, free-floating, at every sampled (sign, psi) and checked against the object
and the table with the same margin as the IK. The collision-free arcs bound the approach
direction in the IK program, which is far cheaper for the solver than a distance constraint,
and a candidate with no free arc is rejected with the reason, without any IK.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, ProximityProperties, Role
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from .robot import Station


def perpendicular_basis(y: np.ndarray) -> tuple:
    """Two unit vectors e1, e2 with (e1, e2, y) right-handed; psi = 0 along e1."""
    a = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(a, y)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(y, e1)


@dataclass(frozen=True)
class ApproachArc:
    """A contiguous range of collision-free hand rotations for one sign of the closing axis."""

    sign: int  # +1: the hand's closing axis along +y_G; -1: along -y_G
    psi_center: float  # [rad]
    half_width: float  # [rad]
    approach_W: np.ndarray  # unit approach direction at psi_center


@dataclass(frozen=True)
class SweepResult:
    arcs: tuple  # of ApproachArc: widest first, the two signs alternating
    blocked_by: tuple  # when nothing is free: the geometry names in the way


class HandSweep:
    """A floating copy of the hand's collision geometry among the table and the object."""

    def __init__(self, station: Station, *, margin: float, psi_step_deg: float = 20.0):
        r = station.robot
        self.margin = float(margin)
        self.psi = np.radians(np.arange(0.0, 360.0, psi_step_deg))
        self.step = np.radians(psi_step_deg)
        hand_frame = station.frame(r.hand_frame)
        self.X_HB = hand_frame.GetFixedPoseInBodyFrame().inverse()  # body pose in H
        self._X_HB = self.X_HB.GetAsMatrix4()
        a = np.asarray(r.closing_axis_H, float)
        c = np.asarray(r.approach_axis_H, float)
        self.B_H = np.column_stack([a, c, np.cross(a, c)]) / np.linalg.norm(a)
        self.p_HP = np.asarray(r.p_HP, float)

        sp = station.plant
        inspector = station.scene_graph.model_inspector()
        hand_body = hand_frame.body()
        bodies = sp.GetBodiesWeldedTo(hand_body)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.body = plant.AddRigidBody("floating_hand", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
        pads, objects = [], []
        ctx = sp.CreateDefaultContext()
        for b in bodies:
            # Pose of body b relative to the hand body (fixed: they are welded).
            X_hb = hand_body.EvalPoseInWorld(ctx).inverse().multiply(b.EvalPoseInWorld(ctx))
            fid = sp.GetBodyFrameIdOrThrow(b.index())
            for gid in inspector.GetGeometries(fid, Role.kProximity):
                name = inspector.GetName(gid).split("::")[-1]
                new = plant.RegisterCollisionGeometry(
                    self.body,
                    X_hb.multiply(inspector.GetPoseInFrame(gid)),
                    inspector.GetShape(gid),
                    f"{b.name()}/{name}",
                    ProximityProperties(),
                )
                if gid in station.pad_geometry_ids:
                    pads.append(new)
        for name, X_WG, shape, is_obj in station.environment:
            gid = plant.RegisterCollisionGeometry(
                plant.world_body(), X_WG, shape, name, ProximityProperties()
            )
            if is_obj:
                objects.append(gid)
        plant.Finalize()
        if pads and objects:
            scene_graph.collision_filter_manager().Apply(
                CollisionFilterDeclaration().ExcludeBetween(GeometrySet(pads), GeometrySet(objects))
            )
        self.plant, self.scene_graph = plant, scene_graph
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = scene_graph.GetMyContextFromRoot(self.context)

    def X_WH(self, g: np.ndarray, y: np.ndarray, sign: int, psi: float, basis=None) -> RigidTransform:
        """Hand pose with the pinch point at g, closing axis along sign * y, rotation psi."""
        return RigidTransform(self._pose(g, y, sign, psi, basis or perpendicular_basis(y)))

    def _pose(self, g, y, sign, psi, basis) -> np.ndarray:
        """X_WH as a 4x4 matrix (plain numpy: this runs tens of thousands of times)."""
        e1, e2 = basis
        approach = np.cos(psi) * e1 + np.sin(psi) * e2
        close = sign * y
        third = np.array(
            [
                close[1] * approach[2] - close[2] * approach[1],
                close[2] * approach[0] - close[0] * approach[2],
                close[0] * approach[1] - close[1] * approach[0],
            ]
        )
        X = np.eye(4)
        X[:3, :3] = np.column_stack([close, approach, third]) @ self.B_H.T
        X[:3, 3] = g - X[:3, :3] @ self.p_HP
        return X

    def _blocked(self, X_WH: np.ndarray):
        """The distance pairs closer than the margin with the hand at X_WH (4x4)."""
        self.plant.SetFreeBodyPose(self.plant_context, self.body, RigidTransform(X_WH @ self._X_HB))
        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        return query, [
            d
            for d in query.ComputeSignedDistancePairwiseClosestPoints(self.margin)
            if d.distance < self.margin
        ]

    def blocking(self, X_WH: RigidTransform) -> list:
        """Names of the environment geometries closer than the margin to the hand."""
        query, close = self._blocked(X_WH.GetAsMatrix4())
        inspector = query.inspector()
        out = []
        for d in close:
            for gid in (d.id_A, d.id_B):
                if inspector.GetFrameId(gid) == inspector.world_frame_id():
                    out.append(inspector.GetName(gid).split("::")[-1])
        return out

    def sweep(self, g: np.ndarray, y: np.ndarray) -> SweepResult:
        """Collision-free arcs of psi for both signs of the closing axis.

        The rotations are sampled every ``psi_step_deg``; the edges of each free run are
        then found to an eighth of a step by bisection, so an arc is as wide as it really is.
        """
        e1, e2 = perpendicular_basis(y)
        arcs, blockers = [], set()
        for sign in (1, -1):

            def free_at(psi, sign=sign):
                return not self._blocked(self._pose(g, y, sign, psi, (e1, e2)))[1]

            free = np.array([free_at(psi) for psi in self.psi])
            arcs.extend(self._arcs(free, sign, e1, e2, free_at))
        # Widest first, alternating the two signs: the two signs need wrist rotations half
        # a turn apart, and often only one of them is within the joint limits.
        by_sign = [sorted((a for a in arcs if a.sign == s), key=lambda a: -a.half_width) for s in (1, -1)]
        arcs = [a for pair in zip(*by_sign, strict=False) for a in pair]
        if not arcs:  # name what is in the way, from a few rotations
            for sign in (1, -1):
                for psi in self.psi[:: max(1, len(self.psi) // 4)]:
                    blockers.update(self.blocking(self.X_WH(g, y, sign, psi, (e1, e2))))
        arcs += by_sign[0][len(by_sign[1]) :] + by_sign[1][len(by_sign[0]) :]
        return SweepResult(tuple(arcs), tuple(sorted(blockers)))

    def _edge(self, inside: float, outside: float, free_at, iterations: int = 3) -> float:
        """The last free rotation between a free one (inside) and a blocked one (outside)."""
        for _ in range(iterations):
            mid = 0.5 * (inside + outside)
            if free_at(mid):
                inside = mid
            else:
                outside = mid
        return inside

    def _arcs(self, free: np.ndarray, sign: int, e1, e2, free_at) -> list:
        n = len(free)
        if free.all():
            return [ApproachArc(sign, 0.0, np.pi, e1.copy())]
        start = int(np.argmin(free))  # a blocked sample: arcs start after it
        out, run = [], []
        for k in range(1, n + 1):
            i = (start + k) % n
            if free[i]:
                run.append(i)
            if (not free[i] or k == n) and run:
                first = self.psi[run[0]]
                last = first + self.step * (len(run) - 1)
                lo = self._edge(first, first - self.step, free_at)
                hi = self._edge(last, last + self.step, free_at)
                centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
                out.append(
                    ApproachArc(
                        sign,
                        float(centre),
                        float(max(half, self.step / 8)),
                        np.cos(centre) * e1 + np.sin(centre) * e2,
                    )
                )
                run = []
        return out
