"""Contact points from rays cast from the centre of mass, and along lines beside it
(docs/method.md, "Contacts"; paper 3.2).

Frame C sits at the COM with axes parallel to the object frame O. Section alpha is the great
circle spanned by V1 = (sin a, 0, cos a) and +y; ray beta of it has the direction
d = V1 cos(beta) + y sin(beta). A contact's outward normal is its face normal signed to point
along the ray that exits there, whatever the file's winding: the farthest crossing of a ray
is where it leaves the object.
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
    mesh = shape.contact_mesh_O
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
    return points, _outward(normals, d)


def _outward(normals: np.ndarray, exit_direction: np.ndarray) -> np.ndarray:
    """Face normals signed to point along the direction in which the ray leaves the object."""
    sign = np.sign(np.einsum("ij,ij->i", normals, exit_direction))
    return normals * np.where(sign == 0, 1.0, sign)[:, None]


def _nearest_normals(shape: ObjectShape, points: np.ndarray, d: np.ndarray) -> np.ndarray:
    normals = np.full(points.shape, np.nan)
    ok = np.all(np.isfinite(points), axis=1)
    if ok.any():
        _, _, tri = shape.contact_mesh_O.nearest.on_surface(points[ok])
        normals[ok] = shape.contact_mesh_O.face_normals[tri]
    return _outward(normals, d)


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
    _expect(shape, ObjectShape, "shape")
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
            normals[miss] = _nearest_normals(shape, points[miss], flat[miss])
    else:
        points = _voxel_exits(shape, origin, flat)
        normals = _nearest_normals(shape, points, flat)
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


@dataclass(frozen=True)
class LineContacts:
    """Where lines parallel to the section rays cross the object (object frame O).

    Line ``[section, ray, k]`` has the direction d of ray ``ray`` (beta in [0, 180) deg) of the
    section and passes through ``p_OC + offsets[k] * u``, with u the unit vector of the
    section plane perpendicular to d (d turned by +90 deg about the section normal). Offset 0
    is the pair of opposite rays from the COM. ``p_plus`` is the line's last crossing along
    +d, ``p_minus`` its first (its last along -d); the normals point out of the object.
    """

    alpha_rad: np.ndarray  # (S,)
    beta_rad: np.ndarray  # (H,) in [0, pi)
    offsets: np.ndarray  # (K,) [m], signed
    p_OC: np.ndarray  # (3,)
    directions_O: np.ndarray  # (S, H, 3) d
    across_O: np.ndarray  # (S, H, 3) u
    p_plus_O: np.ndarray  # (S, H, K, 3) [m]
    p_minus_O: np.ndarray  # (S, H, K, 3) [m]
    n_plus_O: np.ndarray  # (S, H, K, 3) outward unit normal at p_plus
    n_minus_O: np.ndarray  # (S, H, K, 3) outward unit normal at p_minus
    hit: np.ndarray  # (S, H, K) bool: the line crosses the mesh
    pitch: float  # [m]
    # (S, H, K): the mesh face met at p_plus (p_minus), -1 where the line misses
    tri_plus: np.ndarray | None = None
    tri_minus: np.ndarray | None = None
    mesh_O: object = None  # the mesh crossed (the shape's contact mesh)
    edge_radius: float = 0.0  # [m] a flat pad there may meet the convex edges this near

    def edge_normals(self, index: tuple, plus: bool) -> np.ndarray:
        """(M, PATCH_FACES, 3) the outward normals of the faces a flat pad pressed at the
        contacts ``index`` (the arrays ``(section, ray, k)``) may meet instead, NaN rows
        elsewhere (:func:`edge_normals`); all NaN without the mesh or with radius 0."""
        p = (self.p_plus_O if plus else self.p_minus_O)[index]
        if self.mesh_O is None or self.tri_plus is None:
            return np.full((len(p), PATCH_FACES, 3), np.nan)
        n = (self.n_plus_O if plus else self.n_minus_O)[index]
        tri = (self.tri_plus if plus else self.tri_minus)[index]
        return edge_normals(self.mesh_O, p, n, tri, self.edge_radius)


def line_offsets(pitch: float, count: int = 2, step: float | None = None) -> np.ndarray:
    """Offsets 0, +-step, ..., +-count step [m]; ``step`` defaults to two voxel pitches."""
    if not (isinstance(count, int | np.integer) and count >= 0):
        raise OptionsError(f"the number of offset lines must be a whole number >= 0, got {count!r}")
    h = 2.0 * pitch if step is None else float(step)
    if not (np.isfinite(h) and h > 0):
        raise OptionsError(f"offset line step must be positive, got {step!r}")
    k = np.arange(-count, count + 1)
    return h * k[np.argsort(np.abs(k), kind="stable")]


def sample_lines(
    shape: ObjectShape,
    *,
    alpha_step_deg: float = 10.0,
    beta_step_deg: float = 5.0,
    offsets=(0.0,),
    edge_radius: float | None = None,
) -> LineContacts:
    """The outermost crossings of every section's lines with the mesh (one Embree batch).

    Each line is cast as one ray from beyond the object; its first and last crossings are
    the contacts. On the COM's own line (offset 0) they are the contacts of the two opposite
    rays of :func:`sample_contacts`, whenever the COM lies inside the object.

    The faces met are kept with the mesh, so that the couple search can ask which faces a
    flat pad pressed at a contact may meet within ``edge_radius`` [m] (default: one voxel
    pitch, the method's resolution) across convex edges (:meth:`LineContacts.edge_normals`).
    """
    _expect(shape, ObjectShape, "shape")
    alpha, beta, d = ray_directions(alpha_step_deg, beta_step_deg)
    half = d.shape[1] // 2
    d = d[:, :half]
    beta = beta[:half]
    y = np.array([0.0, 1.0, 0.0])
    v1 = np.stack([np.sin(alpha), np.zeros_like(alpha), np.cos(alpha)], axis=-1)
    # u = dd/dbeta: d turned a quarter turn within the section.
    u = -v1[:, None, :] * np.sin(beta)[None, :, None] + y * np.cos(beta)[None, :, None]
    offsets = np.asarray(offsets, float)
    mesh = shape.contact_mesh_O
    p_OC = np.asarray(shape.p_OC, float)
    reach = float(np.linalg.norm(mesh.extents)) + 1.0 * shape.pitch
    S, H, K = len(alpha), half, len(offsets)
    base = p_OC + u[:, :, None, :] * offsets[None, None, :, None]  # (S, H, K, 3)
    dirs = np.broadcast_to(d[:, :, None, :], base.shape).reshape(-1, 3)
    starts = base.reshape(-1, 3) - reach * dirs
    locs, ray_idx, tri_idx = mesh.ray.intersects_location(starts, dirs, multiple_hits=True)
    m = len(starts)
    p_plus = np.full((m, 3), np.nan)
    p_minus = np.full((m, 3), np.nan)
    n_plus = np.full((m, 3), np.nan)
    n_minus = np.full((m, 3), np.nan)
    if len(ray_idx):
        t = np.einsum("ij,ij->i", locs - starts[ray_idx], dirs[ray_idx])
        order = np.lexsort((t, ray_idx))
        r = ray_idx[order]
        first = order[np.r_[True, r[1:] != r[:-1]]]
        last = order[np.r_[r[1:] != r[:-1], True]]
        p_minus[ray_idx[first]] = locs[first]
        p_plus[ray_idx[last]] = locs[last]
        n_minus[ray_idx[first]] = _outward(mesh.face_normals[tri_idx[first]], -dirs[ray_idx[first]])
        n_plus[ray_idx[last]] = _outward(mesh.face_normals[tri_idx[last]], dirs[ray_idx[last]])
    hit = np.isfinite(p_plus).all(axis=1) & np.isfinite(p_minus).all(axis=1)
    hit &= np.linalg.norm(np.nan_to_num(p_plus - p_minus), axis=1) > 0
    radius = shape.pitch if edge_radius is None else float(edge_radius)
    if not (np.isfinite(radius) and radius >= 0):
        raise OptionsError(f"edge radius must be >= 0 [m], got {edge_radius!r}")
    tri_plus = np.full(m, -1)
    tri_minus = np.full(m, -1)
    if len(ray_idx):
        tri_minus[ray_idx[first]] = tri_idx[first]
        tri_plus[ray_idx[last]] = tri_idx[last]
    shp = (S, H, K, 3)
    return LineContacts(
        alpha_rad=alpha,
        beta_rad=beta,
        offsets=offsets.copy(),
        p_OC=p_OC.copy(),
        directions_O=d,
        across_O=u,
        p_plus_O=p_plus.reshape(shp),
        p_minus_O=p_minus.reshape(shp),
        n_plus_O=n_plus.reshape(shp),
        n_minus_O=n_minus.reshape(shp),
        hit=hit.reshape(shp[:3]),
        pitch=shape.pitch,
        tri_plus=tri_plus.reshape(shp[:3]),
        tri_minus=tri_minus.reshape(shp[:3]),
        mesh_O=mesh,
        edge_radius=radius,
    )


def _edge_neighbours(mesh) -> np.ndarray:
    """(F, 3) the face across edge k (vertex k to k + 1) of each face, or -1 (an open edge)."""
    faces = np.asarray(mesh.faces)
    nb = np.full(faces.shape, -1)
    adj, edges = np.asarray(mesh.face_adjacency), np.asarray(mesh.face_adjacency_edges)
    for side in (0, 1):
        f = adj[:, side]
        local = faces[f]
        opposite = np.argmax((local != edges[:, :1]) & (local != edges[:, 1:]), axis=1)
        nb[f, (opposite + 1) % 3] = adj[:, 1 - side]
    return nb


PATCH_FACES = 12  # at most this many distinct normals per contact, in the order reached
PATCH_RINGS = 8  # edges deep from the contact's face (a strip of two triangles is two)
PATCH_VISITS = 64  # faces met per contact at most (a bound on the work)
FLAT_COS = float(np.cos(np.radians(0.5)))  # neighbours within 0.5 deg: the same plane, crossed


def edge_normals(mesh, points: np.ndarray, outward: np.ndarray, tri: np.ndarray, radius: float) -> np.ndarray:
    """For contacts ``points`` (M, 3) on faces ``tri`` (M,) (-1: none) with outward normals
    ``outward`` (M, 3): the outward normals (M, PATCH_FACES, 3) of the faces a flat pad
    pressed there may meet instead, NaN rows elsewhere.

    Those are the faces reached from the contact's face across edges that pass within
    ``radius`` [m] of the contact, never across a concave edge, whose normal the convex edges
    crossed have bent away from the contact's, and whose plane the contact lies behind (no
    way round a concave corner): a sharp edge gives the face across it; a rounded edge or
    rim tessellated finer than the radius its strips, up to :data:`PATCH_RINGS` edges deep,
    in the order reached. Neighbours within 0.5 deg of a face's plane are crossed without
    being recorded, and a normal within 0.5 deg of one kept is not kept again.

    Convexity and each neighbour's outward side are read from the geometry (each face lies
    behind the other's plane at a convex edge), not from the file's winding."""
    out = np.full((len(points), PATCH_FACES, 3), np.nan)
    ok = np.flatnonzero((tri >= 0) & np.all(np.isfinite(points), axis=1))
    if radius <= 0 or not len(ok) or len(mesh.faces) < 2:
        return out
    v, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    nb = _edge_neighbours(mesh)
    centroid = np.asarray(mesh.triangles_center)
    normals = np.asarray(mesh.face_normals)
    tol = 1e-9 * float(np.max(mesh.extents))
    behind_tol = 1e-6 * float(np.max(mesh.extents))  # the contact lies on its own face's plane
    p, n0 = points[ok], outward[ok] / np.linalg.norm(outward[ok], axis=1, keepdims=True)
    # The ring being expanded: rows of ok, their faces and those faces' outward normals.
    rows, face, n = np.arange(len(ok)), tri[ok], n0
    visited = np.full((len(ok), PATCH_VISITS), -1)  # the faces met per contact, its own first
    visited[:, 0] = face
    count = np.ones(len(ok), int)
    filled = np.zeros(len(ok), int)
    for _ in range(PATCH_RINGS):
        found = []
        for k in range(3):
            a, b = v[faces[face, k]], v[faces[face, (k + 1) % 3]]
            ab = b - a
            t = np.einsum("ij,ij->i", p[rows] - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30)
            near = np.linalg.norm(a + np.clip(t, 0, 1)[:, None] * ab - p[rows], axis=1) <= radius
            j = nb[face, k]
            jj = np.maximum(j, 0)
            mid = 0.5 * (a + b)
            away = np.einsum("ij,ij->i", n, centroid[jj] - mid)  # < 0: the neighbour bends away
            side = np.einsum("ij,ij->i", normals[jj], centroid[face] - mid)
            # Flat: in the same plane and unfolded (the two faces on either side of the edge).
            e = ab / np.maximum(np.linalg.norm(ab, axis=1, keepdims=True), 1e-30)
            u_j, u_f = centroid[jj] - mid, centroid[face] - mid
            across = np.einsum("ij,ij->i", u_j, u_f) - np.einsum("ij,ij->i", u_j, e) * np.einsum(
                "ij,ij->i", u_f, e
            )
            flat = (np.abs(np.einsum("ij,ij->i", normals[jj], n)) >= FLAT_COS) & (across < 0)
            bent = ~flat & (away < -tol) & (np.abs(side) > tol)
            m = np.where(bent[:, None], normals[jj] * np.where(side > 0, -1.0, 1.0)[:, None], n)
            behind = np.einsum("ij,ij->i", m, p[rows] - centroid[jj]) <= behind_tol
            keep = near & (j >= 0) & (bent | flat) & behind
            found.append((rows[keep], j[keep], m[keep], bent[keep]))
        rows, face, n, bent = (np.concatenate(x) for x in zip(*found, strict=True))
        if not len(rows):
            break
        # Each face once per contact (the first met), and not one met before.
        order = np.lexsort((face, rows))
        rows, face, n, bent = rows[order], face[order], n[order], bent[order]
        once = np.r_[True, (rows[1:] != rows[:-1]) | (face[1:] != face[:-1])]
        once &= ~np.any(visited[rows] == face[:, None], axis=1)
        rows, face, n, bent = rows[once], face[once], n[once], bent[once]
        at = count[rows] + np.arange(len(rows)) - np.searchsorted(rows, rows)  # rows are sorted
        room = at < PATCH_VISITS
        rows, face, n, bent, at = rows[room], face[room], n[room], bent[room], at[room]
        if not len(rows):
            break
        visited[rows, at] = face
        np.add.at(count, rows, 1)
        # Record the bent ones in order within each contact's row, those not kept already.
        r, m = rows[bent], n[bent]
        rank = np.arange(len(r)) - np.searchsorted(r, r)
        for k in range(int(rank.max()) + 1 if len(r) else 0):
            rk, mk = r[rank == k], m[rank == k]
            kept = np.nan_to_num(out[ok[rk]], nan=0.0)  # (·, PATCH_FACES, 3)
            seen = np.einsum("ij,ij->i", mk, n0[rk]) >= FLAT_COS
            seen |= np.any(np.einsum("ikj,ij->ik", kept, mk) >= FLAT_COS, axis=1)
            room = ~seen & (filled[rk] < PATCH_FACES)
            out[ok[rk[room]], filled[rk[room]]] = mk[room]
            filled[rk[room]] += 1  # one per row at each rank
    return out


def _expect(value, kind: type, name: str) -> None:
    if not isinstance(value, kind):
        raise OptionsError(f"{name} must be a {kind.__name__}, got {type(value).__name__}: {value!r:.60}")
