"""Mesh repair: what a scan or a CAD export needs before it can be voxelized and grasped.

Real files come merged or not, wound one way, the other or both, with holes, duplicate and
degenerate faces, and several shells (a cap on a bottle, a label around it). Every input mesh
goes through :func:`repair_mesh`, built on trimesh, which returns the mended mesh and a
:class:`RepairReport` of what it did; the plan records that report. In order:

1. merge vertices that coincide (also those split only by texture coordinates or normals);
2. drop degenerate faces (no area), duplicate faces and unused vertices; a mesh with no
   volume is refused here, before any step that needs an inside (:func:`check_solid`: its
   vertices in one plane or on one line; closed, as stored or once repaired, around nothing);
3. make the winding consistent across shared edges (``trimesh.repair.fix_winding``);
4. turn every shell that faces inward outward: by its signed volume when it is closed (a
   shell wholly inside another is a cavity's wall; overlapping shells are each a solid),
   else by which way its faces look at rays coming from outside;
5. fill holes whose boundary is small next to the mesh (at most ``HOLE_FRACTION`` of its
   largest extent across), with a fan around the hole's centre; a large opening (a cup's
   mouth) is a shape, not a defect, and stays open;
6. group the shells into bodies: shells that touch (within ``TOUCH_FRACTION`` of the extent)
   or overlap are one body. One body is kept; several separate bodies are an error that names
   them, unless ``body=K`` picks one (obstacles keep them all).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import trimesh
from scipy.sparse.csgraph import connected_components

from .errors import MeshLoadError, OptionsError

HOLE_FRACTION = 0.2  # holes at most this part of the largest extent across are filled
TOUCH_FRACTION = 0.01  # shells within this part of the largest extent belong to one body
FLAT_FRACTION = 1e-6  # thinner than this part of the largest extent: flat
ZERO_VOLUME = 1e-6  # a closed mesh enclosing less than this part of its bounding box: no volume


@dataclass(frozen=True)
class RepairReport:
    """What :func:`repair_mesh` changed (counts of vertices and faces)."""

    merged_vertices: int = 0
    degenerate_faces: int = 0
    duplicate_faces: int = 0
    flipped_faces: int = 0  # turned to agree with their neighbours
    inverted_faces: int = 0  # of shells turned outside in, turned back
    holes_filled: int = 0
    bodies: int = 1  # separate bodies in the file
    body: int | None = None  # the one kept, when the file holds several
    watertight: bool = True  # after the repair

    @property
    def actions(self) -> tuple:
        """What was done, in words (empty for a clean mesh)."""
        out = []
        for n, what in (
            (self.merged_vertices, "merged {} coincident vertices"),
            (self.degenerate_faces, "dropped {} degenerate faces"),
            (self.duplicate_faces, "dropped {} duplicate faces"),
            (self.flipped_faces, "flipped {} faces to a consistent winding"),
            (self.inverted_faces, "turned {} inward-facing faces outward"),
            (self.holes_filled, "filled {} small holes"),
        ):
            if n:
                out.append(what.format(n))
        if self.body is not None:
            out.append(f"kept body {self.body} of {self.bodies}")
        return tuple(out)

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "actions": list(self.actions)}


class Repaired(NamedTuple):
    """What :func:`repair_mesh` returns: the mended mesh, what was done, and (when one body
    of several was kept) the other bodies as one mesh, else None."""

    mesh: trimesh.Trimesh
    report: RepairReport
    others: trimesh.Trimesh | None = None


def repair_mesh(
    mesh: trimesh.Trimesh, *, body: int | None = None, keep_all_bodies: bool = False, name: str = "the mesh"
) -> Repaired:
    """Mend a mesh (see the module's description); returns a :class:`Repaired`.

    The input is not modified. ``body`` picks one of several separate bodies (numbered by
    decreasing size); ``keep_all_bodies`` keeps them all (for obstacles).

    Raises:
        MeshLoadError: nothing with area is left, or several separate bodies and no ``body``.
        OptionsError: ``body`` is not one of the bodies.
    """
    m = trimesh.Trimesh(
        np.asarray(mesh.vertices, float).copy(), np.asarray(mesh.faces, np.int64).copy(), process=False
    )
    if m.is_watertight:  # closed as stored: merging coincident vertices could hide a fold
        check_solid(m, name)
        _check_volume(m, name)
    n_vertices = len(m.vertices)
    m.merge_vertices(merge_tex=True, merge_norm=True)
    merged = n_vertices - len(m.vertices)
    n_faces = len(m.faces)
    m.update_faces(m.nondegenerate_faces(height=1e-12 * max(float(m.scale), 1e-12)))
    degenerate = n_faces - len(m.faces)
    n_faces = len(m.faces)
    m.update_faces(m.unique_faces())
    duplicate = n_faces - len(m.faces)
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        raise MeshLoadError(f"{name} is degenerate: none of its triangles has an area")
    check_solid(m, name)
    before = m.faces.copy()
    trimesh.repair.fix_winding(m)
    flipped = int(np.count_nonzero(np.any(m.faces != before, axis=1)))
    inverted = _face_outward(m)
    filled = _fill_small_holes(m, HOLE_FRACTION * float(m.extents.max()))
    m, count, kept, others = _one_body(m, body, keep_all_bodies, name)
    _check_volume(m, name)
    report = RepairReport(
        merged_vertices=merged,
        degenerate_faces=degenerate,
        duplicate_faces=duplicate,
        flipped_faces=flipped,
        inverted_faces=inverted,
        holes_filled=filled,
        bodies=count,
        body=kept,
        watertight=bool(m.is_watertight),
    )
    return Repaired(m, report, others)


def _components(m: trimesh.Trimesh) -> list:
    """Face indices of each edge-connected shell."""
    n = len(m.faces)
    if len(m.face_adjacency) == 0:
        return [np.array([i]) for i in range(n)]
    from scipy.sparse import coo_matrix

    a = m.face_adjacency
    graph = coo_matrix((np.ones(len(a)), (a[:, 0], a[:, 1])), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return [np.flatnonzero(labels == k) for k in range(count)]


def _face_outward(m: trimesh.Trimesh) -> int:
    """Turn every shell that faces the wrong way; returns how many faces were turned.

    A closed shell's signed volume must be positive, or negative when it lies wholly inside
    an odd number of other closed shells (the wall of a cavity faces into the cavity); shells
    that overlap (a convex decomposition saved as one file) are each a solid, wound outward.
    An open shell is judged by rays from outside it toward its centre: the first face each ray
    meets should face the ray; most facing away means the shell is turned inside out. A flat
    shell (a sheet) has no inside and is left as it is.
    """
    faces = m.faces.copy()
    size = float(m.extents.max())
    shells, closed = [], []
    for idx in _components(m):
        if len(idx) < 2:
            continue
        shell = trimesh.Trimesh(m.vertices, faces[idx], process=False)
        shell.remove_unreferenced_vertices()
        if thickness(shell) <= FLAT_FRACTION * size:
            continue
        shells.append(idx)
        closed.append(shell if shell.is_watertight else None)
    depth = _nesting(closed)
    turned = 0
    for k, idx in enumerate(shells):
        shell = closed[k]
        if shell is None:
            inward = _looks_inward(trimesh.Trimesh(m.vertices, faces[idx], process=False))
        else:
            inward = (shell.volume < 0) != (depth[k] % 2 == 1)
        if inward:
            faces[idx] = faces[idx][:, ::-1]
            turned += len(idx)
    if turned:
        m.faces = faces
    return turned


def _nesting(closed: list, probes: int = 8) -> list:
    """How many other closed shells each closed shell lies wholly inside (0 for open ones):
    shells whose bounding box holds its box (an R-tree query) are tested at up to ``probes``
    of its faces' centres, all of which must be inside (not its vertices: shells that meet at
    a vertex would put a probe on the other's surface, where the inside test is a coin toss)."""
    depth = [0] * len(closed)
    have = [k for k, s in enumerate(closed) if s is not None]
    if len(have) < 2:
        return depth
    bounds = np.array([closed[k].bounds.ravel() for k in have])
    tree = trimesh.util.bounds_tree(bounds)
    for a, k in enumerate(have):
        lo, hi = closed[k].bounds
        c = closed[k].triangles_center
        probe = c[np.linspace(0, len(c) - 1, min(probes, len(c))).astype(int)]
        for b in tree.intersection(bounds[a]):
            j = have[b]
            if j == k or np.any(closed[j].bounds[0] > lo) or np.any(closed[j].bounds[1] < hi):
                continue
            if bool(np.all(closed[j].contains(probe))):
                depth[k] += 1
    return depth


def _looks_inward(shell: trimesh.Trimesh, rays: int = 96) -> bool:
    lo, hi = shell.bounds
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) * 0.75 + 1e-9
    d = np.random.default_rng(0).normal(size=(rays, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    origins = centre + radius * d
    directions = -d
    tri, ray = shell.ray.intersects_id(origins, directions, multiple_hits=False)[:2]
    if len(tri) == 0:
        return False
    facing = np.einsum("ij,ij->i", shell.face_normals[tri], directions[ray])
    return bool(np.count_nonzero(facing > 0) > np.count_nonzero(facing < 0))


def _boundary_loops(m: trimesh.Trimesh) -> list:
    """Closed loops of boundary edges (edges used by one face), as vertex index lists."""
    import networkx as nx

    groups = trimesh.grouping.group_rows(m.edges_sorted, require_count=1)
    if len(groups) < 3:
        return []
    return [loop for loop in nx.cycle_basis(nx.from_edgelist(m.edges[groups])) if len(loop) >= 3]


def _fill_small_holes(m: trimesh.Trimesh, max_size: float) -> int:
    """Close each hole no wider than ``max_size`` [m] by a fan around its centroid, wound to
    agree with the faces around it. Returns how many holes were closed."""
    if m.is_watertight:
        return 0
    loops = [lp for lp in _boundary_loops(m) if _diameter(m.vertices[lp]) <= max_size]
    if not loops:
        return 0
    vertices = [m.vertices]
    new_faces = []
    directed = {tuple(e) for e in m.edges.tolist()}
    n = len(m.vertices)
    for loop in loops:
        centre = m.vertices[loop].mean(axis=0)
        vertices.append(centre[None, :])
        c = n
        n += 1
        ring = [*loop, loop[0]]
        # The surrounding faces run along (a, b) for each boundary edge; the fill must run
        # the other way (b, a) to keep the winding consistent.
        forward = (ring[0], ring[1]) in directed
        for a, b in itertools.pairwise(ring):
            new_faces.append((b, a, c) if forward else (a, b, c))
    m.vertices = np.vstack(vertices)
    m.faces = np.vstack([m.faces, np.array(new_faces, np.int64)])
    return len(loops)


def _diameter(points: np.ndarray) -> float:
    if len(points) > 200:
        points = points[np.linspace(0, len(points) - 1, 200).astype(int)]
    return float(np.max(np.linalg.norm(points[:, None] - points[None, :], axis=-1)))


def _one_body(m: trimesh.Trimesh, body: int | None, keep_all: bool, name: str) -> tuple:
    """Group shells into bodies and keep one; returns ``(mesh, body count, kept index, the
    other bodies or None)``."""
    shells = _components(m)
    if len(shells) == 1:
        if body not in (None, 0):
            raise OptionsError(f"body {body} was asked for, but {name} holds one body (body 0)")
        return m, 1, None, None
    tol = TOUCH_FRACTION * float(m.extents.max())
    groups = _touching(m, shells, tol)
    if len(groups) == 1 or keep_all:
        if body not in (None, 0) and len(groups) == 1:
            raise OptionsError(f"body {body} was asked for, but {name} holds one body (body 0)")
        return m, len(groups), None, None
    # Number bodies by decreasing area, the largest first.
    areas = [float(m.area_faces[g].sum()) for g in groups]
    groups = [groups[k] for k in np.argsort(areas)[::-1]]
    if body is None:
        raise MeshLoadError(
            f"{name} holds {len(groups)} separate bodies: "
            + "; ".join(_describe(m, g, k) for k, g in enumerate(groups[:6]))
            + ("; ..." if len(groups) > 6 else "")
            + ". Plan one of them with --body K (body=K)"
        )
    if not 0 <= body < len(groups):
        raise OptionsError(f"body {body} does not exist: {name} holds bodies 0 to {len(groups) - 1}")
    kept = m.submesh([groups[body]], append=True, repair=False)
    kept.remove_unreferenced_vertices()
    rest = [g for k, g in enumerate(groups) if k != body]
    others = m.submesh([np.concatenate(rest)], append=True, repair=False)
    others.remove_unreferenced_vertices()
    return kept, len(groups), body, others


def _describe(m: trimesh.Trimesh, faces: np.ndarray, k: int) -> str:
    part = m.submesh([faces], append=True, repair=False)
    size = " x ".join(f"{v * 1000:.0f}" for v in part.extents)
    centre = ", ".join(f"{v * 1000:.0f}" for v in part.bounds.mean(axis=0))
    return f"body {k}: {len(faces)} faces, {size} mm at ({centre}) mm"


def _touching(m: trimesh.Trimesh, shells: list, tol: float) -> list:
    """Shells grouped by contact: their surfaces are sampled into a grid of cells ``tol``
    wide, the grid's enclosed cells are filled (so a shell inside another belongs to it),
    and shells whose cells are connected (26-neighbourhood) form one body."""
    from scipy import ndimage

    lo = m.bounds[0] - 2 * tol
    shape = np.ceil((m.bounds[1] + 2 * tol - lo) / tol).astype(int) + 1
    count = int(np.clip(m.area / (0.5 * tol) ** 2, 10 * len(m.faces), 400_000))
    samples, face = trimesh.sample.sample_surface(m, count, seed=0)
    points = np.vstack([samples, m.triangles_center])
    owner = np.empty(len(m.faces), np.int64)
    for k, s in enumerate(shells):
        owner[s] = k
    shell_of = np.concatenate([owner[face], owner])
    ijk = np.clip(np.floor((points - lo) / tol).astype(np.int64), 0, shape - 1)
    grid = np.zeros(shape, bool)
    grid[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    # Random samples leave gaps a cell wide: close them before filling the inside.
    grid = ndimage.binary_fill_holes(ndimage.binary_dilation(grid, np.ones((3, 3, 3), bool)))
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3, 3), bool))
    cell = labels[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
    out = {}
    for k, s in enumerate(shells):
        mine = cell[shell_of == k]
        label = int(np.bincount(mine).argmax()) if len(mine) else -1 - k
        out.setdefault(label, []).append(s)
    return [np.concatenate(v) for v in out.values()]


def thickness(mesh: trimesh.Trimesh) -> float:
    """The mesh's extent [m] along its thinnest principal direction (0 for a flat mesh)."""
    v = np.asarray(mesh.vertices, float)
    v = v - v.mean(axis=0)
    _, axes = np.linalg.eigh(v.T @ v)
    proj = v @ axes[:, 0]
    return float(proj.max() - proj.min())


def check_solid(mesh: trimesh.Trimesh, name: str = "the mesh") -> None:
    """Raise MeshLoadError for a mesh with no volume because of where its vertices lie: all
    in one plane (a single triangle, a square, a sheet, a 2D drawing, a mesh of zero extent
    along an axis) or on one line."""
    size = float(mesh.extents.max())
    t = thickness(mesh)
    if t <= 1e-9 + FLAT_FRACTION * size:
        v = np.asarray(mesh.vertices, float)
        line = (
            np.linalg.svd(v - v.mean(axis=0), compute_uv=False)[1]
            <= 1e-9 + FLAT_FRACTION * size * len(v) ** 0.5
        )
        where = (
            "on one line" if line else f"in one plane ({t * 1000:.3g} mm thick across {size * 1000:.3g} mm)"
        )
        raise MeshLoadError(
            f"{name} has no volume: its vertices lie {where}, a surface, not a solid; give it a thickness"
        )


def _check_volume(m: trimesh.Trimesh, name: str) -> None:
    """Raise MeshLoadError for a closed mesh that encloses no volume (its faces fold onto
    each other), whatever the plane its vertices lie in."""
    box = float(np.prod(m.extents))
    if not m.is_watertight:
        return
    t = m.triangles
    volume = abs(float(np.einsum("ij,ij->", t[:, 0], np.cross(t[:, 1], t[:, 2])))) / 6  # signed, summed
    if volume <= ZERO_VOLUME * box:
        size = " x ".join(f"{v * 1000:.3g}" for v in m.extents)
        raise MeshLoadError(
            f"{name} has no volume: its closed surface encloses {volume * 1e9:.3g} mm^3 in a box of "
            f"{size} mm (its faces fold onto each other), a surface, not a solid; give it a thickness"
        )
