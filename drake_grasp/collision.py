"""Collision geometry of the scene: convex pieces of non-convex meshes, and the fixed
geometry (table, object, obstacles) every plant of a plan registers the same way."""

from __future__ import annotations

import contextlib
import hashlib
from dataclasses import dataclass

import numpy as np
import trimesh
from pydrake.common import MemoryFile
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    Sphere,
)

from .bounds import GB, run_isolated
from .errors import ResourceLimitError
from .outputs import atomic_write
from .paths import cache_dir
from .repair import ZERO_VOLUME

# CoACD's search trimmed (its defaults took a minute on a dented 5,000-face solid; these take
# a few seconds, with pieces of nearly the same volume: measured on the shipped mug and the
# corpus's star-shaped solids). The mesh is repaired and closed before it gets here.
COACD = dict(threshold=0.04, seed=1, max_convex_hull=24, mcts_iterations=20, mcts_max_depth=2, resolution=500,
             preprocess_mode="off")  # fmt: skip
COLLISION_FACES = 20_000  # a larger shell is simplified to this many faces before decomposing
CONVEX_FRACTION = 0.97  # a closed shell of at least this part of its hull's volume is its hull
DECOMPOSE_FRACTION = 0.1  # a shell smaller than this part of the object's extent is its hull
MAX_PIECES = 32  # more convex pieces are merged into this many hulls of neighbouring pieces
# The decomposition's bounds (drake_grasp.bounds): CoACD's cost depends on the shape, not only on
# its size; past them a shell keeps its hull.
DECOMPOSITION_MEMORY = 2 * GB
DECOMPOSITION_SECONDS = 30.0
DECOMPOSITION = "the convex decomposition"
SETTINGS = " ".join(f"{k}={v}" for k, v in sorted(COACD.items())) + (
    f" faces={COLLISION_FACES} convex={CONVEX_FRACTION} small={DECOMPOSE_FRACTION} pieces={MAX_PIECES} "
    f"memory={DECOMPOSITION_MEMORY} seconds={DECOMPOSITION_SECONDS} v2"
)


def mesh_digest(mesh: trimesh.Trimesh) -> bytes:
    """A digest of a mesh's vertices and faces (its identity in caches and keys)."""
    return hashlib.sha256(
        np.ascontiguousarray(mesh.vertices, float).tobytes()
        + np.ascontiguousarray(mesh.faces, np.int64).tobytes()
    ).digest()


@dataclass(frozen=True)
class CollisionPieces:
    """The convex pieces that stand for a mesh in distance queries, and how they were made.

    Drake measures distance to a ``Mesh`` on its convex hull, which for a mug or a bracket
    would fill the handle's hole or the bracket's inside corner; so a mesh is split into its
    shells (the bodies of a convex decomposition saved as one file are its pieces as they
    are), and a closed shell that is not nearly convex is decomposed by CoACD.
    """

    pieces: tuple  # convex trimesh.Trimesh, in the mesh's frame
    shells: int  # solid shells of the mesh (cavity walls and flat shells aside)
    decomposed: int  # of them, decomposed by CoACD
    note: str | None = None  # what fell back or was merged, for the plan's notes

    @property
    def method(self) -> str:
        if self.decomposed:
            return "CoACD decomposition" if self.shells == 1 else "its shells, decomposed where not convex"
        return "convex hull" if self.shells == 1 else "convex shells"

    def to_dict(self) -> dict:
        return {"pieces": len(self.pieces), "method": self.method, "shells": self.shells, "note": self.note}


def hull_pieces(mesh: trimesh.Trimesh) -> CollisionPieces:
    """The mesh's convex hull alone."""
    return CollisionPieces((mesh.convex_hull,), 1, 0)


def convex_pieces(mesh: trimesh.Trimesh) -> CollisionPieces:
    """Convex pieces that cover a mesh (see :class:`CollisionPieces`), cached on disk by the
    mesh's content.

    Each solid shell (a closed shell wound outward, or an open one) is its convex hull when
    it is nearly convex, open or small, else its CoACD decomposition, run under the decomposition's
    bounds of memory and time (:func:`drake_grasp.bounds.run_isolated`); a decomposition that
    runs past them leaves its shells' hulls, which the note says. More than ``MAX_PIECES``
    pieces are merged into the hulls of neighbouring groups of them.
    """
    key = hashlib.sha256(mesh_digest(mesh) + SETTINGS.encode()).hexdigest()[:32]
    cache = cache_dir() / f"pieces-{key}.npz"
    if cache.is_file():
        with contextlib.suppress(OSError, ValueError, KeyError), np.load(cache) as data:
            n = int(data["n"])
            pieces = tuple(trimesh.Trimesh(data[f"v{k}"], data[f"f{k}"]) for k in range(n))
            note = str(data["note"]) or None
            return CollisionPieces(pieces, int(data["shells"]), int(data["decomposed"]), note)
    found = _pieces(mesh)
    arrays = {f"v{k}": p.vertices for k, p in enumerate(found.pieces)}
    arrays.update({f"f{k}": p.faces for k, p in enumerate(found.pieces)})

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, n=len(found.pieces), shells=found.shells, decomposed=found.decomposed,
                     note=found.note or "", **arrays)  # fmt: skip

    with contextlib.suppress(OSError):  # a read-only home: decompose again next time
        atomic_write(cache, write)
    return found


def _pieces(mesh: trimesh.Trimesh) -> CollisionPieces:
    shells = solid_shells(mesh)
    size = float(mesh.extents.max())
    hulls, todo = [], []
    for shell in shells:
        hull = _hull(shell)
        if hull is None:
            continue
        # A closed shell's volume is at most its hull's unless the shell passes through itself
        # (its signed volume counts the overlaps twice): that one is no hull either. A shell
        # small next to the object is its hull: it fills no concavity larger than itself.
        if (
            shell.is_watertight
            and float(shell.extents.max()) >= DECOMPOSE_FRACTION * size
            and not CONVEX_FRACTION * hull.volume <= shell.volume <= (1 + 1e-3) * hull.volume
        ):
            todo.append((shell, hull))
        else:
            hulls.append(hull)
    pieces, note, decomposed = list(hulls), None, 0
    if todo:
        try:
            pieces += _decompose([s for s, _ in todo])
            decomposed = len(todo)
        except ResourceLimitError as exc:
            pieces += [h for _, h in todo]
            n = len(shells)
            what = "the object is its" if n == 1 else f"{len(todo)} of its {n} shells are their"
            note = f"{exc}; in collision checks {what} convex hull, which fills concave parts: no grasp there"
    if not pieces:
        pieces = [mesh.convex_hull]
    if len(pieces) > MAX_PIECES:
        merged = _merge(pieces, MAX_PIECES)
        said = f"{len(pieces)} convex pieces merged into {len(merged)} hulls of neighbouring pieces"
        note = f"{note}; {said}" if note else said
        pieces = merged
    return CollisionPieces(tuple(pieces), max(len(shells), 1), decomposed, note)


def solid_shells(mesh: trimesh.Trimesh) -> list:
    """The mesh's shells (edge-connected parts) that hold volume: closed ones wound outward
    and open ones; the walls of cavities (closed, wound inward), flat shells and closed ones
    that enclose nothing are left out, as the shells around them cover them."""
    parts = mesh.split(only_watertight=False) if len(mesh.faces) else []
    if len(parts) <= 1:
        return [mesh]
    size = float(mesh.extents.max())
    out = []
    for part in parts:
        if len(part.vertices) < 4 or float(part.extents.min()) <= 1e-9 * size:
            continue  # flat
        if part.is_watertight and part.volume <= ZERO_VOLUME * float(np.prod(part.extents)):
            continue  # a cavity's wall, or a fold enclosing nothing (a simplification's debris)
        out.append(part)
    return out or [mesh]


def _hull(points) -> trimesh.Trimesh | None:
    """The convex hull of a shell or of points, or None when it has no volume (flat)."""
    points = np.asarray(points.vertices if isinstance(points, trimesh.Trimesh) else points, float)
    try:
        hull = trimesh.convex.convex_hull(points)
    except Exception:  # qhull refuses a flat or degenerate set of points
        return None
    size = float(np.ptp(points, axis=0).max())
    if len(hull.faces) < 4 or not hull.volume > 1e-12 * size**3:
        return None
    return hull


def _decompose(shells: list) -> list:
    """CoACD's pieces of each closed shell, in a child process under the decomposition's
    bounds; raises ResourceLimitError past them."""
    arrays = {}
    for k, shell in enumerate(shells):
        arrays[f"v{k}"] = np.asarray(shell.vertices, float)
        arrays[f"f{k}"] = np.asarray(shell.faces, np.int64)
    params = {"coacd": COACD, "max_faces": COLLISION_FACES, "shells": len(shells)}
    out = run_isolated(DECOMPOSITION, "decompose", arrays, params, memory=DECOMPOSITION_MEMORY,
                       seconds=DECOMPOSITION_SECONDS)  # fmt: skip
    pieces = []
    for k in range(len(shells)):
        for i in range(int(out[f"n{k}"])):
            hull = _hull(out[f"s{k}_v{i}"])
            if hull is not None:
                pieces.append(hull)
    return pieces


def _merge(pieces: list, count: int) -> list:
    """``count`` hulls, each of a group of neighbouring pieces (k-means of their centres,
    seeded): a cover of the same points, coarser."""
    from scipy.cluster.vq import kmeans2

    centres = np.array([p.centroid for p in pieces])
    _, label = kmeans2(centres, count, seed=0, minit="++")
    merged = []
    for k in np.unique(label):
        group = np.flatnonzero(label == k)
        hull = _hull(np.vstack([pieces[i].vertices for i in group]))
        merged.append(hull if hull is not None else pieces[int(group[0])])
    return merged


def convex_shape(piece: trimesh.Trimesh, name: str) -> Convex:
    """A Drake ``Convex`` of a convex trimesh piece, in memory."""
    v = "\n".join(f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in piece.vertices)
    f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in piece.faces)
    return Convex(InMemoryMesh(mesh_file=MemoryFile(v + "\n" + f + "\n", ".obj", name)))


def obstacle_shapes(obstacle) -> list:
    """``(name, X_WK, shape)`` of a scene obstacle: its own shape, or a mesh's convex pieces."""
    if not isinstance(obstacle.shape, Mesh):
        return [(obstacle.name, obstacle.X_WK, obstacle.shape)]
    pieces = convex_pieces(obstacle.mesh()).pieces
    return [
        (f"{obstacle.name}_piece{k}", obstacle.X_WK, convex_shape(p, f"{obstacle.name}_piece{k}"))
        for k, p in enumerate(pieces)
    ]


def environment_shapes(table, obj, obstacles=(), *, support_offset: float = 0.0) -> list:
    """``(name, X_WG, shape, is_object)`` of the fixed collision geometry: the table, the
    object's convex pieces and the obstacles. The table's collision box is lowered by
    ``support_offset`` [m] (see :class:`~drake_grasp.station.Station`)."""
    X_WT = table.X_WT_box(support_offset)
    out = [("table", X_WT, Box(*table.size), False)]
    if obj is not None:
        for k, piece in enumerate(obj.pieces_O):
            name = f"{obj.name}_piece{k}"
            out.append((name, obj.X_WO, convex_shape(piece, name), True))
    for ob in obstacles:
        out.extend((name, X, shape, False) for name, X, shape in obstacle_shapes(ob))
    return out


def register_environment(plant, environment) -> list:
    """Register every fixed geometry of :func:`environment_shapes` on the plant's world body;
    returns the ids of the object's pieces."""
    objects = []
    for name, X_WG, shape, is_object in environment:
        gid = plant.RegisterCollisionGeometry(plant.world_body(), X_WG, shape, name, ProximityProperties())
        if is_object:
            objects.append(gid)
    return objects


def shape_radius(shape, *, unknown: float = np.inf) -> float:
    """Radius of a ball about the shape's frame origin that holds the shape [m]; ``unknown``
    for a shape it cannot bound (a half space)."""
    if isinstance(shape, Box):
        return 0.5 * float(np.linalg.norm([shape.width(), shape.depth(), shape.height()]))
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Cylinder):
        return float(np.hypot(shape.radius(), shape.length() / 2))
    if isinstance(shape, Capsule):
        return shape.radius() + shape.length() / 2
    if isinstance(shape, Ellipsoid):
        return max(shape.a(), shape.b(), shape.c())
    if isinstance(shape, Mesh | Convex):
        hull = shape.GetConvexHull()
        return max(float(np.linalg.norm(hull.vertex(i))) for i in range(hull.num_vertices()))
    return unknown
