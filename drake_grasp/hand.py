"""The hand alone at a grasp: where its pads may hold the object, and which rotations about
the closing axis are collision-free.

A couple fixes the grasp centre g and the closing axis +-y_G and leaves the rotation psi
about y_G free (docs/method.md, "Hand pose"). The couple's line must cross both pads' faces:
anywhere on the rectangle the two pads share (:class:`PadFace`), not only at their centres.
Before any IK, the hand's own geometry (palm, fingers, pads) is placed, free-floating, at
every sampled (sign, psi) and checked against the object, the obstacles and the table with
the IK's margins; where the pad centre is blocked, other points of the pad face are tried
(a small part on a table is held near the fingertips or the pads' lower edge). The
collision-free arcs bound the approach direction in the IK program, which is far cheaper for
the solver than a distance constraint, and a candidate with no free arc is rejected with the
hand geometry in the way, without any IK.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    ProximityProperties,
    Role,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from .collision import register_environment
from .hand_shape import (
    _cross,
    half_turn_symmetric,
    hull_points,
    pad_face,
    perpendicular_basis,
)
from .station import Station


@dataclass(frozen=True)
class ApproachArc:
    """A contiguous range of collision-free hand rotations for one sign of the closing axis."""

    sign: int  # +1: the hand's closing axis along +y_G; -1: along -y_G
    psi_center: float  # [rad]
    half_width: float  # [rad]
    approach_W: np.ndarray  # unit approach direction at psi_center
    slide: tuple = (0.0, 0.0)  # (a, t) on the pad face [m] where the hand is free at psi_center


@dataclass(frozen=True)
class SweepResult:
    arcs: tuple  # of ApproachArc: widest first, the two signs alternating
    blocked_by: tuple  # when nothing is free: "hand geometry and scene geometry at d mm", nearest first


class HandSweep:
    """A floating copy of the hand's collision geometry (on its link L) among the table, the
    object and the obstacles."""

    def __init__(
        self, station: Station, *, margin: float, psi_step_deg: float = 20.0, pad_inset: float = 0.001
    ):
        r = station.robot
        self.margin = float(margin)
        self.psi = np.radians(np.arange(0.0, 360.0, psi_step_deg))
        self.step = np.radians(psi_step_deg)
        hand_frame = station.frame(r.hand_frame)
        self.X_HL = hand_frame.GetFixedPoseInBodyFrame().inverse()  # pose of the hand link L in H
        self.X_LH = hand_frame.GetFixedPoseInBodyFrame()
        a = np.asarray(r.closing_axis_H, float)
        c = np.asarray(r.approach_axis_H, float)
        self.R_HA = np.column_stack([a, c, np.cross(a, c)]) / np.linalg.norm(a)
        self.p_HP = np.asarray(r.p_HP, float)
        R_HL, p_HL = self.X_HL.rotation().matrix(), self.X_HL.translation()
        self._K = self.R_HA.T @ R_HL  # hand body rotation from the (closing, approach, third) columns
        self._k = self.R_HA.T @ (p_HL - self.p_HP)

        sp = station.plant
        inspector = station.scene_graph.model_inspector()
        hand_body = hand_frame.body()
        bodies = sp.GetBodiesWeldedTo(hand_body)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.body = plant.AddRigidBody("floating_hand", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
        pads = []
        hand_geometry = []  # (shape, X_HG, is_pad): the hand's own geometry in its frame H
        points, owners = [], []  # hull points of the hand's geometry in the hand body frame
        ctx = sp.CreateDefaultContext()
        for b in bodies:
            # Pose of body b relative to the hand body (fixed: they are welded).
            X_Lb = hand_body.EvalPoseInWorld(ctx).inverse().multiply(b.EvalPoseInWorld(ctx))
            fid = sp.GetBodyFrameIdOrThrow(b.index())
            for gid in inspector.GetGeometries(fid, Role.kProximity):
                name = inspector.GetName(gid).split("::")[-1]
                X_LG = X_Lb.multiply(inspector.GetPoseInFrame(gid))
                pad = gid in station.pad_geometry_ids
                hand_geometry.append((inspector.GetShape(gid), self.X_HL.multiply(X_LG), pad))
                pts = X_LG.multiply(hull_points(inspector.GetShape(gid)).T).T
                points.append(pts)
                owners += [f"{b.name()}/{name}"] * len(pts)
                new = plant.RegisterCollisionGeometry(
                    self.body, X_LG, inspector.GetShape(gid), f"{b.name()}/{name}", ProximityProperties()
                )
                if pad:
                    pads.append(new)
        self._points_B = np.vstack(points)
        self._owners = owners
        self._table = None  # (lo_xy, hi_xy, top_z): checked in numpy, not by the scene graph
        # The station's measure (see Station): the table's box is lowered, the object counts
        # this much farther than it is.
        self.support_offset, self.object_offset = station.support_offset, station.object_offset
        rest = []
        for name, X_WG, shape, is_obj in station.environment:
            if name == "table" and isinstance(shape, Box):
                half = 0.5 * np.array([shape.width(), shape.depth()])
                xy, top = X_WG.translation()[:2], X_WG.translation()[2] + 0.5 * shape.height()
                self._table = (xy - half, xy + half, float(top))
            else:
                rest.append((name, X_WG, shape, is_obj))
        objects = register_environment(plant, rest)
        self._object_ids = frozenset(objects)
        self._object_names = frozenset(station.object_geometry_names)
        plant.Finalize()
        if pads and objects:
            scene_graph.collision_filter_manager().Apply(
                CollisionFilterDeclaration().ExcludeBetween(GeometrySet(pads), GeometrySet(objects))
            )
        self.plant, self.scene_graph = plant, scene_graph
        self.pad_face = pad_face(hand_geometry, self.p_HP, a, c, inset=pad_inset)
        self._slides = self.pad_face.samples()
        # Farthest any other pad-face point moves the hand from where the first puts it [m].
        self._slide_reach = float(np.max(np.linalg.norm(self._slides - self._slides[0], axis=1)))
        # (sign -1, psi) is the hand turned half a turn about its approach axis through the
        # pinch point; when that leaves its geometry unchanged, one sign's sweep serves both.
        self.symmetric = half_turn_symmetric(hand_geometry, self.p_HP, self.R_HA[:, 1])
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.sg_context = scene_graph.GetMyContextFromRoot(self.context)

    def X_WH(
        self, g: np.ndarray, y: np.ndarray, sign: int, psi: float, basis=None, slide=(0.0, 0.0)
    ) -> RigidTransform:
        """Hand pose with the contact line through g, closing axis along sign * y, rotation
        psi, and the line crossing the pad face at ``slide`` (a, t) [m] from the pinch point."""
        R_WL, p_WL = self._body_poses(self._rim(g, y, sign, basis), np.array([psi]), slide)
        return RigidTransform(RotationMatrix(R_WL[0]), p_WL[0]).multiply(self.X_LH)

    def _rim(self, g, y, sign, basis=None) -> tuple:
        """What the hand poses about one couple share: g, the closing axis and the unit
        vectors that the approach and third hand axes are made of."""
        e1, e2 = basis or perpendicular_basis(y)
        close = sign * np.asarray(y, float)
        return np.asarray(g, float), close, e1, e2, _cross(close, e1), _cross(close, e2)

    def _body_poses(self, rim: tuple, psi: np.ndarray, slide=(0.0, 0.0)) -> tuple:
        """Rotations (n, 3, 3) and positions (n, 3) of the hand body at each psi (n,), with
        the hand point ``p_HP + a c_H + t e_H`` of ``slide = (a, t)`` on the couple's line at g.

        The hand frame's columns in W are (closing, approach, third) times R_HA^T; its body
        pose follows by X_HL, folded into the constants K and k (plain numpy: this runs tens
        of thousands of times)."""
        g, close, e1, e2, f1, f2 = rim
        cos, sin = np.cos(psi)[:, None], np.sin(psi)[:, None]
        approach, third = cos * e1 + sin * e2, cos * f1 + sin * f2
        M = np.stack([np.broadcast_to(close, approach.shape), approach, third], axis=-1)
        k = self._k - np.array([0.0, slide[0], slide[1]])
        return M @ self._K, g + M @ k

    def _blocked(self, R_WL: np.ndarray, p_WL: np.ndarray):
        """``(query, [(distance, pair)])``: the pairs closer than the margin with the hand body
        at (R_WL, p_WL), their distances in the station's measure (the object's counted
        ``object_offset`` farther)."""
        self.plant.SetFreeBodyPose(self.plant_context, self.body, RigidTransform(RotationMatrix(R_WL), p_WL))
        query = self.scene_graph.get_query_output_port().Eval(self.sg_context)
        # Ask a millimetre beyond the margin: the broad phase may drop pairs at its cut-off.
        reach = self.margin + 0.001 + max(0.0, -self.object_offset)
        close = []
        for d in query.ComputeSignedDistancePairwiseClosestPoints(reach):
            dist = d.distance + (self.object_offset if {d.id_A, d.id_B} & self._object_ids else 0.0)
            if dist < self.margin:
                close.append((dist, d))
        return query, close

    def real_distance(self, scene: str, distance: float) -> float:
        """The real distance [m] to the scene geometry named ``scene`` of a distance in the
        station's measure."""
        if scene == "table":
            return distance - self.support_offset
        return distance - (self.object_offset if scene in self._object_names else 0.0)

    def scene_gaps(self, R_WL: np.ndarray, p_WL: np.ndarray) -> np.ndarray:
        """The hand's least distance [m] to the object and the obstacles (the table aside) at
        each hand body pose (n, 3, 3), (n, 3), in the station's measure; inf where every pair
        is beyond the margin."""
        out = np.full(len(p_WL), np.inf)
        for k in range(len(p_WL)):
            out[k] = min((dist for dist, _ in self._blocked(R_WL[k], p_WL[k])[1]), default=np.inf)
        return out

    def body_poses(self, g, y, sign: int, psi: np.ndarray, basis=None, slide=(0.0, 0.0)) -> tuple:
        """Rotations (n, 3, 3) and positions (n, 3) of the hand body at each rotation psi (n,)
        about the couple (g, y) (as :meth:`X_WH`)."""
        return self._body_poses(self._rim(g, y, sign, basis), np.asarray(psi, float), slide)

    def blocking(self, X_WH: RigidTransform) -> list:
        """Names of the environment geometries closer than the margin to the hand."""
        return [scene for _, scene, _ in self.blocking_pairs(X_WH)]

    def blocking_pairs(self, X_WH: RigidTransform) -> list:
        """``(hand geometry, scene geometry, distance [m])`` of every pair closer than the
        margin with the hand at X_WH (distances in the station's measure: see
        :meth:`real_distance`)."""
        X_WL = X_WH.multiply(self.X_HL)
        out = self._pairs(*self._blocked(X_WL.rotation().matrix(), X_WL.translation()))
        gap, k = self.table_gaps(X_WL.rotation().matrix()[None], X_WL.translation()[None])
        if gap[0] < self.margin:
            out.append((self._owners[k[0]], "table", float(gap[0])))
        return out

    @staticmethod
    def _pairs(query, close) -> list:
        """``(hand geometry, scene geometry, distance)`` of the close pairs of a query."""
        inspector = query.inspector()
        out = []
        for dist, d in close:
            names = {}
            for gid in (d.id_A, d.id_B):
                key = "scene" if inspector.GetFrameId(gid) == inspector.world_frame_id() else "hand"
                names[key] = inspector.GetName(gid).split("::")[-1]
            if "scene" in names and "hand" in names:
                out.append((names["hand"], names["scene"], float(dist)))
        return out

    def table_gaps(self, R_WL: np.ndarray, p_WL: np.ndarray) -> tuple:
        """Height above the table top of the lowest hand point over the table, for each hand
        body pose (n, 3, 3), (n, 3); +inf where no point is over it. Returns ``(gaps, which)``
        with the index of that point. The table is a box whose top is the support surface: a
        hand point over its footprint keeps the margin when it is that high above the top."""
        n = len(p_WL)
        if self._table is None:
            return np.full(n, np.inf), np.zeros(n, int)
        lo, hi, top = self._table
        w = np.matmul(R_WL, self._points_B.T).transpose(0, 2, 1) + p_WL[:, None, :]
        over = np.all((w[..., :2] >= lo - self.margin) & (w[..., :2] <= hi + self.margin), axis=-1)
        z = np.where(over, w[..., 2] - top, np.inf)
        k = np.argmin(z, axis=1)
        return z[np.arange(n), k], k

    def sweep(self, g: np.ndarray, y: np.ndarray) -> SweepResult:
        """Collision-free arcs of psi for both signs of the closing axis.

        The rotations are sampled every ``psi_step_deg``; a rotation is free when the hand
        is free with the contact line at the pinch point or, failing that, at one of the
        other sample points of the pad face (:meth:`PadFace.samples`). The edges of each free
        run are then found to an eighth of a step by bisection, so an arc is as wide as it
        really is. A half-turn symmetric hand (see :func:`half_turn_symmetric`) is swept for
        one sign and its arcs serve the other (with the pad-face point mirrored across).
        """
        e1, e2 = perpendicular_basis(y)
        arcs = []
        for sign in (1, -1):
            if sign == -1 and self.symmetric:
                arcs.extend(
                    dataclasses.replace(a, sign=-1, slide=(a.slide[0], -a.slide[1])) for a in list(arcs)
                )
                continue
            rim = self._rim(g, y, sign, (e1, e2))
            slides = self._free_slides(rim, self.psi)
            arcs.extend(self._arcs(slides, sign, e1, e2, rim))
        # Widest first, alternating the two signs: the two signs need wrist rotations half
        # a turn apart, and often only one of them is within the joint limits.
        by_sign = [sorted((a for a in arcs if a.sign == s), key=lambda a: -a.half_width) for s in (1, -1)]
        arcs = [a for pair in zip(*by_sign, strict=False) for a in pair]
        arcs += by_sign[0][len(by_sign[1]) :] + by_sign[1][len(by_sign[0]) :]
        return SweepResult(tuple(arcs), self.blockers(g, y, arcs))

    def _free_slide(self, rim, psi: float):
        """The first pad-face point (a, t) at which the hand at rotation psi is free, or None."""
        return self._free_slides(rim, np.array([psi]))[0]

    def _free_slides(self, rim, psi: np.ndarray) -> list:
        """For each rotation, the first pad-face point (a, t) at which the hand is free, or None.

        The pinch point is tried at every rotation first; the other points only where the
        hand misses the margin there by less than the pad face could move it. The table is
        checked in numpy for all poses at once; the scene graph is asked only about the
        poses that clear the table, in order, until one is free."""
        out = [None] * len(psi)
        short = np.zeros(len(psi))  # how far the hand at the pinch point misses the margin [m]
        R, p = self._grid(rim, psi, self._slides[:1])
        gaps = self.table_gaps(R, p)[0]
        for i in range(len(psi)):
            short[i] = max(0.0, self.margin - gaps[i])
            if short[i] == 0.0:
                close = self._blocked(R[i], p[i])[1]
                if not close:
                    out[i] = (float(self._slides[0][0]), float(self._slides[0][1]))
                    continue
                short[i] = self.margin - min(dist for dist, _ in close)
        todo = np.array([i for i in range(len(psi)) if out[i] is None and short[i] <= self._slide_reach], int)
        if not len(todo) or len(self._slides) < 2:
            return out
        stage = self._slides[1:]
        m = len(stage)
        R, p = self._grid(rim, psi[todo], stage)
        clear = (self.table_gaps(R, p)[0] >= self.margin).reshape(len(todo), m)
        for row, i in enumerate(todo):
            for j in np.flatnonzero(clear[row]):
                if not self._blocked(R[row * m + j], p[row * m + j])[1]:
                    out[i] = (float(stage[j][0]), float(stage[j][1]))
                    break
        return out

    def _grid(self, rim, psi: np.ndarray, slides: np.ndarray) -> tuple:
        """Hand body poses for every rotation (n,) and pad-face point (m, 2), rotation-major:
        ``(R (n m, 3, 3), p (n m, 3))``."""
        n, m = len(psi), len(slides)
        g, close, e1, e2, f1, f2 = rim
        cos, sin = np.cos(psi)[:, None], np.sin(psi)[:, None]
        approach, third = cos * e1 + sin * e2, cos * f1 + sin * f2
        M = np.stack([np.broadcast_to(close, approach.shape), approach, third], axis=-1)  # (n, 3, 3)
        k = self._k - np.column_stack([np.zeros(m), slides])  # (m, 3)
        R = np.repeat(M @ self._K, m, axis=0)
        p = (g + np.matmul(M, k.T).transpose(0, 2, 1)).reshape(n * m, 3)
        return R, p

    def blockers(self, g, y, arcs) -> tuple:
        """When no rotation is free: what is in the way, from a few rotations, the nearest
        pair of each scene geometry first ("hand/palm and table at -3.2 mm")."""
        if arcs:
            return ()
        nearest = {}
        basis = perpendicular_basis(y)
        for sign in (1,) if self.symmetric else (1, -1):
            rim = self._rim(g, y, sign, basis)
            R, p = self._body_poses(rim, self.psi[:: max(1, len(self.psi) // 4)])
            found = []
            gaps, which = self.table_gaps(R, p)
            for Rk, pk, gap, k in zip(R, p, gaps, which, strict=True):
                if gap < self.margin:
                    found.append((self._owners[k], "table", float(gap)))
                found += self._pairs(*self._blocked(Rk, pk))
            for hand, scene, d in found:
                if scene not in nearest or d < nearest[scene][1]:
                    nearest[scene] = (hand, d)
        order = sorted(nearest.items(), key=lambda kv: kv[1][1])
        return tuple(
            f"{hand} and {scene} at {self.real_distance(scene, d) * 1000:.1f} mm"
            for scene, (hand, d) in order
        )

    def _edge(self, inside: float, outside: float, rim, iterations: int = 3) -> float:
        """The last free rotation between a free one (inside) and a blocked one (outside)."""
        for _ in range(iterations):
            mid = 0.5 * (inside + outside)
            if self._free_slide(rim, mid) is not None:
                inside = mid
            else:
                outside = mid
        return inside

    def _arcs(self, slides: list, sign: int, e1, e2, rim) -> list:
        """The runs of free samples as arcs, their edges refined by bisection."""
        free = np.array([sl is not None for sl in slides])
        n = len(free)
        if free.all():
            return [ApproachArc(sign, 0.0, np.pi, e1.copy(), slides[0])]
        start = int(np.argmin(free))  # a blocked sample: arcs start after it
        out, run = [], []
        for k in range(1, n + 1):
            i = (start + k) % n
            if free[i]:
                run.append(i)
            if (not free[i] or k == n) and run:
                first = self.psi[run[0]]
                last = first + self.step * (len(run) - 1)
                lo = self._edge(first, first - self.step, rim)
                hi = self._edge(last, last + self.step, rim)
                centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
                slide = self._free_slide(rim, centre) or slides[run[len(run) // 2]]
                out.append(
                    ApproachArc(
                        sign,
                        float(centre),
                        float(max(half, self.step / 8)),
                        np.cos(centre) * e1 + np.sin(centre) * e2,
                        slide,
                    )
                )
                run = []
        return out
