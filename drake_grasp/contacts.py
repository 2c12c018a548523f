"""Contact points from rays cast from the centre of mass (METHOD.md section 2, paper 3.2).

Frame C sits at the COM with axes parallel to the object frame O. Section alpha is the great
circle spanned by V1 = (sin a, 0, cos a) and +y; ray beta of it has the direction
d = V1 cos(beta) + y sin(beta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import OptionsError
from .shape import ObjectShape


@dataclass(frozen=True)
class ContactSet:
    """Contacts of every ray of every section, in the object frame O.

    Arrays are indexed ``[section, ray]``; a ray that met nothing has ``hit`` False and NaN
    point and normal.
    """

    alpha_rad: np.ndarray  # (S,)
    beta_rad: np.ndarray  # (N,)
    p_OC: np.ndarray  # (3,) ray origin, the COM [m]
    directions_O: np.ndarray  # (S, N, 3) unit
    points_O: np.ndarray  # (S, N, 3) [m]
    normals_O: np.ndarray  # (S, N, 3) outward surface normal at the contact (unit) or NaN
    hit: np.ndarray  # (S, N) bool
    refined: bool  # True: farthest ray-mesh intersection; False: last voxel on the ray
    pitch: float  # voxel pitch used [m]

    @property
    def num_sections(self) -> int:
        return len(self.alpha_rad)

    @property
    def rays_per_section(self) -> int:
        return len(self.beta_rad)

    @property
    def distances(self) -> np.ndarray:
        """(S, N) distance from the COM to each contact [m] (NaN without a hit)."""
        return np.linalg.norm(self.points_O - self.p_OC, axis=-1)


def ray_directions(alpha_step_deg: float = 10.0, beta_step_deg: float = 5.0) -> tuple:
    """Section angles alpha in [0, 180), ray angles beta in [0, 360) and the unit directions.

    Returns ``(alpha_rad (S,), beta_rad (N,), d (S, N, 3))``. ``360 / beta_step_deg`` must be
    an even whole number, so that every ray has its opposite (i and i + N/2).
    """
    for name, step, span in (("alpha", alpha_step_deg, 180.0), ("beta", beta_step_deg, 360.0)):
        if not (np.isfinite(step) and 0 < step <= span / 2):
            raise OptionsError(f"{name} step must be in (0, {span / 2:g}] deg, got {step!r}")
    n = 360.0 / beta_step_deg
    if abs(n - round(n)) > 1e-9 or round(n) % 2:
        raise OptionsError(f"beta step {beta_step_deg:g} deg must divide 360 deg into an even number of rays")
    s = int(np.ceil(180.0 / alpha_step_deg - 1e-9))
    alpha = np.radians(np.arange(s) * alpha_step_deg)
    beta = np.radians(np.arange(round(n)) * beta_step_deg)
    v1 = np.stack([np.sin(alpha), np.zeros_like(alpha), np.cos(alpha)], axis=-1)  # (S, 3)
    y = np.array([0.0, 1.0, 0.0])
    d = v1[:, None, :] * np.cos(beta)[None, :, None] + y * np.sin(beta)[None, :, None]
    return alpha, beta, d


def _voxel_exits(shape: ObjectShape, origin: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Exit point of each ray (M, 3) from the last occupied voxel it crosses (NaN if none)."""
    grid = shape.voxels
    size = np.array(grid.occupied.shape) * grid.pitch
    t_max = np.linalg.norm(size) + grid.pitch
    step = grid.pitch / 4.0
    t = np.arange(0.0, t_max, step)
    samples = origin + d[:, None, :] * t[None, :, None]  # (M, T, 3)
    occ = grid.contains(samples)
    any_hit = occ.any(axis=1)
    last = occ.shape[1] - 1 - np.argmax(occ[:, ::-1], axis=1)
    t_exit = t[last] + step / 2
    out = origin + d * t_exit[:, None]
    out[~any_hit] = np.nan
    return out


def _farthest_hits(shape: ObjectShape, origin: np.ndarray, d: np.ndarray) -> tuple:
    """Farthest ray-mesh intersection of each ray, and the face normal there."""
    mesh = shape.mesh_O
    m = len(d)
    origins = np.broadcast_to(origin, d.shape)
    locs, ray_idx, tri_idx = mesh.ray.intersects_location(origins, d, multiple_hits=True)
    points = np.full((m, 3), np.nan)
    normals = np.full((m, 3), np.nan)
    if len(ray_idx):
        dist = np.einsum("ij,ij->i", locs - origin, d[ray_idx])
        order = np.lexsort((dist, ray_idx))  # by ray, then by distance: the last one wins
        ray_sorted = ray_idx[order]
        last = np.r_[ray_sorted[1:] != ray_sorted[:-1], True]
        sel = order[last]
        points[ray_idx[sel]] = locs[sel]
        normals[ray_idx[sel]] = mesh.face_normals[tri_idx[sel]]
    return points, normals


def _nearest_normals(shape: ObjectShape, points: np.ndarray) -> np.ndarray:
    normals = np.full(points.shape, np.nan)
    ok = np.all(np.isfinite(points), axis=1)
    if ok.any():
        _, _, tri = shape.mesh_O.nearest.on_surface(points[ok])
        normals[ok] = shape.mesh_O.face_normals[tri]
    return normals


def sample_contacts(
    shape: ObjectShape,
    *,
    alpha_step_deg: float = 10.0,
    beta_step_deg: float = 5.0,
    refine: bool = True,
) -> ContactSet:
    """Cast every ray of every section from the COM and find its outermost contact.

    Args:
        shape: the voxelized object.
        alpha_step_deg: section step (paper's ``a``) [deg].
        beta_step_deg: ray step within a section (paper's ``b``) [deg].
        refine: take the farthest ray-mesh intersection (exact counterpart of the last
            voxel); False keeps the paper's pure-voxel contacts.
    """
    alpha, beta, d = ray_directions(alpha_step_deg, beta_step_deg)
    flat = d.reshape(-1, 3)
    origin = np.asarray(shape.p_OC, float)
    if refine:
        points, normals = _farthest_hits(shape, origin, flat)
        # On an open mesh a ray can slip through a hole the voxels closed: fall back to
        # the voxel walk there. On a watertight mesh a miss is a miss.
        miss = ~np.all(np.isfinite(points), axis=1)
        if miss.any() and not shape.watertight:
            points[miss] = _voxel_exits(shape, origin, flat[miss])
            normals[miss] = _nearest_normals(shape, points[miss])
    else:
        points = _voxel_exits(shape, origin, flat)
        normals = _nearest_normals(shape, points)
    shp = d.shape
    hit = np.all(np.isfinite(points), axis=1).reshape(shp[:2])
    return ContactSet(
        alpha_rad=alpha,
        beta_rad=beta,
        p_OC=origin.copy(),
        directions_O=d,
        points_O=points.reshape(shp),
        normals_O=normals.reshape(shp),
        hit=hit,
        refined=bool(refine),
        pitch=shape.pitch,
    )
