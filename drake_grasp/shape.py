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

from .errors import MeshLoadError, OptionsError
from .repair import Repaired, RepairReport, repair_mesh

MIN_PITCH = 0.001  # [m]
MAX_PITCH = 0.005  # [m]
MAX_OBJECT_SIZE = 1.0  # [m] anything larger is taken for a unit mistake
MAX_COORDINATE = 1e9  # a file's coordinates beyond this cannot be merged at trimesh's 1e-8 tolerance
SIMPLIFY_ABOVE = 200_000  # faces: a larger mesh is simplified for repair, voxels and collision
SIMPLIFIED_FACES = 100_000  # about as many faces as the simplified mesh keeps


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


def prepare_mesh(
    raw: trimesh.Trimesh, *, scale: float = 1.0, body: int | None = None, name: str = "the mesh"
) -> Prepared:
    """Repair and scale a mesh as read; a mesh of more than ``SIMPLIFY_ABOVE`` faces is
    simplified first (see :class:`Simplification`). Returns a :class:`Prepared`."""
    _check_scale(scale)
    if len(raw.faces) <= SIMPLIFY_ABOVE:
        mesh, report, others = repair_mesh(raw, body=body, name=name)
        _scale(scale, mesh, others)
        check_solid(mesh, name)
        return Prepared(mesh, report, others)
    import fast_simplification

    full = trimesh.Trimesh(np.asarray(raw.vertices, float), np.asarray(raw.faces, np.int64), process=False)
    full.merge_vertices(merge_tex=True, merge_norm=True)  # a triangle soup cannot be decimated
    v, f = fast_simplification.simplify(full.vertices, full.faces, target_count=SIMPLIFIED_FACES)
    # Decimation folds the surface here and there into a pair of coincident triangles: drop
    # both, which closes the fold (a duplicate kept would leave an edge of three faces).
    _, inverse, count = np.unique(np.sort(f, axis=1), axis=0, return_inverse=True, return_counts=True)
    f = f[count[inverse.ravel()] == 1]
    mesh, report, others = repair_mesh(trimesh.Trimesh(v, f, process=False), body=body, name=name)
    _scale(scale, mesh, others)
    check_solid(mesh, name)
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
def _obstacle_mesh(path: str, scale: float, size: int, mtime: int) -> trimesh.Trimesh:
    mesh = repair_mesh(read_mesh(path), keep_all_bodies=True, name=path).mesh
    mesh.apply_scale(scale)
    check_solid(mesh, path)
    return mesh


def thickness(mesh: trimesh.Trimesh) -> float:
    """The mesh's extent [m] along its thinnest principal direction (0 for a flat mesh)."""
    v = np.asarray(mesh.vertices, float)
    v = v - v.mean(axis=0)
    _, axes = np.linalg.eigh(v.T @ v)
    proj = v @ axes[:, 0]
    return float(proj.max() - proj.min())


def check_solid(mesh: trimesh.Trimesh, name: str = "the mesh") -> None:
    """Raise MeshLoadError for a mesh with no volume: all its vertices in one plane (a
    single triangle, a flat sheet, a 2D drawing) or on one line."""
    size = float(mesh.extents.max())
    t = thickness(mesh)
    if t <= 1e-9 + 1e-6 * size:
        raise MeshLoadError(
            f"{name} is flat: its vertices lie in one plane ({t * 1000:.3g} mm thick across "
            f"{size * 1000:.3g} mm), so it has no volume to hold or collide with; give it a thickness"
        )


def _check_scale(scale) -> None:
    if isinstance(scale, bool) or not isinstance(scale, int | float | np.floating | np.integer):
        raise OptionsError(f"scale must be a positive finite number, got {scale!r}")
    if not (np.isfinite(scale) and scale > 0):
        raise OptionsError(f"scale must be a positive finite number, got {scale!r}")


def default_pitch(mesh: trimesh.Trimesh) -> float:
    """About 1/40 of the largest extent, clamped to [1 mm, 5 mm]."""
    return float(np.clip(mesh.extents.max() / 40.0, MIN_PITCH, MAX_PITCH))


def voxelize(mesh_O: trimesh.Trimesh, pitch: float, *, seed: int = 0) -> VoxelGrid:
    """The voxels whose centre is inside the mesh.

    A watertight mesh is scanned column by column: one ray per (i, j) column along +z, whose
    crossings with the surface toggle inside and outside (:func:`_scan_columns`). A mesh with
    holes cannot be scanned so; its surface is sampled at about a third of the pitch
    (seeded, so repeatable), each sample marks its voxel, and ``binary_fill_holes`` fills
    what the marked shell encloses (a shell with holes larger than a voxel stays a shell).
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


def _scan_columns(mesh_O: trimesh.Trimesh, lo: np.ndarray, n: np.ndarray, pitch: float) -> np.ndarray:
    """Inside-ness of every voxel centre of a watertight mesh by crossing parity.

    All columns' rays go to the ray engine at once (Embree with ``embreex``); below a
    column's k-th centre the number of surface crossings is odd exactly when the centre is
    inside (up to the ray's offset below). A ray that grazes an edge can count one crossing
    too few or too many, which shows as an odd total: such columns are decided point by
    point by ``mesh.contains``.
    """
    i, j = (a.ravel() for a in np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij"))
    # The rays pass about a thousandth of a pitch beside the centres, so that a face or edge
    # on a grid line (a mesh with round coordinates) is not grazed; Embree intersects in
    # single precision, so a smaller offset would still graze. A centre on the surface
    # itself then counts on the side the offset takes it to.
    x, y = lo[0] + (i + 0.5 + 1.234e-3) * pitch, lo[1] + (j + 0.5 + 2.345e-3) * pitch
    origins = np.column_stack([x, y, np.full(i.size, lo[2])])
    directions = np.broadcast_to([0.0, 0.0, 1.0], origins.shape)
    hits, ray, _ = mesh_O.ray.intersects_location(origins, directions, multiple_hits=True)
    # A crossing at height z toggles every centre above it: the first is ceil(k - 1/2).
    k = np.clip(np.ceil((hits[:, 2] - lo[2]) / pitch - 0.5).astype(np.int64), 0, n[2])
    toggles = np.zeros((n[0], n[1], n[2] + 1), np.int32)
    np.add.at(toggles, (i[ray], j[ray], k), 1)
    occupied = (np.cumsum(toggles, axis=2)[:, :, :-1] % 2) == 1
    odd = np.flatnonzero(np.bincount(ray, minlength=i.size) % 2)
    if odd.size:
        z = lo[2] + (np.arange(n[2]) + 0.5) * pitch
        centres = np.column_stack([np.repeat(origins[odd, :2], n[2], axis=0), np.tile(z, odd.size)])
        occupied[i[odd], j[odd]] = mesh_O.contains(centres).reshape(odd.size, n[2])
    return occupied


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
    p_OC = grid.centers_O().mean(axis=0)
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
