"""The hand's own geometry, before it is placed anywhere: the shared pad-face rectangle of
its two pads, whether it is symmetric under a half turn about its approach axis, the points
whose hull holds each collision shape, and the basis the hand's rotation about a closing axis
is measured in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Sphere
from pydrake.math import RigidTransform


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors (numpy's cross costs far more for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def perpendicular_basis(y: np.ndarray) -> tuple:
    """Two unit vectors e1, e2 with (e1, e2, y) right-handed; psi = 0 along e1."""
    a = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = _cross(a, y)
    e1 /= np.linalg.norm(e1)
    return e1, _cross(y, e1)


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
class PadFace:
    """The rectangle both finger pads share, seen along the closing axis.

    Coordinates are in the hand frame H, along its approach axis ``c_H`` and its third axis
    ``e_H = closing x approach``, measured from the declared pinch point: a contact line
    through ``p_HP + a c_H + t e_H`` (parallel to the closing axis) crosses both pad faces
    when ``approach[0] <= a <= approach[1]`` and ``third[0] <= t <= third[1]``. ``gap`` is
    the distance between the pads' inner faces [m]; ``depth`` the pads' thickness behind their
    faces along the closing axis (the thinner pad's) [m]: a contact line that crosses a pad's
    face runs through the pad for that far.
    """

    approach: tuple  # (lo, hi) [m]
    third: tuple  # (lo, hi) [m]
    gap: float  # [m]
    depth: float = 0.0  # [m]

    @property
    def centre(self) -> np.ndarray:
        """The rectangle's own centre (a, t) [m]."""
        return np.array([sum(self.approach) / 2, sum(self.third) / 2])

    def clamp(self, slide) -> np.ndarray:
        return np.clip(
            np.asarray(slide, float), [self.approach[0], self.third[0]], [self.approach[1], self.third[1]]
        )

    def samples(self) -> np.ndarray:
        """Points (a, t) of the rectangle the sweep tries, the declared pinch point first."""
        first = self.clamp((0.0, 0.0))
        a = np.linspace(*self.approach, 3)
        t = np.linspace(*self.third, 3)
        grid = np.array([(x, y) for x in a for y in t])
        grid = grid[np.linalg.norm(grid - first, axis=1) > 1e-9]
        return np.vstack([first, grid])


def pad_face(geometry, p_HP, closing_H, approach_H, inset: float = 0.001) -> PadFace:
    """The shared pad-face rectangle of the hand's two pads (``[(shape, X_HG, is_pad), ...]``),
    shrunk by ``inset`` [m] on every side (contacts stay off the pads' edges).

    The pads' extents across the closing axis come from their corners (boxes) or convex
    hulls; a hand whose pads do not overlap across the closing axis has no shared face and
    raises :class:`~drake_grasp.errors.ModelError`.
    """
    from .errors import ModelError

    a = np.asarray(closing_H, float) / np.linalg.norm(closing_H)
    c = np.asarray(approach_H, float) / np.linalg.norm(approach_H)
    e = np.cross(a, c)
    pads = [(hull_points(shape), X) for shape, X, is_pad in geometry if is_pad]
    if len(pads) < 2:
        raise ModelError(f"the hand needs two finger pads, found {len(pads)}")
    ranges = []
    for pts, X in pads[:2]:
        p = X.multiply(pts.T).T - np.asarray(p_HP, float)
        ranges.append((p @ a, p @ c, p @ e))
    (a0, c0, e0), (a1, c1, e1) = ranges
    lo_c, hi_c = max(c0.min(), c1.min()) + inset, min(c0.max(), c1.max()) - inset
    lo_e, hi_e = max(e0.min(), e1.min()) + inset, min(e0.max(), e1.max()) - inset
    if lo_c > hi_c or lo_e > hi_e:
        raise ModelError("the two finger pads do not face each other across the closing axis")
    gap = max(a0.min(), a1.min()) - min(a0.max(), a1.max())
    depth = min(a0.max() - a0.min(), a1.max() - a1.min())
    return PadFace((float(lo_c), float(hi_c)), (float(lo_e), float(hi_e)), float(gap), float(depth))


def hull_points(shape) -> np.ndarray:
    """Points whose convex hull holds the shape, in its own frame."""
    if isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    if isinstance(shape, Sphere):
        # An icosahedron whose faces touch the sphere (its inradius is 0.7947 of its
        # circumradius): 12 points whose hull holds the sphere.
        phi = (1.0 + 5**0.5) / 2.0
        ico = np.array([(0, s1, s2 * phi) for s1 in (-1, 1) for s2 in (-1, 1)], float)
        ico = np.vstack([ico, np.roll(ico, 1, axis=1), np.roll(ico, 2, axis=1)])
        ico /= np.linalg.norm(ico[0])
        inradius = phi**2 / (3**0.5 * np.sqrt(1 + phi**2))  # of the unit-circumradius icosahedron
        return ico * shape.radius() / inradius
    if isinstance(shape, Cylinder | Capsule):
        r, h = shape.radius(), shape.length() / 2 + (shape.radius() if isinstance(shape, Capsule) else 0.0)
        ring = [(r * np.cos(t), r * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 16, endpoint=False)]
        return np.array([(x, y, z) for x, y in ring for z in (-h, h)])
    hull = shape.GetConvexHull()
    return np.array([hull.vertex(i) for i in range(hull.num_vertices())])
