"""Collision geometry of the scene: convex pieces of non-convex meshes, and the fixed
geometry (table, object, obstacles) every plant of a plan registers the same way."""

from __future__ import annotations

import hashlib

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

from .outputs import atomic_write
from .paths import cache_dir

# CoACD's search trimmed (its defaults took a minute on a dented 5,000-face solid; these take
# a few seconds, with pieces of nearly the same volume: measured on the shipped mug and the
# corpus's star-shaped solids). The mesh is repaired and closed before it gets here.
COACD = dict(threshold=0.04, seed=1, max_convex_hull=24, mcts_iterations=20, mcts_max_depth=2, resolution=500,
             preprocess_mode="off")  # fmt: skip
COACD_SETTINGS = " ".join(f"{k}={v}" for k, v in sorted(COACD.items()))
COLLISION_FACES = 20_000  # a larger mesh is simplified to this many faces before decomposing


def mesh_digest(mesh: trimesh.Trimesh) -> bytes:
    """A digest of a mesh's vertices and faces (its identity in caches and keys)."""
    return hashlib.sha256(
        np.ascontiguousarray(mesh.vertices, float).tobytes()
        + np.ascontiguousarray(mesh.faces, np.int64).tobytes()
    ).digest()


def convex_pieces(mesh: trimesh.Trimesh) -> list:
    """Convex pieces that cover a mesh: its convex hull if it is (nearly) convex, else an
    approximate convex decomposition (CoACD), cached on disk by the mesh's content.

    Drake measures distance to a ``Mesh`` on its convex hull, which for a mug or a bracket
    would fill the handle's hole or the bracket's inside corner.
    """
    hull = mesh.convex_hull
    if not mesh.is_watertight or mesh.volume >= 0.97 * hull.volume:
        return [hull]
    try:
        import coacd
    except ImportError:
        return [hull]
    key = hashlib.sha256(mesh_digest(mesh) + COACD_SETTINGS.encode()).hexdigest()[:32]
    cache = cache_dir() / f"coacd-{key}.npz"
    if cache.is_file():
        with np.load(cache) as data:
            return [trimesh.Trimesh(data[f"v{k}"], data[f"f{k}"]) for k in range(int(data["n"]))]
    coacd.set_log_level("error")
    v, f = mesh.vertices, mesh.faces
    if len(f) > COLLISION_FACES:  # the decomposition's time grows with the faces; its pieces do not need them
        import fast_simplification

        v, f = fast_simplification.simplify(v, f, target_count=COLLISION_FACES)
    parts = coacd.run_coacd(coacd.Mesh(v, f), **COACD)
    pieces = [trimesh.Trimesh(v, f).convex_hull for v, f in parts]
    arrays = {f"v{k}": p.vertices for k, p in enumerate(pieces)}
    arrays.update({f"f{k}": p.faces for k, p in enumerate(pieces)})

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, n=len(pieces), **arrays)

    try:
        atomic_write(cache, write)
    except OSError:
        pass  # a read-only home: decompose again next time
    return pieces


def convex_shape(piece: trimesh.Trimesh, name: str) -> Convex:
    """A Drake ``Convex`` of a convex trimesh piece, in memory."""
    v = "\n".join(f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in piece.vertices)
    f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in piece.faces)
    return Convex(InMemoryMesh(mesh_file=MemoryFile(v + "\n" + f + "\n", ".obj", name)))


def obstacle_shapes(obstacle) -> list:
    """``(name, X_WK, shape)`` of a scene obstacle: its own shape, or a mesh's convex pieces."""
    if not isinstance(obstacle.shape, Mesh):
        return [(obstacle.name, obstacle.X_WK, obstacle.shape)]
    pieces = convex_pieces(obstacle.mesh())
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
