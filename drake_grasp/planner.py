"""The pipeline, object mesh to chosen posture and reaching motion (docs/method.md).

:func:`plan_scene` runs the stages in order: shape (voxels, COM), couples, the IK stage on a
station (:mod:`~drake_grasp.evaluate`), ranking, motion. :func:`plan_grasp` is the same for
an object alone, or with obstacles given in Python.
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np
from pydrake.math import RigidTransform

from . import couples as couples_mod
from .bounds import step
from .candidates import Code, prepare, search_couples
from .collision import convex_pieces
from .errors import InvalidPoseError, ObjectOutOfReachError, ObjectTooWideError, OptionsError
from .evaluate import EVALUATOR, PlanSetup
from .motion import MotionPlanner, MotionPlanningError
from .options import PlanOptions
from .plan import GraspPlan, object_block, robot_block
from .poses import as_pose, file_path, finite_numbers, home_posture, object_pose, vector3
from .ranking import rank_candidates
from .reach import elevation_range
from .robots import get_robot
from .scene import Scene, SceneError, Table, Target, check_obstacles, load_scene
from .search import GraspSearch
from .shape import shape_of_file
from .station import ObjectPlacement, StationSetup


def plan_grasp(
    object_path: str | os.PathLike,
    *,
    X_WO=None,
    scale: float = 1.0,
    rpy_deg=None,
    body: int | None = None,
    robot=None,
    options: PlanOptions | None = None,
    obstacles: tuple = (),
    table: Table | None = None,
    home_q=None,
    started: float | None = None,
) -> GraspPlan:
    """Plan the most human-like pinch grasp of an object by the arm.

    Args:
        object_path: any mesh trimesh reads; its frame O is the mesh's own.
        X_WO: pose of O in the world (RigidTransform or 4x4) [m]; default: resting on the
            table at the robot's workspace spot, turned by ``rpy_deg``.
        scale: multiplies the mesh coordinates.
        rpy_deg: roll, pitch, yaw [deg] of the resting pose (not with X_WO).
        body: which body to grasp when the file holds several separate ones (numbered by
            decreasing area; the error for such a file lists them).
        robot: a shipped robot's name, a robot file or a RobotSpec (default: the right
            humanoid arm).
        options: every other setting.
        obstacles: scene obstacles (:class:`drake_grasp.scene.Obstacle`).
        table: the table (default: :class:`drake_grasp.scene.Table`).
        home_q: the home posture [rad] the motion starts from (default: the robot's).
        started: when the caller's run began (see :func:`plan_scene`).

    Raises:
        MeshLoadError, InvalidPoseError, OptionsError, ModelError: bad input.
        ObjectTooWideError: no couple fits between the fingers.
        ObjectOutOfReachError: every candidate is beyond the arm's reach.

    A plan in which no candidate is feasible is returned, not raised: every candidate
    carries its reason.
    """
    if X_WO is not None and rpy_deg is not None:
        raise InvalidPoseError("give either X_WO or rpy_deg (the resting pose's turn), not both")
    target = Target(
        mesh=file_path(object_path),
        scale=scale,
        X_WO=None if X_WO is None else as_pose(X_WO),
        rpy_deg=vector3(rpy_deg if rpy_deg is not None else (0.0, 0.0, 0.0), "rpy_deg"),
        body=body,
    )
    scene = Scene(
        target=target,
        obstacles=obstacles,
        table=table or Table(),
        robot=robot or "humanoid_right",
        home_q=None if home_q is None else finite_numbers(home_q, "home_q"),
    )
    return plan_scene(scene, options=options, started=started)


def plan_scene(scene, *, options: PlanOptions | None = None, evaluator=None, started: float | None = None):
    """Plan the grasp and the reaching motion in a scene (a Scene or a scene file path).

    ``started``: the ``time.perf_counter()`` at which the caller began the run (reading its
    files, checking its outputs); that time is reported as the stage ``load`` and counted in
    the total, so that the timings account for the whole run.
    """
    t_enter = time.perf_counter()
    o = options if options is not None else PlanOptions()
    if not isinstance(o, PlanOptions):
        raise OptionsError(f"options must be a PlanOptions, got {type(o).__name__}: {o!r:.60}")
    if not isinstance(scene, Scene):
        if not isinstance(scene, str | os.PathLike):
            raise SceneError(f"give a Scene or a scene file path, got {type(scene).__name__}: {scene!r:.60}")
        scene = load_scene(file_path(scene))
    o = o.with_margins(scene.margins)
    spec = get_robot(scene.robot)
    if scene.home_q is not None:
        spec = dataclasses.replace(spec, home_q=home_posture(scene.home_q, spec))
    timings = {}
    t0 = time.perf_counter()
    start = started if started is not None and started <= t_enter else t_enter
    timings["load"] = t0 - start
    t = scene.target
    shape = shape_of_file(t.mesh, scale=t.scale, pitch=o.voxel_pitch, body=t.body)
    X_WO = t.X_WO or object_pose(shape.mesh_O, rpy_deg=t.rpy_deg, spot_xy=spec.workspace_xy)
    if shape.others_O is not None:  # the file's other bodies stay where they are, as obstacles
        scene = dataclasses.replace(scene, obstacles=(*scene.obstacles, other_bodies(shape.others_O, X_WO)))
    _check_placement(scene, shape, X_WO)
    timings["shape"] = time.perf_counter() - t0

    tc = time.perf_counter()
    with step("finding the contacts and couples"):
        contacts, search = search_couples(
            shape, opening_min=spec.opening_min, opening_max=spec.opening_max, options=o
        )
    kept = [c for c in search.couples if c.status != couples_mod.DUPLICATE]
    _check_width(shape, contacts, spec, o)
    timings["couples"] = time.perf_counter() - tc

    ts = time.perf_counter()
    fitting = any(c.fits for c in kept)  # decomposing is the slowest set-up step: only when needed
    setup = PlanSetup(
        StationSetup(
            spec,
            scene.table,
            ObjectPlacement(t.mesh.stem, shape.mesh_O, X_WO, decompose=fitting),
            scene.obstacles,
            support_offset=o.ik.collision_margin - o.ik.table_margin,
            object_offset=o.ik.collision_margin - o.ik.object_margin,
        ),
        o.ik,
        scene.human or o.human,
        o.human_upper_arm,
        o.human_forearm,
    )
    evaluator = evaluator or EVALUATOR
    with step("building the station"), evaluator.checkout(setup) as (station, solver):
        station.check_placement(home=o.plan_motion)
        if o.plan_motion:  # grasp-only planning does not need the home posture
            station.check_home(InvalidPoseError)
        plane = station.elbow_plane  # an arm whose geometry fixes its elbow's elevation
        weighted = o.ranking.weighted(paper_only=o.strict, elevation_fixed=plane is not None)
        p_WS = station.pose(spec.shoulder_frame).translation()
        closed = solver.branches is not None  # every couple, ordered by its bound
        cset = prepare(kept, shape, X_WO, opening_min=spec.opening_min, opening_max=spec.opening_max,
                       p_WS=p_WS, reach=station.reach, options=o, weighted=weighted,
                       every=closed)  # fmt: skip
        timings["setup"] = time.perf_counter() - ts

        with step("the inverse kinematics"):
            ti = time.perf_counter()
            couples = [pair for item in cset.items for pair in item]
            grasp_search = GraspSearch(station, solver, cset.records, couples, cset.items, weighted, o)
            records, certificate = grasp_search.run()
            timings["ik"] = time.perf_counter() - ti
        if fitting and not cset.items:
            d = min(np.linalg.norm(r.grasp_center - p_WS) for r in records if r.code == Code.OUT_OF_REACH)
            raise ObjectOutOfReachError(
                f"the object is out of reach: its nearest grasp is {d:.3f} m from the shoulder, "
                f"the arm reaches {station.reach:.3f} m"
            )
        tr = time.perf_counter()
        with step("the ranking"):
            records, best = rank_candidates(records, weighted, o.ranking.rule)
        timings["ranking"] = time.perf_counter() - tr
        motion = motion_error = None
        if o.plan_motion and best is not None:
            tm = time.perf_counter()
            with step("the reaching motion"):
                records, best, motion, motion_error, certificate = _plan_motion(
                    station, solver, grasp_search, records, best, weighted, o, certificate
                )
            timings["motion"] = time.perf_counter() - tm
        reach = None
        if o.elevation_range and best is not None:
            te = time.perf_counter()
            with step("the elbow's reach"):
                reach = elevation_range(
                    station,
                    solver.human_elevation,
                    records[best],
                    margin=o.ik.collision_margin - o.ik.verify_distance_slack,
                )
            timings["elevation_range"] = time.perf_counter() - te
        notes = [certificate.line(), *_notes(shape, solver, station, records, best, weighted)]
        collision = setup.station.object.collision
    timings["total"] = time.perf_counter() - start
    return GraspPlan(
        object=object_block(t, shape, X_WO, o, collision),
        robot={**robot_block(spec), "elevation": elevation_block(plane)},
        options={**o.to_dict(), "voxel_pitch": shape.pitch},
        candidates=tuple(records),
        best_index=best,
        counts=_counts(contacts, search, kept, cset, records),
        timings_s={k: round(v, 4) for k, v in timings.items()},
        notes=tuple(notes),
        scene={**scene.to_dict(), "home_q": list(spec.home_q)},
        motion=motion,
        motion_error=motion_error,
        criteria=tuple(w.to_dict() for w in weighted),
        elevation_range=reach,
        search=certificate.to_dict(),
    )


# -- stages -------------------------------------------------------------------------------------
def _counts(contacts, search, kept, cset, records) -> dict:
    """Rays, couples by what became of them, axis groups, feasible candidates."""
    return {
        "rays": int(contacts.hit.size),
        "rays_hit": int(contacts.hit.sum()),
        "perpendicular_rays": int(search.perpendicular.sum()),
        "couples": len(search.couples),
        "duplicates": search.count(couples_mod.DUPLICATE),
        "too_wide": search.count(couples_mod.TOO_WIDE),
        "too_narrow": search.count(couples_mod.TOO_NARROW),
        "oblique": search.count(couples_mod.OBLIQUE),
        "outside_cone": search.count(couples_mod.OUTSIDE_CONE),
        "fitting": sum(c.fits for c in kept),
        "axis_groups": cset.groups,
        "feasible": sum(c.feasible for c in records),
    }


MOTION_KINDS = {
    MotionPlanningError.REACH: "out of reach",
    MotionPlanningError.LIMITS: "joint limits",
    MotionPlanningError.COLLISION: "collision",
    MotionPlanningError.OPTIMIZER: "optimizer",
    MotionPlanningError.TIMING: "timing",
    MotionPlanningError.HOME: "home in collision",
}


def _plan_motion(station, solver, search, records, best, weighted, o: PlanOptions, certificate) -> tuple:
    """The reaching motion to the best grasp. A best grasp with no collision-free motion is
    marked infeasible with the reason, the search goes on without it and the ranking is
    redone, up to ``motion_attempts``; the error then counts what stopped them. Returns
    ``(records, best, motion, error, certificate)``."""
    planner = MotionPlanner(station, solver.human_elevation, o.motion)
    q_home = station.q_full(station.home_q)
    why = {}
    for _ in range(o.motion_attempts):
        if best is None:
            break
        try:
            motion = planner.plan(q_home, station.q_full(records[best].q))
            return records, best, motion, None, certificate
        except MotionPlanningError as exc:
            label = MOTION_KINDS.get(exc.kind, exc.kind)
            why[label] = why.get(label, 0) + 1
            lost = dataclasses.replace(
                records[best], feasible=False, reason=f"no reaching motion: {exc}", code=Code.NO_MOTION,
                score=None, pareto=False,
            )  # fmt: skip
            records, certificate = search.exclude(lost)
            records, best = rank_candidates(records, weighted, o.ranking.rule)
    tried = sum(why.values())
    counts = ", ".join(f"{n} {k}" for k, n in sorted(why.items(), key=lambda kv: -kv[1]))
    return records, best, None, f"no reaching motion for the {tried} best candidates ({counts})", certificate


def elevation_block(plane) -> dict:
    """The plan's word on the arm's elbow: whether its geometry fixes the elevation, and why."""
    if plane is None:
        return {"fixed": False}
    return {
        "fixed": True,
        "plane_joint": plane.joint,
        "moving_joints": list(plane.moving),
        "values_deg": [0.0, 180.0] if plane.vertical else None,
        "why": plane.describe(),
    }


def _notes(shape, solver, station, records, best, weighted) -> list:
    notes = []
    if station.elbow_plane is not None:
        names = ", ".join(w.name for w in weighted)
        notes.append(
            f"{station.elbow_plane.describe()}; the difference from the human model cannot be chosen, so "
            f"the ranking uses {names} instead"
        )
    if station.unreachable_obstacles:
        n = len(station.unreachable_obstacles)
        notes.append(
            f"{n} obstacle{'s' * (n != 1)} beyond the robot's reach in any posture left out of the "
            "collision checks"
        )
    if shape.repairs.actions:
        notes.append("the mesh was repaired: " + ", ".join(shape.repairs.actions))
    collision = station.setup.object.collision if station.setup.object is not None else None
    if collision is not None and collision.shells > 1:
        notes.append(
            f"the object is the union of its {collision.shells} shells, which overlap or touch; in collision "
            f"checks it is {len(collision.pieces)} convex pieces ({collision.method})"
        )
    if collision is not None and collision.note:
        notes.append(f"collision geometry of the object: {collision.note}")
    for ob in station.obstacles:
        if ob.kind == "mesh" and (said := convex_pieces(ob.mesh()).note):
            notes.append(f"collision geometry of obstacle {ob.name}: {said}")
    if not shape.watertight:
        notes.append("the mesh is not watertight: voxels may be a shell and the COM approximate")
    if best is not None:
        p_WR = station.arm_points(station.q_full(records[best].q))[2]
        X_WB = station.pose(station.robot.body_frame)
        if solver.human.extrapolating(X_WB.inverse().multiply(p_WR)):
            notes.append("the best wrist position lies outside the human model's fitted range")
    return notes


def other_bodies(others_O, X_WO: RigidTransform):
    """An obstacle of the bodies of a file other than the one grasped, kept as a mesh file in
    the cache (by content) so that the plan file and its views can name it."""
    from pydrake.geometry import Mesh

    from .collision import mesh_digest
    from .outputs import atomic_write
    from .paths import cache_dir
    from .scene import Obstacle

    path = cache_dir() / "bodies" / f"{mesh_digest(others_O).hex()[:32]}.obj"
    if not path.is_file():
        atomic_write(path, lambda tmp: tmp.write_text(others_O.export(file_type="obj")))
    return Obstacle(name="other_bodies", shape=Mesh(str(path), 1.0), X_WK=X_WO)


# -- checks -----------------------------------------------------------------------------------
def _check_placement(scene: Scene, shape, X_WO: RigidTransform) -> None:
    lowest = (shape.mesh_O.vertices @ X_WO.rotation().matrix().T + X_WO.translation())[:, 2].min()
    if lowest < -0.002:
        raise InvalidPoseError(
            f"the object reaches {-lowest * 1000:.1f} mm below the table top (z = 0); raise it"
        )
    if scene.obstacles:
        placed = shape.mesh_O.copy()
        placed.apply_transform(X_WO.GetAsMatrix4())
        check_obstacles(scene, placed)


def _check_width(shape, contacts, spec, o: PlanOptions) -> None:
    """Raise ObjectTooWideError when the object is wider than the hand's opening (less the
    clearance) across every direction the fingers could close along: its extent (that of
    its convex hull) along every ray direction of the sections and every hull face normal
    (where a convex body's narrowest width is found). Couples' statuses cannot decide this:
    an oblique couple says nothing about the width."""
    limit = spec.opening_max - o.hand_clearance
    hull = shape.mesh_O.convex_hull
    normals = hull.face_normals[:: max(1, len(hull.faces) // 1000)]  # a round hull has very many
    directions = np.vstack([contacts.directions_O.reshape(-1, 3), normals])
    extent = np.concatenate(
        [_extents(hull.vertices, d) for d in np.array_split(directions, len(directions) // 256 + 1)]
    )
    k = int(np.argmin(extent))
    if extent[k] > limit:
        d = ", ".join(f"{v:.2f}" for v in directions[k] + 0.0)
        raise ObjectTooWideError(
            f"the object is too wide for the hand: it is at least {extent[k] * 1000:.1f} mm across in every "
            f"direction (narrowest along ({d}) in its own frame); the fingers open "
            f"{spec.opening_max * 1000:.0f} mm ({limit * 1000:.0f} mm with clearance)"
        )


def _extents(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    along = points @ directions.T
    return along.max(axis=0) - along.min(axis=0)
