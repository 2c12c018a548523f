"""What a robot file may leave out, derived from the model, and the checks of what it gives.

- Shoulder, elbow and wrist centres from the joint axes at the home posture: the shoulder
  where the first two axes come closest, the wrist where the last two do (or the two before
  them, when those meet and the last two do not, as on an arm whose flange roll is offset),
  the elbow on the axis farthest from both, where it comes closest to its neighbour's axis.
- The pinch point (midway between the pads' facing faces, at the centre of their overlap),
  the closing axis (pad A to pad B) and the approach axis (from the wrist centre to the pinch
  point, square to the closing axis), from the pads.
- The hand's geometry (pad gap, pinch point to palm, the largest object radius that fits),
  and the refusals: a pinch point off the pads, one that disagrees with the pinch frame, an
  approach axis pointing into the palm, centres off the joint axes.

Everything here reads a finalized plant at the home posture through an object with
``plant``, ``scene_graph``, ``context`` and ``plant_context`` (a station or a scratch one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Ellipsoid, Mesh, Role, Sphere

from .errors import ModelError

ON_AXIS_TOL = 0.005  # [m] a declared centre this close to a joint axis lies on it
MEET_TOL = 0.001  # [m] two axes this close meet


# -- joint axes ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    joint: str
    p_W: np.ndarray  # a point of the axis at home [m]
    u_W: np.ndarray  # unit direction
    parent: str  # body names
    child: str

    def distance(self, p) -> float:
        d = np.asarray(p, float) - self.p_W
        return float(np.linalg.norm(d - (d @ self.u_W) * self.u_W))


def joint_axes(st, names) -> list:
    """The listed joints' axes in the world at the station's current posture."""
    out = []
    for n in names:
        j = st.plant.GetJointByName(n)
        if j.type_name() != "revolute":
            raise ModelError(
                f"joint {n!r} is {j.type_name()}: the centres are derived from revolute joint axes; "
                "name frames.shoulder, frames.elbow and frames.wrist"
            )
        X = j.frame_on_child().CalcPoseInWorld(st.plant_context)
        u = X.rotation().multiply(np.asarray(j.revolute_axis(), float))
        out.append(
            Axis(
                n,
                X.translation().copy(),
                u / np.linalg.norm(u),
                j.parent_body().name(),
                j.child_body().name(),
            )
        )
    return out


def closest_points(a: Axis, b: Axis):
    """The closest points of two axes (on a, on b), or None when they are parallel."""
    w = a.p_W - b.p_W
    c = float(a.u_W @ b.u_W)
    den = 1.0 - c * c
    if den < 1e-10:
        return None
    s = (c * (b.u_W @ w) - (a.u_W @ w)) / den
    t = ((b.u_W @ w) - c * (a.u_W @ w)) / den
    return a.p_W + s * a.u_W, b.p_W + t * b.u_W


@dataclass(frozen=True)
class Centre:
    role: str
    p_W: np.ndarray  # at home
    body: str  # the body it moves with
    joints: tuple  # the joint axes it was derived from


def derive_centres(axes: list) -> dict:
    """Shoulder, elbow and wrist centres from the joint axes (see the module docstring)."""
    n = len(axes)
    if n < 4:
        raise ModelError(
            f"cannot derive the centres of a {n}-joint arm; name frames.shoulder, elbow and wrist"
        )
    pts = closest_points(axes[0], axes[1])
    if pts is None:
        raise ModelError(
            f"the first two joint axes ({axes[0].joint}, {axes[1].joint}) are parallel: no shoulder centre "
            "can be derived; name frames.shoulder"
        )
    S = Centre("shoulder", 0.5 * (pts[0] + pts[1]), axes[1].parent, (axes[0].joint, axes[1].joint))

    def pair(i):
        p = closest_points(axes[i], axes[i + 1])
        return None if p is None else (float(np.linalg.norm(p[0] - p[1])), 0.5 * (p[0] + p[1]), i)

    last, before = pair(n - 2), pair(n - 3)
    use = last
    if last is None or (before is not None and last[0] > MEET_TOL and before[0] <= MEET_TOL):
        use = before
    if use is None:
        raise ModelError("the last three joint axes are parallel: no wrist centre; name frames.wrist")
    _, p_W, i = use
    W = Centre("wrist", p_W, axes[i].child, (axes[i].joint, axes[i + 1].joint))
    middle = range(2, i) if i > 2 else range(1, i + 1)
    k = max(middle, key=lambda m: min(axes[m].distance(S.p_W), axes[m].distance(W.p_W)))
    e = axes[k]
    for other in (axes[k - 1], axes[k + 1]):
        p = closest_points(e, other)
        if p is not None:
            p_E = p[0]
            break
    else:
        d = S.p_W - e.p_W
        p_E = e.p_W + (d @ e.u_W) * e.u_W
    E = Centre("elbow", p_E, e.child, (e.joint,))
    return {"shoulder": S, "elbow": E, "wrist": W}


def check_centres(st, names, declared: dict) -> dict:
    """Each declared centre (role -> frame name) must lie on a joint axis of its group: the
    shoulder on one of the first two, the wrist on one of the last three, the elbow on any.
    Returns the distance of each from its nearest axis in the group."""
    axes = joint_axes(st, names)
    groups = {"shoulder": axes[:2], "elbow": axes, "wrist": axes[-3:]}
    out = {}
    for role, frame in declared.items():
        p = st.frame(frame).CalcPoseInWorld(st.plant_context).translation()
        near = min(groups[role], key=lambda a: a.distance(p))
        d = near.distance(p)
        out[role] = (d, near.joint)
        if d > ON_AXIS_TOL:
            try:
                derived = derive_centres(axes)[role]
                hint = (
                    f"; derived from the axes: ({', '.join(f'{v:.3f}' for v in derived.p_W)}) m on "
                    f"{derived.body} (leave frames.{role} out to use it)"
                )
            except ModelError:
                hint = ""
            which = {"shoulder": "first two", "elbow": "", "wrist": "last three"}[role]
            raise ModelError(
                f"frames.{role} {frame!r} lies {d * 1000:.1f} mm from the nearest "
                f"{which + ' ' if which else ''}joint axis ({near.joint}); a {role} centre lies on its "
                f"joints' axes{hint}"
            )
    return out


# -- the elbow's plane -----------------------------------------------------------------------------
PLANE_ANGLE_TOL = 1e-3  # [rad] axes this close are parallel or square
PLANE_TOL = 0.001  # [m] a point this close to the plane lies in it


@dataclass(frozen=True)
class ElbowPlane:
    """The shoulder, elbow and wrist centres stay in one plane that contains the first joint's
    axis, in every posture: the other joints that move them turn about axes normal to it (the
    UR family's three parallel axes), so the plane only turns about that first axis.

    The elbow then cannot leave the plane: when the first axis is vertical, the plane is the
    vertical plane through the shoulder and the wrist and the elevation is 0 (elbow down) or
    180 deg (elbow up); otherwise it is set by the wrist's position, one value for each side.
    """

    joint: str  # the first joint: the plane contains its axis
    axis_W: np.ndarray  # that axis's direction
    normal_W: np.ndarray  # the plane's normal at the posture it was read at
    moving: tuple  # the joints that move the centres within the plane
    vertical: bool  # the first axis is vertical: the elevation is 0 or 180 deg

    def describe(self) -> str:
        values = "0 (elbow down) or 180 deg (elbow up)" if self.vertical else "set by the wrist's position"
        return (
            f"the shoulder, elbow and wrist stay in a plane through the axis of {self.joint} "
            f"({', '.join(self.moving)} turn normal to it): the elbow elevation is {values}"
        )


def elbow_plane(st, names, centres: dict, postures) -> ElbowPlane | None:
    """The plane the centres never leave (see :class:`ElbowPlane`), or None when the elbow can
    turn out of it. ``centres`` maps shoulder, elbow and wrist to frame names; the joints'
    geometry is read at each of ``postures`` (plant positions), which must all agree, so that
    an axis that meets a centre at one posture only does not pass."""
    found = None
    for q in postures:
        st.plant.SetPositions(st.plant_context, q)
        plane = _elbow_plane_here(st, names, centres)
        if plane is None:
            return None
        found = found or plane
    return found


def _elbow_plane_here(st, names, centres: dict) -> ElbowPlane | None:
    plant = st.plant
    axes = joint_axes(st, names)
    first = axes[0]
    points = {}
    for role in ("shoulder", "elbow", "wrist"):
        frame = st.frame(centres[role])
        points[role] = (frame.CalcPoseInWorld(st.plant_context).translation().copy(), frame.body().index())
    moving = []
    for i, axis in enumerate(axes[1:], start=1):
        moved = plant.GetBodiesKinematicallyAffectedBy([plant.GetJointByName(axis.joint).index()])
        if any(body in moved and axis.distance(p) > PLANE_TOL for p, body in points.values()):
            moving.append(i)
    if not moving:
        return None
    u = axes[moving[0]].u_W
    if any(np.linalg.norm(np.cross(axes[i].u_W, u)) > PLANE_ANGLE_TOL for i in moving):
        return None  # the centres move along more than one direction of turn
    if abs(float(first.u_W @ u)) > PLANE_ANGLE_TOL:
        return None  # the first axis does not lie in the plane normal to the others
    p_S = points["shoulder"][0]
    offsets = [abs(float((p - p_S) @ u)) for p, _ in points.values()] + [abs(float((first.p_W - p_S) @ u))]
    if max(offsets) > PLANE_TOL:
        return None
    vertical = abs(float(first.u_W[2])) > np.cos(PLANE_ANGLE_TOL)
    return ElbowPlane(first.joint, first.u_W.copy(), u.copy(), tuple(axes[i].joint for i in moving), vertical)


# -- shapes -------------------------------------------------------------------------------------
def shape_points(shape) -> np.ndarray:
    """Points whose convex hull is (or closely bounds) the shape, in its own frame."""
    if isinstance(shape, Box):
        h = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    if isinstance(shape, Sphere | Ellipsoid):
        r = (
            np.full(3, shape.radius())
            if isinstance(shape, Sphere)
            else np.array([shape.a(), shape.b(), shape.c()])
        )
        lon, lat = np.meshgrid(np.linspace(0, 2 * np.pi, 16, endpoint=False), np.linspace(0, np.pi, 9))
        g = np.c_[
            (np.cos(lon) * np.sin(lat)).ravel(), (np.sin(lon) * np.sin(lat)).ravel(), np.cos(lat).ravel()
        ]
        return g * r
    if isinstance(shape, Cylinder | Capsule):
        a = np.linspace(0, 2 * np.pi, 32, endpoint=False)
        ring = np.c_[np.cos(a), np.sin(a), np.zeros_like(a)] * shape.radius()
        half = np.array([0.0, 0.0, shape.length() / 2])
        pts = [ring - half, ring + half]
        if isinstance(shape, Capsule):
            tip = np.array([0.0, 0.0, shape.length() / 2 + shape.radius()])
            pts.append(np.vstack([-tip, tip]))
        return np.vstack(pts)
    if isinstance(shape, Mesh | Convex):
        hull = shape.GetConvexHull()
        return np.array([hull.vertex(i) for i in range(hull.num_vertices())])
    raise ModelError(f"unsupported collision shape {type(shape).__name__}")


def _trimesh(shape):
    import trimesh

    if isinstance(shape, Box):
        return trimesh.creation.box([shape.width(), shape.depth(), shape.height()])
    if isinstance(shape, Cylinder):
        return trimesh.creation.cylinder(shape.radius(), shape.length(), sections=32)
    if isinstance(shape, Sphere):
        return trimesh.creation.icosphere(2, shape.radius())
    if isinstance(shape, Capsule):
        return trimesh.creation.capsule(shape.length(), shape.radius())
    return trimesh.convex.convex_hull(shape_points(shape))


# -- the hand -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class HandGeometry:
    """The hand at home, in its frame H [m]."""

    pad_names: tuple  # (A, B) geometry names
    u_H: np.ndarray  # unit, from pad A's face to pad B's
    face_a: float  # pad A's facing face along u_H
    face_b: float
    gap: float  # face_b - face_a
    footprint: tuple  # ((lo, hi) along a_H, (lo, hi) along t_H) of the faces' overlap
    a_H: np.ndarray  # approach axis used for the footprint
    p_mid_H: np.ndarray  # midway between the faces, at the centre of their overlap
    others: tuple  # (name, points in H) of the hand's other collision geometry

    @property
    def t_H(self) -> np.ndarray:
        return np.cross(self.u_H, self.a_H)

    def offsets(self, p_H) -> tuple:
        """(along u past the faces' midpoint, outside the footprint along a, along t) [m]:
        zero when p lies between the pad faces."""
        p = np.asarray(p_H, float)
        s = float(p @ self.u_H)
        past = max(self.face_a - s, s - self.face_b, 0.0)
        out = []
        for axis, (lo, hi) in zip((self.a_H, self.t_H), self.footprint, strict=True):
            v = float(p @ axis)
            out.append(v - hi if v > hi else (v - lo if v < lo else 0.0))
        return past, out[0], out[1]


def _by_body(st) -> dict:
    insp = st.scene_graph.model_inspector()
    out = {}
    for gid in insp.GetAllGeometryIds(Role.kProximity):
        body = st.plant.GetBodyFromFrameId(insp.GetFrameId(gid))
        if body is None or body.index() == st.plant.world_body().index():
            continue
        out.setdefault(body.name(), []).append((gid, insp.GetName(gid).split("::")[-1]))
    return out


def geometries_by_body(st) -> str:
    """The model's collision geometries by body, for error messages."""
    return "; ".join(f"{b}: {', '.join(n for _, n in gs)}" for b, gs in sorted(_by_body(st).items()))


def _world_points(st, gid) -> np.ndarray:
    insp = st.scene_graph.model_inspector()
    body = st.plant.GetBodyFromFrameId(insp.GetFrameId(gid))
    X_WG = body.EvalPoseInWorld(st.plant_context).multiply(insp.GetPoseInFrame(gid))
    return X_WG.multiply(shape_points(insp.GetShape(gid)).T).T


def find_pads(st, pads) -> tuple:
    """The two pad geometry ids: by name (substring of the geometry names) or, for a mapping
    {left: link, right: link}, the geometry of each link that faces the other link."""
    groups = _by_body(st)
    if isinstance(pads, dict):
        links = list(pads.values())
        missing = [n for n in links if n not in groups]
        if missing:
            raise ModelError(
                f"hand.pads names links with no collision geometry: {', '.join(missing)}; the model's "
                f"collision geometries by body: {geometries_by_body(st)}"
            )
        ga, gb = groups[links[0]], groups[links[1]]
        ca = np.mean([_world_points(st, g).mean(0) for g, _ in ga], axis=0)
        cb = np.mean([_world_points(st, g).mean(0) for g, _ in gb], axis=0)
        u = (cb - ca) / max(np.linalg.norm(cb - ca), 1e-12)
        a = max(ga, key=lambda g: float((_world_points(st, g[0]) @ u).max()))
        b = min(gb, key=lambda g: float((_world_points(st, g[0]) @ u).min()))
        return (a[0], b[0]), (a[1], b[1])
    found = [(g, n) for gs in groups.values() for g, n in gs if any(p in n for p in pads)]
    if len(found) != 2:
        raise ModelError(
            f"need two finger pads, found {len(found)} collision geometries named like {', '.join(pads)}; "
            f"the model's collision geometries by body: {geometries_by_body(st)}"
        )
    return (found[0][0], found[1][0]), (found[0][1], found[1][1])


def hand_geometry(st, pad_ids, pad_names, hand_frame: str, closing_H=None, approach_H=None, p_HW=None):
    """The pads' facing faces and the hand's other geometry in H (posture already set)."""
    X_HW = st.frame(hand_frame).CalcPoseInWorld(st.plant_context).inverse()
    A, B = (X_HW.multiply(_world_points(st, g).T).T for g in pad_ids)
    u = np.asarray(closing_H, float) if closing_H is not None else B.mean(0) - A.mean(0)
    u = u / np.linalg.norm(u)
    if (B.mean(0) - A.mean(0)) @ u < 0:
        A, B = B, A
        pad_ids, pad_names = pad_ids[::-1], pad_names[::-1]
    face_a, face_b = float((A @ u).max()), float((B @ u).min())
    mid_u = 0.5 * (face_a + face_b)
    if approach_H is not None:
        a = np.asarray(approach_H, float)
    else:
        centre = 0.5 * (A.mean(0) + B.mean(0))
        w = centre - (np.zeros(3) if p_HW is None else np.asarray(p_HW, float))
        a = w - (w @ u) * u
        if np.linalg.norm(a) < 1e-6:
            raise ModelError(
                "cannot derive the approach axis: the pads' centre lies on the closing axis through the wrist"
            )
    a = a - (a @ u) * u
    a = a / np.linalg.norm(a)
    t = np.cross(u, a)
    foot = tuple(
        (max(float((A @ ax).min()), float((B @ ax).min())), min(float((A @ ax).max()), float((B @ ax).max())))
        for ax in (a, t)
    )
    p_mid = mid_u * u + 0.5 * (foot[0][0] + foot[0][1]) * a + 0.5 * (foot[1][0] + foot[1][1]) * t
    hand_body = st.frame(hand_frame).body()
    others = []
    insp = st.scene_graph.model_inspector()
    for b in st.plant.GetBodiesWeldedTo(hand_body):
        for gid in insp.GetGeometries(st.plant.GetBodyFrameIdOrThrow(b.index()), Role.kProximity):
            if gid in pad_ids:
                continue
            others.append((f"{b.name()}/{insp.GetName(gid).split('::')[-1]}", gid))
    return HandGeometry(
        pad_names=tuple(pad_names),
        u_H=u,
        face_a=face_a,
        face_b=face_b,
        gap=face_b - face_a,
        footprint=foot,
        a_H=a,
        p_mid_H=p_mid,
        others=tuple(
            (n, X_HW.multiply(_world_points(st, g).T).T, _shape_in_H(st, g, X_HW)) for n, g in others
        ),
    )


def _shape_in_H(st, gid, X_HW):
    insp = st.scene_graph.model_inspector()
    body = st.plant.GetBodyFromFrameId(insp.GetFrameId(gid))
    X_HG = X_HW.multiply(body.EvalPoseInWorld(st.plant_context)).multiply(insp.GetPoseInFrame(gid))
    m = _trimesh(insp.GetShape(gid))
    m.apply_transform(X_HG.GetAsMatrix4())
    return m


def pinch_to_palm(hand: HandGeometry, p_HP) -> tuple:
    """Distance from the pinch point back along the approach axis to the first non-pad hand
    geometry within the pads' corridor, and that geometry's name ((inf, None) if none)."""
    import trimesh

    p = np.asarray(p_HP, float)
    half = 0.45 * hand.gap
    (t_lo, t_hi) = hand.footprint[1]
    t0 = float(p @ hand.t_H)
    origins = [
        p + s * hand.u_H + (tv - t0) * hand.t_H
        for s in np.linspace(-half, half, 7)
        for tv in np.linspace(t_lo, t_hi, 3)
    ]
    origins = np.array(origins)
    dirs = np.tile(-hand.a_H, (len(origins), 1))
    best, name = np.inf, None
    for n, _, mesh in hand.others:
        hits, rays, _ = trimesh.ray.ray_triangle.RayMeshIntersector(mesh).intersects_location(origins, dirs)
        if len(hits):
            d = float(np.min(np.einsum("ij,ij->i", hits - origins[rays], dirs[rays])))
            if d < best:
                best, name = d, n
        inside = mesh.contains(origins) if mesh.is_watertight else np.zeros(len(origins), bool)
        if inside.any():
            best, name = 0.0, n
    return best, name
