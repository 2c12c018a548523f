"""The hand alone at a grasp: which rotations about the closing axis are collision-free.

A couple fixes the pinch point g and the closing axis +-y_G and leaves the rotation psi
about y_G free (METHOD.md section 4). Before any IK, the hand's own geometry (palm, fingers,
pads) is placed, free-floating, at every sampled (sign, psi) and checked against the object
and the table with the same margin as the IK. The collision-free arcs bound the approach
direction in the IK program, which is far cheaper for the solver than a distance constraint,
and a candidate with no free arc is rejected with the reason, without any IK.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Cylinder,
    GeometrySet,
    ProximityProperties,
    Role,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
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


def _outline(shape, X_HG: RigidTransform):
    """Points that fix a primitive shape placed at X_HG, with its kind and size; None for
    shapes (meshes, convex hulls, ...) that are not compared."""
    if isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        return ("box", tuple(np.sort(half))), X_HG.multiply(corners.T).T
    if isinstance(shape, Sphere):
        return ("sphere", shape.radius()), X_HG.translation()[None, :]
    if isinstance(shape, Cylinder | Capsule):
        ends = np.array([[0, 0, -0.5], [0, 0, 0.5]]) * shape.length()
        return (type(shape).__name__, shape.radius(), shape.length()), X_HG.multiply(ends.T).T
    return None


def half_turn_symmetric(geometry, p_HP: np.ndarray, c_H: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether turning the hand half a turn about its approach axis c_H through the pinch
    point p_HP maps its collision geometry (``[(shape, X_HG, is_pad), ...]``) onto itself,
    pads onto pads.

    Only boxes, spheres, cylinders and capsules are compared (by their corners, centres or
    end points); a hand with any other shape is taken as not symmetric.
    """
    c = np.asarray(c_H, float) / np.linalg.norm(c_H)
    R = 2.0 * np.outer(c, c) - np.eye(3)  # half a turn about c
    outlines = [_outline(shape, X) for shape, X, _ in geometry]
    if not outlines or any(o is None for o in outlines):
        return False
    # A pad may touch the object and the rest may not: a pad must map onto a pad.
    outlines = [((kind, pad), pts) for (kind, pts), (_, _, pad) in zip(outlines, geometry, strict=True)]
    unmatched = list(range(len(outlines)))
    for kind, pts in outlines:
        turned = (pts - p_HP) @ R.T + p_HP
        for j in unmatched:
            kind_j, pts_j = outlines[j]
            if kind_j == kind and len(pts_j) == len(turned):
                d = np.linalg.norm(turned[:, None, :] - pts_j[None, :, :], axis=-1)
                if np.all(d.min(axis=1) < tol) and np.all(d.min(axis=0) < tol):
                    unmatched.remove(j)
                    break
        else:
            return False
    return True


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
        self.X_BH = hand_frame.GetFixedPoseInBodyFrame()
        a = np.asarray(r.closing_axis_H, float)
        c = np.asarray(r.approach_axis_H, float)
        self.B_H = np.column_stack([a, c, np.cross(a, c)]) / np.linalg.norm(a)
        self.p_HP = np.asarray(r.p_HP, float)
        R_HB, p_HB = self.X_HB.rotation().matrix(), self.X_HB.translation()
        self._K = self.B_H.T @ R_HB  # hand body rotation from the (closing, approach, third) columns
        self._k = self.B_H.T @ (p_HB - self.p_HP)

        sp = station.plant
        inspector = station.scene_graph.model_inspector()
        hand_body = hand_frame.body()
        bodies = sp.GetBodiesWeldedTo(hand_body)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.body = plant.AddRigidBody("floating_hand", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
        pads, objects = [], []
        hand_geometry = []  # (shape, X_HG, is_pad): the hand's own geometry in its frame H
        ctx = sp.CreateDefaultContext()
        for b in bodies:
            # Pose of body b relative to the hand body (fixed: they are welded).
            X_hb = hand_body.EvalPoseInWorld(ctx).inverse().multiply(b.EvalPoseInWorld(ctx))
            fid = sp.GetBodyFrameIdOrThrow(b.index())
            for gid in inspector.GetGeometries(fid, Role.kProximity):
                name = inspector.GetName(gid).split("::")[-1]
                X_hG = X_hb.multiply(inspector.GetPoseInFrame(gid))
                pad = gid in station.pad_geometry_ids
                hand_geometry.append((inspector.GetShape(gid), self.X_HB.multiply(X_hG), pad))
                new = plant.RegisterCollisionGeometry(
                    self.body, X_hG, inspector.GetShape(gid), f"{b.name()}/{name}", ProximityProperties()
                )
                if pad:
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
        # (sign -1, psi) is the hand turned half a turn about its approach axis through the
        # pinch point; when that leaves its geometry unchanged, one sign's sweep serves both.
        self.symmetric = half_turn_symmetric(hand_geometry, self.p_HP, self.B_H[:, 1])
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = scene_graph.GetMyContextFromRoot(self.context)

    def X_WH(self, g: np.ndarray, y: np.ndarray, sign: int, psi: float, basis=None) -> RigidTransform:
        """Hand pose with the pinch point at g, closing axis along sign * y, rotation psi."""
        R_WB, p_WB = self._body_poses(self._rim(g, y, sign, basis), np.array([psi]))
        return RigidTransform(RotationMatrix(R_WB[0]), p_WB[0]).multiply(self.X_BH)

    def _rim(self, g, y, sign, basis=None) -> tuple:
        """What the hand poses about one couple share: g, the closing axis and the unit
        vectors that the approach and third hand axes are made of."""
        e1, e2 = basis or perpendicular_basis(y)
        close = sign * np.asarray(y, float)
        return np.asarray(g, float), close, e1, e2, np.cross(close, e1), np.cross(close, e2)

    def _body_poses(self, rim: tuple, psi: np.ndarray) -> tuple:
        """Rotations (n, 3, 3) and positions (n, 3) of the hand body at each psi (n,).

        The hand frame's columns in W are (closing, approach, third) times B_H^T; its body
        pose follows by X_HB, folded into the constants K and k (plain numpy: this runs tens
        of thousands of times)."""
        g, close, e1, e2, f1, f2 = rim
        cos, sin = np.cos(psi)[:, None], np.sin(psi)[:, None]
        approach, third = cos * e1 + sin * e2, cos * f1 + sin * f2
        M = np.stack([np.broadcast_to(close, approach.shape), approach, third], axis=-1)
        return M @ self._K, g + M @ self._k

    def _blocked(self, R_WB: np.ndarray, p_WB: np.ndarray):
        """The distance pairs closer than the margin with the hand body at (R_WB, p_WB)."""
        self.plant.SetFreeBodyPose(self.plant_context, self.body, RigidTransform(RotationMatrix(R_WB), p_WB))
        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        return query, [
            d
            for d in query.ComputeSignedDistancePairwiseClosestPoints(self.margin)
            if d.distance < self.margin
        ]

    def blocking(self, X_WH: RigidTransform) -> list:
        """Names of the environment geometries closer than the margin to the hand."""
        X_WB = X_WH.multiply(self.X_HB)
        query, close = self._blocked(X_WB.rotation().matrix(), X_WB.translation())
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
        A half-turn symmetric hand (see :func:`half_turn_symmetric`) is swept for one sign
        and its arcs serve the other.
        """
        e1, e2 = perpendicular_basis(y)
        arcs = []
        for sign in (1, -1):
            if sign == -1 and self.symmetric:
                arcs.extend(dataclasses.replace(a, sign=-1) for a in list(arcs))
                continue

            rim = self._rim(g, y, sign, (e1, e2))

            def free_at(psi, rim=rim):
                R, p = self._body_poses(rim, np.array([psi]))
                return not self._blocked(R[0], p[0])[1]

            free = np.array(
                [not self._blocked(R, p)[1] for R, p in zip(*self._body_poses(rim, self.psi), strict=True)]
            )
            arcs.extend(self._arcs(free, sign, e1, e2, free_at))
        # Widest first, alternating the two signs: the two signs need wrist rotations half
        # a turn apart, and often only one of them is within the joint limits.
        by_sign = [sorted((a for a in arcs if a.sign == s), key=lambda a: -a.half_width) for s in (1, -1)]
        arcs = [a for pair in zip(*by_sign, strict=False) for a in pair]
        arcs += by_sign[0][len(by_sign[1]) :] + by_sign[1][len(by_sign[0]) :]
        return SweepResult(tuple(arcs), self._blockers(g, y, arcs))

    def _blockers(self, g, y, arcs) -> tuple:
        """When no rotation is free: the geometry names in the way, from a few rotations."""
        if arcs:
            return ()
        found = set()
        for sign in (1,) if self.symmetric else (1, -1):
            for psi in self.psi[:: max(1, len(self.psi) // 4)]:
                found.update(self.blocking(self.X_WH(g, y, sign, psi)))
        return tuple(sorted(found))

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
