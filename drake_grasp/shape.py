"""Object meshes, their voxel grid and centre of mass (docs/method.md, "Shape"; paper 3.1)."""

from __future__ import annotations

import functools
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh
from scipy import ndimage

from .bounds import GB, run_isolated, step
from .errors import MeshLoadError, OptionsError
from .repair import Repaired, RepairReport, repair_mesh, thickness

MIN_PITCH = 0.001  # [m]
MAX_PITCH = 0.005  # [m]
MAX_OBJECT_SIZE = 1.0  # [m] anything larger is taken for a unit mistake
MAX_COORDINATE = 1e9  # a file's coordinates beyond this cannot be merged at trimesh's 1e-8 tolerance
SIMPLIFY_ABOVE = 200_000  # faces: a larger mesh is simplified for repair, voxels and collision
SIMPLIFIED_FACES = 100_000  # about as many faces as the simplified mesh keeps
# The simplification's bounds (drake_grasp.bounds); past them the plan stops (exit 2).
SIMPLIFICATION = "the simplification of the mesh"
SIMPLIFICATION_MEMORY = 3 * GB
SIMPLIFICATION_SECONDS = 60.0


@dataclass(frozen=True)
class Simplification:
    """What was done to a large mesh: the voxels, the COM and the collision geometry come from
    a simplified copy (quadric decimation by fast-simplification); the contacts from the full
    mesh, unless the repair of the copy kept one body of several or filled holes, which the
    full mesh does not know of (then from the copy too)."""

    faces: int  # of the file
    simplified_faces: int
    contacts_on_full_mesh: bool

    def to_dict(self) -> dict:
        return {
            "method": "quadric decimation (fast-simplification)",
            "faces": self.faces,
            "simplified_faces": self.simplified_faces,
            "contacts": "full mesh" if self.contacts_on_full_mesh else "simplified mesh",
        }


@dataclass(frozen=True)
class VoxelGrid:
    """Filled occupancy grid in the object frame O.

    Voxel (i, j, k) is the cube with centre ``origin_O + (ijk + 0.5) * pitch``.
    """

    origin_O: np.ndarray  # (3,) corner of voxel (0, 0, 0) [m]
    pitch: float  # [m]
    occupied: np.ndarray  # (nx, ny, nz) bool

    def centers_O(self) -> np.ndarray:
        """(n, 3) centres of the occupied voxels [m]."""
        return self.origin_O + (np.argwhere(self.occupied) + 0.5) * self.pitch

    def contains(self, p_O: np.ndarray) -> np.ndarray:
        """Whether each point (..., 3) lies in an occupied voxel."""
        ijk = np.floor((np.asarray(p_O) - self.origin_O) / self.pitch).astype(np.int64)
        shape = np.array(self.occupied.shape)
        inside = np.all((ijk >= 0) & (ijk < shape), axis=-1)
        out = np.zeros(inside.shape, bool)
        idx = ijk[inside]
        out[inside] = self.occupied[idx[:, 0], idx[:, 1], idx[:, 2]]
        return out

    @property
    def count(self) -> int:
        return int(self.occupied.sum())

    def centroid_O(self) -> np.ndarray:
        """(3,) mean of the occupied centres [m], from the grid's sums along each axis (no
        array of the centres: a fine grid holds tens of millions)."""
        occ = self.occupied
        mean = [
            np.arange(occ.shape[a]) @ occ.sum(axis=tuple(b for b in range(3) if b != a)) for a in range(3)
        ]
        return self.origin_O + (np.array(mean, float) / max(self.count, 1) + 0.5) * self.pitch


@dataclass(frozen=True)
class ObjectShape:
    """An object's mesh (scaled, in its own frame O), voxels and centre of mass."""

    path: Path | None
    scale: float
    mesh_O: trimesh.Trimesh
    voxels: VoxelGrid
    p_OC: np.ndarray  # centre of mass of the filled voxels, in O [m]
    watertight: bool
    repairs: RepairReport = field(default_factory=RepairReport)
    body: int | None = None  # which body of the file, when it holds several
    others_O: trimesh.Trimesh | None = None  # the file's other bodies then (obstacles), in O
    mesh_full_O: trimesh.Trimesh | None = None  # a large file's full mesh (contacts), scaled
    simplification: Simplification | None = None

    @property
    def contact_mesh_O(self) -> trimesh.Trimesh:
        """The mesh the rays meet: the full one of a simplified file, else ``mesh_O``."""
        return self.mesh_full_O if self.mesh_full_O is not None else self.mesh_O

    @property
    def volume(self) -> float:
        """Volume of the filled voxels [m^3]."""
        return self.voxels.count * self.voxels.pitch**3

    @property
    def pitch(self) -> float:
        return self.voxels.pitch


@step("reading the mesh")
def read_mesh(path: str | os.PathLike) -> trimesh.Trimesh:
    """The triangles of a mesh file exactly as stored (any format trimesh reads; a scene of
    several meshes is joined into one), checked before anything is merged or dropped.

    Raises:
        MeshLoadError: the file is missing, not a mesh, has no triangles, or has NaN or
            infinite coordinates.
    """
    if not isinstance(path, str | os.PathLike):
        raise MeshLoadError(f"give a file path (str or os.PathLike), got {type(path).__name__}: {path!r:.80}")
    path = Path(path)
    if path.is_dir():
        raise MeshLoadError(f"{path} is a folder, not a mesh file")
    if not path.is_file():
        raise MeshLoadError(f"object file not found: {path}")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise MeshLoadError(f"cannot read {path} as a mesh: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshLoadError(f"{path} holds no triangles (an empty or non-mesh file)")
    bad = ~np.isfinite(loaded.vertices).all(axis=1)
    if bad.any():
        raise MeshLoadError(f"{path} has {int(bad.sum())} vertices with NaN or infinite coordinates")
    big = float(np.abs(loaded.vertices).max())
    if big > MAX_COORDINATE:
        raise MeshLoadError(
            f"{path} has coordinates as large as {big:.3g}, beyond what its vertices can be told apart "
            f"at ({MAX_COORDINATE:g}): check its units"
        )
    return loaded


def load_object(path: str | os.PathLike, *, scale: float = 1.0, body: int | None = None) -> tuple:
    """Read, repair (:func:`drake_grasp.repair.repair_mesh`) and scale an object mesh.

    Returns a :class:`~drake_grasp.repair.Repaired` (mesh, report, the other bodies).
    """
    mesh, report, others, _, _ = prepare_mesh(read_mesh(path), scale=scale, body=body, name=str(path))
    return Repaired(mesh, report, others)


class Prepared(NamedTuple):
    """What :func:`prepare_mesh` returns."""

    mesh: trimesh.Trimesh  # repaired and scaled (simplified when the file was large)
    report: RepairReport
    others: trimesh.Trimesh | None = None  # the other bodies, when one of several was kept
    full: trimesh.Trimesh | None = None  # a large file's full mesh, scaled (for the contacts)
    simplification: Simplification | None = None


@step("repairing the mesh")
def prepare_mesh(
    raw: trimesh.Trimesh, *, scale: float = 1.0, body: int | None = None, name: str = "the mesh"
) -> Prepared:
    """Repair and scale a mesh as read; a mesh of more than ``SIMPLIFY_ABOVE`` faces is
    simplified first (see :class:`Simplification`). Returns a :class:`Prepared`."""
    _check_scale(scale)
    if len(raw.faces) <= SIMPLIFY_ABOVE:
        mesh, report, others = repair_mesh(raw, body=body, name=name)
        _scale(scale, mesh, others)
        return Prepared(mesh, report, others)
    full = trimesh.Trimesh(np.asarray(raw.vertices, float), np.asarray(raw.faces, np.int64), process=False)
    full.merge_vertices(merge_tex=True, merge_norm=True)  # a triangle soup cannot be decimated
    arrays = {"v": np.asarray(full.vertices, float), "f": np.asarray(full.faces, np.int64)}
    out = run_isolated(SIMPLIFICATION, "simplify", arrays, {"target": SIMPLIFIED_FACES},
                       memory=SIMPLIFICATION_MEMORY, seconds=SIMPLIFICATION_SECONDS)  # fmt: skip
    v, f = out["v"], out["f"]
    # Decimation folds the surface here and there into a pair of coincident triangles: drop
    # both, which closes the fold (a duplicate kept would leave an edge of three faces).
    _, inverse, count = np.unique(np.sort(f, axis=1), axis=0, return_inverse=True, return_counts=True)
    f = f[count[inverse.ravel()] == 1]
    mesh, report, others = repair_mesh(trimesh.Trimesh(v, f, process=False), body=body, name=name)
    _scale(scale, mesh, others)
    on_full = report.bodies == 1 and report.holes_filled == 0
    full.apply_scale(scale)
    simplified = Simplification(len(raw.faces), len(mesh.faces), on_full)
    return Prepared(mesh, report, others, full if on_full else None, simplified)


def _scale(scale: float, *meshes) -> None:
    for mesh in meshes:
        if mesh is not None:
            mesh.apply_scale(scale)


def load_mesh(path: str | os.PathLike, *, scale: float = 1.0, body: int | None = None) -> trimesh.Trimesh:
    """Load any mesh trimesh reads (OBJ, STL, PLY, OFF, GLB) as one repaired triangle mesh,
    scaled. ``body`` picks one of several separate bodies (see :func:`load_object`).

    Raises:
        MeshLoadError: the file is missing, not a mesh, has no triangles, or holds several
            separate bodies and no ``body`` is given.
        OptionsError: the scale is not a positive finite number.
    """
    return load_object(path, scale=scale, body=body).mesh


def load_obstacle_mesh(path: str | os.PathLike, *, scale: float = 1.0) -> trimesh.Trimesh:
    """A scene obstacle's mesh, repaired; several bodies are kept (an obstacle may have many).
    A file read before (same path, size and modification time) is not read again."""
    _check_scale(scale)
    try:
        st = os.stat(path)
    except OSError:
        raise MeshLoadError(f"obstacle mesh not found: {path}") from None
    return _obstacle_mesh(str(path), float(scale), st.st_size, st.st_mtime_ns).copy()


@functools.lru_cache(maxsize=64)
@step("repairing an obstacle's mesh")
def _obstacle_mesh(path: str, scale: float, size: int, mtime: int) -> trimesh.Trimesh:
    mesh = repair_mesh(read_mesh(path), keep_all_bodies=True, name=path).mesh
    mesh.apply_scale(scale)
    return mesh


def _check_scale(scale) -> None:
    if isinstance(scale, bool) or not isinstance(scale, int | float | np.floating | np.integer):
        raise OptionsError(f"scale must be a positive finite number, got {scale!r}")
    if not (np.isfinite(scale) and scale > 0):
        raise OptionsError(f"scale must be a positive finite number, got {scale!r}")


def default_pitch(mesh: trimesh.Trimesh) -> float:
    """About 1/40 of the largest extent, clamped to [1 mm, 5 mm]."""
    return float(np.clip(mesh.extents.max() / 40.0, MIN_PITCH, MAX_PITCH))


@step("voxelizing the mesh")
def voxelize(mesh_O: trimesh.Trimesh, pitch: float, *, seed: int = 0) -> VoxelGrid:
    """The voxels whose centre is inside the mesh.

    A watertight mesh is scanned column by column: one ray per (i, j) column along +z, whose
    crossings with the surface count the winding number below each centre
    (:func:`_scan_columns`). A mesh with holes cannot be scanned so; its surface is sampled
    at about a third of the pitch (seeded, so repeatable), each sample marks its voxel, and
    ``binary_fill_holes`` fills what the marked shell encloses (a shell with holes larger
    than a voxel stays a shell).
    """
    if not (np.isfinite(pitch) and pitch > 0):
        raise OptionsError(f"voxel pitch must be positive, got {pitch!r}")
    lo = mesh_O.bounds[0] - pitch
    n = np.ceil((mesh_O.bounds[1] + pitch - lo) / pitch).astype(int) + 1
    if np.prod(n) > 400**3:
        raise OptionsError(
            f"voxel pitch {pitch * 1000:.2f} mm gives a {n[0]}x{n[1]}x{n[2]} grid; "
            "use a coarser pitch or a smaller object"
        )
    if mesh_O.is_watertight:
        occupied = _scan_columns(mesh_O, lo, n, pitch)
    else:
        count = int(np.clip(mesh_O.area / (pitch / 3.0) ** 2, 2_000, 2_000_000))
        samples, _ = trimesh.sample.sample_surface(mesh_O, count, seed=seed)
        points = np.vstack([samples, mesh_O.vertices, mesh_O.triangles_center])
        ijk = np.clip(np.floor((points - lo) / pitch).astype(np.int64), 0, n - 1)
        shell = np.zeros(n, bool)
        shell[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
        occupied = ndimage.binary_fill_holes(shell)
    return VoxelGrid(origin_O=lo, pitch=float(pitch), occupied=occupied)


# The columns' lines pass about a thousandth of a pitch beside the centres, so that a face's
# edge on a grid line (a mesh with round coordinates) is not met edge-on. A column that meets
# an edge all the same is counted again at the next offset.
COLUMN_OFFSETS = ((1.234e-3, 2.345e-3), (3.171e-3, -1.913e-3), (-2.627e-3, 0.771e-3))
TIE = 1e-9  # [pitches] a crossing this near a centre's height is at it
SCAN_PAIRS = 1_000_000  # face-column pairs the column scan tests at once (about 100 bytes each)
COUNT_CELLS = 4_000_000  # crossing counts (4 bytes each) the column scan holds at once


def _scan_columns(mesh_O: trimesh.Trimesh, lo: np.ndarray, n: np.ndarray, pitch: float) -> np.ndarray:
    """Inside-ness of every voxel centre of a watertight mesh wound outward, by its winding
    number.

    Each (i, j) column is a vertical line through the centres; every face whose projection on
    the xy plane holds the line crosses it once, at a height interpolated in the face
    (:func:`_crossings`: exact, every face, however close two faces lie, where a ray engine
    skips the second of two crossings a hair apart). Crossing a face that looks down enters
    the solid (+1), one that looks up leaves it (-1), and a centre is inside where the
    crossings below it sum to more than zero. So overlapping closed shells, as a convex
    decomposition saved as one file holds, are one solid (parity would empty their overlaps),
    and a cavity's wall, wound inward, takes the count back to zero. A column whose crossings
    do not sum to zero met an edge: it is counted again at the next offset, and decided by the
    generalized winding number if it never balances.
    """
    occupied = np.zeros(n, bool)
    z = lo[2] + (np.arange(n[2]) + 0.5) * pitch
    cols = None  # every column, first
    for offset in COLUMN_OFFSETS:
        column, height, sign = _crossings(mesh_O, lo, n[:2], pitch, offset, cols)
        # A crossing at height h counts for every centre above it: the first is ceil(k - 1/2).
        # A centre on the surface itself (a face at its height) is outside: an entry there
        # counts from the next centre up, an exit from this one.
        k = np.clip(np.ceil((height - lo[2]) / pitch - 0.5 + TIE * sign).astype(np.int64), 0, n[2])
        order = np.argsort(column, kind="stable")
        column, k, sign = column[order], k[order], sign[order]
        ids = np.unique(column)
        bad = []
        step = max(1, COUNT_CELLS // (n[2] + 1))
        for a in range(0, ids.size, step):  # the counts of a chunk of columns at a time
            chunk = ids[a : a + step]
            lo_, hi_ = np.searchsorted(column, [chunk[0], chunk[-1] + 1])
            count = np.zeros((chunk.size, n[2] + 1), np.int32)
            where = np.searchsorted(chunk, column[lo_:hi_])
            np.add.at(count, (where, k[lo_:hi_]), sign[lo_:hi_])
            i, j = np.divmod(chunk, n[1])
            occupied[i, j] = np.cumsum(count, axis=1, dtype=np.int32)[:, :-1] > 0
            bad.append(chunk[count.sum(axis=1) != 0])
        if cols is not None:  # columns counted again and met by no face now: outside
            missed = np.setdiff1d(cols, ids)
            occupied[np.divmod(missed, n[1])] = False
        cols = np.concatenate(bad) if bad else np.zeros(0, np.int64)
        if not cols.size:
            return occupied
    _decide_columns(mesh_O, occupied, cols, n, lo, pitch, z)
    return occupied


def _crossings(mesh_O, lo, n_xy, pitch, offset, only=None) -> tuple:
    """``(column, height, sign)`` of every crossing of a column's vertical line with a face:
    the column's flat index ``i * n_y + j``, the height [m], and +1 where the face looks down
    (the line enters the solid going up), -1 where it looks up. Faces seen edge-on (vertical)
    hold no line. ``only``: these columns alone (sorted flat indices). Faces go in chunks of
    about ``SCAN_PAIRS`` face-column pairs of their bounding boxes."""
    tri = np.asarray(mesh_O.triangles, float)
    u = (tri[:, :, :2] - lo[:2]) / pitch - 0.5 - np.asarray(offset)  # column units: line (i, j) at (i, j)
    first = np.clip(np.ceil(u.min(axis=1)), 0, n_xy).astype(np.int64)
    last = np.clip(np.floor(u.max(axis=1)), -1, n_xy - 1).astype(np.int64)
    span = np.maximum(last - first + 1, 0)
    pairs = span[:, 0] * span[:, 1]
    rises = np.sign(mesh_O.face_normals[:, 2]).astype(np.int64)
    keep = np.flatnonzero((pairs > 0) & (rises != 0))
    out = ([], [], [])
    total = np.cumsum(pairs[keep])
    start = 0
    while start < keep.size:
        done = total[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(total, done + SCAN_PAIRS, side="right")))
        f = keep[start:stop]
        start = stop
        m = pairs[f]
        face = np.repeat(f, m)
        local = np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m)
        ci = first[face, 0] + local // span[face, 1]
        cj = first[face, 1] + local % span[face, 1]
        flat = ci * n_xy[1] + cj
        if only is not None:
            mine = np.isin(flat, only)
            face, ci, cj, flat = face[mine], ci[mine], cj[mine], flat[mine]
        a, b, c = (u[face, v] for v in range(3))
        p = np.column_stack([ci, cj]).astype(float)
        area = _cross2(b - a, c - a)
        wa, wb = _cross2(b - p, c - p) / area, _cross2(c - p, a - p) / area
        inside = (wa >= 0) & (wb >= 0) & (wa + wb <= 1)
        zf = tri[face[inside], :, 2]
        wa, wb = wa[inside], wb[inside]
        out[0].append(flat[inside])
        out[1].append(wa * zf[:, 0] + wb * zf[:, 1] + (1 - wa - wb) * zf[:, 2])
        out[2].append(-rises[face[inside]])
    if not out[0]:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64)
    return tuple(np.concatenate(x) for x in out)


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _decide_columns(mesh_O, occupied, cols, n, lo, pitch, z) -> None:
    """The columns whose crossings never balanced, centre by centre, by the generalized
    winding number."""
    ij = np.column_stack(np.divmod(cols, n[1]))
    xy = lo[:2] + (ij + 0.5) * pitch
    centres = np.column_stack([np.repeat(xy, z.size, axis=0), np.tile(z, cols.size)])
    occupied[ij[:, 0], ij[:, 1]] = (winding_numbers(mesh_O, centres) > 0.5).reshape(cols.size, z.size)


def winding_numbers(mesh: trimesh.Trimesh, points: np.ndarray, pairs: int = 1_000_000) -> np.ndarray:
    """The generalized winding number of each point (n, 3): the solid angle the mesh's faces
    subtend there over 4 pi (van Oosterom and Strackee), 1 inside a closed shell wound
    outward, 0 outside, 2 where two overlap. Computed ``pairs`` point-face pairs at a time."""
    tri = np.asarray(mesh.triangles, float)
    out = np.zeros(len(points))
    step = max(1, pairs // max(len(tri), 1))
    for s in range(0, len(points), step):
        p = np.asarray(points[s : s + step], float)[:, None, None, :]
        a, b, c = np.moveaxis(tri[None] - p, 2, 0)
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        dots = np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la
        dots += np.einsum("pfi,pfi->pf", c, a) * lb
        out[s : s + step] = np.arctan2(det, la * lb * lc + dots).sum(axis=1) / (2 * np.pi)
    return out


def analyze_object(
    path: str | os.PathLike | None = None,
    *,
    mesh: trimesh.Trimesh | None = None,
    scale: float = 1.0,
    pitch: float | None = None,
    body: int | None = None,
) -> ObjectShape:
    """Load (or take) a mesh, repair it, voxelize it and find its centre of mass (uniform
    density).

    Args:
        path: mesh file; or give ``mesh`` directly (in O, before ``scale``).
        scale: multiplies the mesh coordinates.
        pitch: voxel size [m]; default :func:`default_pitch`.
        body: which of several separate bodies to keep (numbered by decreasing area).
    """
    if mesh is None:
        if path is None:
            raise MeshLoadError("give an object file or a mesh")
        if not isinstance(path, str | os.PathLike):
            raise MeshLoadError(
                f"give a file path (str or os.PathLike), got {type(path).__name__}: {path!r:.80}"
            )
        mesh_O, report, others_O, full, simplified = prepare_mesh(
            read_mesh(path), scale=scale, body=body, name=str(path)
        )
    else:
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise MeshLoadError("the mesh holds no triangles")
        if not np.isfinite(mesh.vertices).all():
            raise MeshLoadError("the mesh has vertices with NaN or infinite coordinates")
        mesh_O, report, others_O, full, simplified = prepare_mesh(mesh, scale=scale, body=body)
    size = float(mesh_O.extents.max())
    if size > MAX_OBJECT_SIZE:
        hint = " (did you mean --scale 0.001, scale=0.001 in Python? the mesh may be in millimetres)"
        raise OptionsError(
            f"the object is {size:.3g} m across, larger than {MAX_OBJECT_SIZE:g} m: check its units{hint}"
        )
    h = default_pitch(mesh_O) if pitch is None else _pitch(pitch)
    if not (MIN_PITCH / 4 <= h <= 0.05):
        raise OptionsError(f"voxel pitch must be within [0.25 mm, 50 mm], got {h * 1000:.3g} mm")
    grid = voxelize(mesh_O, h)
    if grid.count == 0:
        raise MeshLoadError(
            f"the mesh produced no voxels at a pitch of {h * 1000:.3g} mm: it is thinner than a voxel "
            f"({thickness(mesh_O) * 1000:.3g} mm); give a smaller voxel pitch or check the scale"
        )
    p_OC = grid.centroid_O()
    return ObjectShape(
        path=Path(path) if path is not None else None,
        scale=float(scale),
        mesh_O=mesh_O,
        voxels=grid,
        p_OC=p_OC,
        watertight=bool(mesh_O.is_watertight),
        repairs=report,
        body=report.body,
        others_O=others_O,
        mesh_full_O=full,
        simplification=simplified,
    )


def _pitch(pitch) -> float:
    try:
        h = float(pitch)
    except (TypeError, ValueError):
        raise OptionsError(f"voxel pitch must be a number in metres, got {pitch!r}") from None
    if not np.isfinite(h):
        raise OptionsError(f"voxel pitch must be finite, got {pitch!r}")
    return h


_KEPT: dict = {}  # the last voxelized files: (path, size, mtime, scale, pitch, body) -> ObjectShape
_KEPT_COUNT = 8
_KEPT_LOCK = threading.Lock()


def shape_of_file(path: str | os.PathLike, *, scale: float = 1.0, pitch=None, body=None) -> ObjectShape:
    """:func:`analyze_object` of a file, kept for the next plans of the same file (unchanged
    on disk), scale, pitch and body: a loop over orientations or robots voxelizes it once."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return analyze_object(path, scale=scale, pitch=pitch, body=body)  # says what is wrong
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, repr(scale), repr(pitch), body)
    with _KEPT_LOCK:
        if key in _KEPT:
            return _KEPT[key]
    shape = analyze_object(path, scale=scale, pitch=pitch, body=body)
    with _KEPT_LOCK:
        while len(_KEPT) >= _KEPT_COUNT:
            _KEPT.pop(next(iter(_KEPT)))
        _KEPT[key] = shape
    return shape
