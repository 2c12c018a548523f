"""The pipeline, object mesh to chosen posture, and the GraspPlan result (JSON in and out)."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from . import couples as couples_mod
from .candidates import Candidate, Code, axis_groups, gravity_torque, rejection, search_couples, spread_axes
from .contacts import sample_contacts
from .elbow import elbow_elevation
from .errors import (
    DegenerateArmError,
    InvalidPoseError,
    ObjectOutOfReachError,
    ObjectTooWideError,
    OptionsError,
)
from .human import ElbowDown, HumanReference, SoechtingFlanders
from .ik import GraspIK, IKOptions
from .ranking import RankingOptions, pareto_front, rank, values
from .robot import (
    ObjectPlacement,
    RobotSpec,
    Station,
    TableSpec,
    convex_pieces,
    relative_to_repo,
    resolve_path,
)
from .robots import get_robot
from .shape import ObjectShape, analyze_object
from .trajectory import Motion, MotionOptions, MotionPlanner, MotionPlanningError

SCHEMA_VERSION = 1
HUMAN_MODELS = ("soechting_flanders", "elbow_down")


@dataclass(frozen=True)
class PlanOptions:
    """Every setting of a plan, with the METHOD.md defaults."""

    voxel_pitch: float | None = None  # [m]; None: 1/40 of the largest extent in [1, 5] mm
    alpha_step_deg: float = 10.0
    beta_step_deg: float = 5.0
    perpendicular_tol_deg: float = 5.0
    refine_contacts: bool = True  # mesh-refined contacts; False: the paper's voxel exits
    hand_clearance: float = 0.005  # [m] kept free in the finger gap
    merge_angle_deg: float = 5.0
    strict: bool = False  # the paper's rule: perpendicular COM rays, and its two ranking criteria
    max_cone_deg: float | None = 5.0  # strict rule: reject couples this far off the mesh normals; None: off
    friction_coefficient: float = 0.5  # Coulomb mu of the antipodal rule (cone half-angle atan mu)
    line_offsets: int = 2  # antipodal rule: lines beside each COM line, on each side
    line_offset_step: float | None = None  # [m] between those lines; None: two voxel pitches
    alternates: int = 4  # lines of one axis group tried when the hand cannot be placed
    extra_axes: int | None = 16  # antipodal rule: axis groups beyond the near-perpendicular ones; None: all
    density: float = 500.0  # [kg/m^3] of the object, for its weight (gravity torque)
    human_model: str = "soechting_flanders"
    human_coefficients: str = "dark"
    human_upper_arm: float = 0.30  # [m]
    human_forearm: float = 0.30  # [m]
    ik: IKOptions = field(default_factory=IKOptions)
    ranking: RankingOptions = field(default_factory=RankingOptions)
    max_candidates: int | None = None  # plan only N fitting couples, evenly spread over them
    plan_motion: bool = True  # also plan the reaching motion to the best grasp
    motion: MotionOptions = field(default_factory=MotionOptions)
    motion_attempts: int = 8  # candidates tried, best first, before giving up on a motion
    progress: bool = False  # tqdm bar over candidates
    workers: int = 1  # processes planning candidates in parallel (each with its own plant)
    block_size: int = 8  # candidates per block: warm starts stay within a block

    def __post_init__(self):
        if self.human_model not in HUMAN_MODELS:
            raise OptionsError(
                f"unknown human model {self.human_model!r}; choose from {', '.join(HUMAN_MODELS)}"
            )
        if self.max_candidates is not None and self.max_candidates < 1:
            raise OptionsError(f"max_candidates must be at least 1, got {self.max_candidates}")
        if self.workers < 1 or self.block_size < 1:
            raise OptionsError(
                f"workers and block_size must be at least 1, got {self.workers}, {self.block_size}"
            )
        if not (np.isfinite(self.friction_coefficient) and self.friction_coefficient > 0):
            raise OptionsError(f"friction_coefficient must be positive, got {self.friction_coefficient!r}")
        if not (np.isfinite(self.density) and self.density > 0):
            raise OptionsError(f"density must be positive [kg/m^3], got {self.density!r}")
        if self.alternates < 1:
            raise OptionsError(f"alternates must be at least 1, got {self.alternates}")
        if self.extra_axes is not None and self.extra_axes < 0:
            raise OptionsError(f"extra_axes must be at least 0, got {self.extra_axes}")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("progress")
        d.pop("workers")  # how many processes ran does not change the answer
        return d

    @classmethod
    def from_dict(cls, d: dict) -> PlanOptions:
        d = dict(d)
        ik = IKOptions(**d.pop("ik", {}))
        ranking = RankingOptions(**d.pop("ranking", {}))
        motion = MotionOptions(**d.pop("motion", {}))
        return cls(ik=ik, ranking=ranking, motion=motion, **d)


@dataclass(frozen=True)
class GraspPlan:
    """The result of :func:`plan_grasp`: every candidate with its numbers, and the best."""

    object: dict  # path, scale, X_WO (4x4), voxel pitch, COM, watertight, voxel count
    robot: dict  # model file, joint names, frames, pinch point, axes, opening
    options: dict
    candidates: tuple  # of Candidate
    best_index: int | None
    counts: dict  # rays, perpendicular rays, couples by status, feasible
    timings_s: dict  # seconds per stage
    schema_version: int = SCHEMA_VERSION
    notes: tuple = ()
    scene: dict = field(default_factory=dict)  # table, obstacles, home posture, source file
    motion: Motion | None = None  # the reaching motion to the best grasp
    motion_error: str | None = None  # why there is none, when the best had to be given up

    @property
    def best(self) -> Candidate | None:
        return None if self.best_index is None else self.candidates[self.best_index]

    @property
    def feasible(self) -> tuple:
        return tuple(c for c in self.candidates if c.feasible)

    @property
    def pareto(self) -> tuple:
        return tuple(c for c in self.candidates if c.pareto)

    @property
    def X_WO(self) -> RigidTransform:
        return RigidTransform(np.asarray(self.object["X_WO"], float))

    def reanalyze(self) -> tuple:
        """The object's shape and contacts again, with the plan's own settings (for views)."""
        o, obj = self.options, self.object
        shape = analyze_object(
            resolve_path(obj["path"]), scale=obj["scale"], pitch=o["voxel_pitch"], body=obj.get("body")
        )
        contacts = sample_contacts(
            shape,
            alpha_step_deg=o["alpha_step_deg"],
            beta_step_deg=o["beta_step_deg"],
            refine=o["refine_contacts"],
        )
        return shape, contacts

    def to_dict(self) -> dict:
        return {
            "schema_version": self.schema_version,
            "generator": "drake-grasp",
            "options": self.options,
            "object": self.object,
            "robot": self.robot,
            "counts": self.counts,
            "timings_s": self.timings_s,
            "notes": list(self.notes),
            "best_index": self.best_index,
            "candidates": [c.to_dict() for c in self.candidates],
            "scene": self.scene,
            "trajectory": None if self.motion is None else self.motion.to_dict(),
            "motion_error": self.motion_error,
        }

    def to_json(self, path: str | os.PathLike) -> Path:
        """Write the plan as JSON (poses as 4x4 lists, angles in deg where named _deg)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def from_dict(cls, d: dict) -> GraspPlan:
        if d.get("schema_version") != SCHEMA_VERSION:
            raise OptionsError(
                f"plan schema version {d.get('schema_version')!r} is not {SCHEMA_VERSION}; "
                "re-plan with this version of drake-grasp"
            )
        return cls(
            object=d["object"],
            robot=d["robot"],
            options=d["options"],
            candidates=tuple(Candidate.from_dict(c) for c in d["candidates"]),
            best_index=d["best_index"],
            counts=d["counts"],
            timings_s=d["timings_s"],
            schema_version=d["schema_version"],
            notes=tuple(d.get("notes", ())),
            scene=d.get("scene", {}),
            motion=None if d.get("trajectory") is None else Motion.from_dict(d["trajectory"]),
            motion_error=d.get("motion_error"),
        )


def load_plan(path: str | os.PathLike) -> GraspPlan:
    """Read a plan written by :meth:`GraspPlan.to_json`."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise OptionsError(f"plan file not found: {path}") from exc
    except json.JSONDecodeError as exc:
        raise OptionsError(f"{path} is not JSON: {exc}") from exc
    if not isinstance(data, dict) or data.get("generator") != "drake-grasp":
        raise OptionsError(f"{path} is not a drake-grasp plan")
    return GraspPlan.from_dict(data)


# -- poses ----------------------------------------------------------------------------------
def as_pose(X, *, name: str = "X_WO") -> RigidTransform:
    """A RigidTransform from a RigidTransform or a 4x4 matrix, checked finite and rigid."""
    if isinstance(X, RigidTransform):
        m = X.GetAsMatrix4()
    else:
        try:
            m = np.asarray(X, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidPoseError(f"{name} must be a 4x4 matrix or a RigidTransform") from exc
    if m.shape != (4, 4):
        raise InvalidPoseError(f"{name} must be 4x4, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise InvalidPoseError(f"{name} has NaN or infinite entries")
    R = m[:3, :3]
    if (
        not np.allclose(R @ R.T, np.eye(3), atol=1e-6)
        or np.linalg.det(R) < 0
        or not np.allclose(m[3], [0, 0, 0, 1])
    ):
        raise InvalidPoseError(f"{name} is not a rigid transform (rotation not orthonormal)")
    return RigidTransform(RotationMatrix(R), m[:3, 3])


def object_pose(shape_mesh, *, xyz=None, rpy_deg=(0.0, 0.0, 0.0), spot_xy=(0.36, 0.0)) -> RigidTransform:
    """X_WO from a position and roll-pitch-yaw [deg]; without ``xyz`` the object rests on
    the table (its lowest point on z = 0) with its bounding-box centre over ``spot_xy``."""
    for name, v in (("rpy", rpy_deg), ("xyz", xyz)):
        if v is None:
            continue
        a = np.asarray(v, dtype=float)
        if a.shape != (3,):
            raise InvalidPoseError(f"{name} must have 3 values, got {a.size}")
        if not np.all(np.isfinite(a)):
            raise InvalidPoseError(f"{name} has NaN or infinite values: {a.tolist()}")
    R = RotationMatrix(RollPitchYaw(np.radians(np.asarray(rpy_deg, float))))
    if xyz is not None:
        return RigidTransform(R, np.asarray(xyz, float))
    v = shape_mesh.vertices @ R.matrix().T
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    return RigidTransform(R, [spot_xy[0] - centre[0], spot_xy[1] - centre[1], -lo[2]])


# -- the pipeline ----------------------------------------------------------------------------
def _human(options: PlanOptions, robot: RobotSpec, arm_length: float) -> HumanReference:
    if options.human_model == "elbow_down":
        model = ElbowDown()
    else:
        model = SoechtingFlanders(
            coefficients=options.human_coefficients,
            upper_arm=options.human_upper_arm,
            forearm=options.human_forearm,
            side=robot.side,
        )
    return HumanReference(model, arm_length, options.human_upper_arm + options.human_forearm)


def _robot_block(robot: RobotSpec) -> dict:
    return {
        "name": robot.name,
        "model_file": relative_to_repo(robot.model_file),
        "joint_names": list(robot.joint_names),
        "frames": {
            "shoulder": robot.shoulder_frame,
            "elbow": robot.elbow_frame,
            "wrist": robot.wrist_frame,
            "hand": robot.hand_frame,
            "pinch": robot.pinch_frame,
            "body": robot.body_frame,
        },
        "pinch_point": list(robot.p_HP),
        "closing_axis_in_hand": list(robot.closing_axis_H),
        "approach_axis_in_hand": list(robot.approach_axis_H),
        "opening_min": robot.opening_min,
        "opening_max": robot.opening_max,
        "wrist_joint": robot.wrist_joint,
        "side": robot.side,
        "base_pose": (np.array(robot.base_pose) if robot.base_pose is not None else np.eye(4)).tolist(),
        "base_link": robot.base_link,
        "robot_file": relative_to_repo(robot.source) if robot.source else None,
        "pads": list(robot.pad_geometries),
        "packages": {name: str(folder) for name, folder in robot.packages},
        "package_xml": relative_to_repo(robot.package_xml) if robot.package_xml else None,
        "source_model": robot.source_model,
        "fixed_joints": dict(robot.fixed_joints),
        "gripper": None
        if robot.gripper is None
        else {
            "model_file": relative_to_repo(robot.gripper[0]),
            "parent": robot.gripper[1],
            "X_PG": [list(r) for r in robot.gripper[2]],
        },
        "srdf": relative_to_repo(robot.srdf) if robot.srdf else None,
        "disabled_collision_pairs": [list(p) for p in robot.disabled_pairs],
        "derived": list(robot.derived),
    }


def plan_grasp(
    object_path: str | os.PathLike | None = None,
    *,
    X_WO=None,
    scale: float = 1.0,
    rpy_deg=None,
    robot: str | RobotSpec | None = None,
    options: PlanOptions | None = None,
    shape: ObjectShape | None = None,
    obstacles: tuple = (),
    table: TableSpec | None = None,
    home_q=None,
    scene_block: dict | None = None,
    body: int | None = None,
) -> GraspPlan:
    """Plan the most human-like pinch grasp of an object by the arm.

    Args:
        object_path: any mesh trimesh reads; its frame O is the mesh's own.
        X_WO: pose of O in the world (RigidTransform or 4x4) [m]; default: resting on the
            table at the robot's workspace spot, rotated by ``rpy_deg``.
        scale: multiplies the mesh coordinates.
        body: which body to grasp when the file holds several separate ones (numbered by
            decreasing area; the error for such a file lists them).
        rpy_deg: roll, pitch, yaw [deg] for the default pose (ignored when X_WO is given).
        robot: a shipped robot's name or a RobotSpec (default: the right humanoid arm).
        options: every other setting.
        shape: an already analysed object (skips loading and voxelizing).
        obstacles: scene obstacles (:class:`drake_grasp.scene.Obstacle`), kept clear by the
            collision margin like the table.
        table: the table (default: the robot's).
        home_q: the home posture [rad] the motion starts from (default: the robot's).

    Raises:
        MeshLoadError, InvalidPoseError, OptionsError, ModelError: bad input.
        ObjectTooWideError: no couple fits between the fingers.
        ObjectOutOfReachError: every candidate is beyond the arm's reach.

    A plan in which no candidate is feasible is returned, not raised: every candidate
    carries its reason.
    """
    o = options or PlanOptions()
    spec = get_robot(robot)
    if table is not None:
        spec = dataclasses.replace(spec, table=table)
    if home_q is not None:
        home = np.asarray(home_q, dtype=float)
        if home.shape != (len(spec.joint_names),) or not np.all(np.isfinite(home)):
            raise InvalidPoseError(
                f"home posture must be {len(spec.joint_names)} finite joint angles [rad], got {list(home_q)}"
            )
        spec = dataclasses.replace(spec, home_q=tuple(home))
    timings = {}
    t0 = time.perf_counter()
    if shape is None:
        shape = analyze_object(object_path, scale=scale, pitch=o.voxel_pitch, body=body)
    timings["shape"] = time.perf_counter() - t0
    if X_WO is None:
        X_WO = object_pose(shape.mesh_O, rpy_deg=rpy_deg or (0, 0, 0), spot_xy=spec.workspace_xy)
    X_WO = as_pose(X_WO)
    lowest = (shape.mesh_O.vertices @ X_WO.rotation().matrix().T + X_WO.translation())[:, 2].min()
    if lowest < -0.002:
        raise InvalidPoseError(
            f"the object reaches {-lowest * 1000:.1f} mm below the table top (z = 0); raise it"
        )

    t = time.perf_counter()
    contacts, search = search_couples(
        shape, opening_min=spec.opening_min, opening_max=spec.opening_max, options=o
    )
    timings["couples"] = time.perf_counter() - t
    kept = [c for c in search.couples if c.status != couples_mod.DUPLICATE]
    fitting = [c for c in kept if c.fits]
    shaped = [c for c in kept if c.status not in (couples_mod.OBLIQUE, couples_mod.OUTSIDE_CONE)]
    if shaped and not fitting and all(c.status == couples_mod.TOO_WIDE for c in shaped):
        narrowest = min(c.width for c in shaped)
        raise ObjectTooWideError(
            f"the object is too wide for the hand: its narrowest grasp couple is "
            f"{narrowest * 1000:.1f} mm, the fingers open {spec.opening_max * 1000:.0f} mm "
            f"({(spec.opening_max - o.hand_clearance) * 1000:.0f} mm with clearance)"
        )

    t = time.perf_counter()
    setup = _Setup(
        spec,
        Path(object_path).stem if object_path else "object",
        shape.mesh_O,
        bool(fitting),  # decomposing is the slowest set-up step: only when some couple reaches the IK
        X_WO,
        tuple(obstacles),
        o,
    )
    station, solver, placement = _station_for(setup)
    try:
        home_d, home_pair = station.min_distance(station.q_full(station.home_q), real=True)
        if not np.all(
            (station.home_q >= station.q_lower - 1e-9) & (station.home_q <= station.q_upper + 1e-9)
        ):
            raise InvalidPoseError("the home posture is outside the joint limits")
        if home_d < 0:
            raise InvalidPoseError(
                f"the home posture is in collision: {home_pair[0]} and {home_pair[1]} "
                f"at {home_d * 1000:.1f} mm"
            )
        l1, l2 = station.arm_length()
        human = solver.human
        timings["setup"] = time.perf_counter() - t

        p_S = station.pose(spec.shoulder_frame).translation()
        reach = l1 + l2 + _wrist_to_pinch(station)

        t = time.perf_counter()
        records: list = [None] * len(kept)
        bases, groups, unplanned = _candidate_bases(kept, fitting, shape, X_WO, spec, o)
        for idx in unplanned:
            why = (
                f"not planned: {o.extra_axes} oblique axis groups, spread over directions, were (extra_axes)"
            )
            records[idx] = Candidate(feasible=False, reason=why, code=Code.NOT_PLANNED, **bases[idx])
        items = _ik_items(kept, groups, bases, records, p_S, reach, spec, o)
        blocks = [items[k : k + o.block_size] for k in range(0, len(items), o.block_size)]
        bar = None
        if o.progress and items:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(items), desc="candidates", unit="cand")

        def take(results):
            groups_done = set()
            for idx, fields in results:
                records[idx] = Candidate(**fields, **bases[idx])
                groups_done.add(bases[idx]["group"])
            if bar is not None:
                bar.update(len(groups_done))

        if o.workers > 1 and len(blocks) > 1:
            _plan_parallel(station, solver, blocks, setup, take)
        else:
            for block in blocks:
                take(_solve_block(station, solver, block))
        if bar is not None:
            bar.close()
        any_in_reach = bool(items)
        timings["ik"] = time.perf_counter() - t
        if fitting and not any_in_reach:
            d = min(np.linalg.norm(bases[i]["grasp_center"] - p_S) for i, c in enumerate(kept) if c.fits)
            raise ObjectOutOfReachError(
                f"the object is out of reach: its nearest grasp is {d:.3f} m from the shoulder, "
                f"the arm reaches {reach:.3f} m"
            )

        t = time.perf_counter()
        records, best = _rank(records, o)
        timings["ranking"] = time.perf_counter() - t
        motion, motion_error = None, None
        if o.plan_motion and best is not None:
            t = time.perf_counter()
            records, best, motion, motion_error = _plan_motion(station, solver, records, best, o)
            timings["motion"] = time.perf_counter() - t
        timings["total"] = time.perf_counter() - t0

        notes = []
        if shape.repairs.actions:
            notes.append("the mesh was repaired: " + ", ".join(shape.repairs.actions))
        if not shape.watertight:
            notes.append("the mesh is not watertight: voxels may be a shell and the COM approximate")
        if isinstance(human.model, SoechtingFlanders):
            X_WT = station.pose(spec.body_frame)
            if best is not None:
                p_W = station.arm_points(station.q_full(records[best].q))[2]
                if human.model.extrapolating(human.scale * X_WT.inverse().multiply(p_W)):
                    notes.append("the best wrist position lies outside the human model's fitted range")
        counts = {
            "rays": int(contacts.hit.size),
            "rays_hit": int(contacts.hit.sum()),
            "perpendicular_rays": int(search.perpendicular.sum()),
            "couples": len(search.couples),
            "duplicates": search.count(couples_mod.DUPLICATE),
            "too_wide": search.count(couples_mod.TOO_WIDE),
            "too_narrow": search.count(couples_mod.TOO_NARROW),
            "oblique": search.count(couples_mod.OBLIQUE),
            "outside_cone": search.count(couples_mod.OUTSIDE_CONE),
            "fitting": len(fitting),
            "axis_groups": len(groups),
            "feasible": sum(c.feasible for c in records),
        }
        obj_path = relative_to_repo(object_path) if object_path else None
        object_block = {
            "path": obj_path,
            "scale": shape.scale,
            "X_WO": X_WO.GetAsMatrix4().tolist(),
            "voxel_pitch": shape.pitch,
            "com_W": X_WO.multiply(shape.p_OC).tolist(),
            "watertight": shape.watertight,
            "voxels": shape.voxels.count,
            "volume": shape.volume,
            "mass": o.density * shape.volume,
            "collision_pieces": len(placement.pieces_O),
            "body": shape.body,
            "repairs": shape.repairs.to_dict(),
        }
        opts = o.to_dict()
        opts["voxel_pitch"] = shape.pitch
        return GraspPlan(
            object=object_block,
            robot=_robot_block(spec),
            options=opts,
            candidates=tuple(records),
            best_index=best,
            counts=counts,
            timings_s={k: round(v, 4) for k, v in timings.items()},
            notes=tuple(notes),
            scene={
                **(scene_block or {"table": dataclasses.asdict(spec.table), "obstacles": []}),
                "home_q": list(spec.home_q),
            },
            motion=motion,
            motion_error=motion_error,
        )
    finally:
        _return_station(setup, station, solver, placement)


def _wrist_to_pinch(station: Station, samples: int = 64) -> float:
    """The largest distance from the wrist centre to the pinch point over sampled postures
    (constant for a hand on the wrist's body; posture-dependent when wrist joints lie between)."""
    r = station.robot
    rng = np.random.default_rng(0)
    postures = [
        station.q_full(station.home_q),
        *rng.uniform(station.q_lower, station.q_upper, (samples, len(station.q_lower))),
    ]
    far = 0.0
    for q in postures:
        station.set_q(q)
        p_W = station.pose(r.wrist_frame).translation()
        p_P = station.pose(r.hand_frame).multiply(np.asarray(r.p_HP, float))
        far = max(far, float(np.linalg.norm(p_P - p_W)))
    return far


def _candidate_bases(kept, fitting, shape, X_WO, spec, o: PlanOptions) -> tuple:
    """The world-frame fields of every kept couple, and the axis groups of the fitting ones
    (strict rule: each couple its own group), at most ``max_axes`` of them (antipodal rule),
    spread over directions. Returns ``(bases, groups, unplanned)``, the last the fitting
    couples of the groups left out."""
    mass = o.density * shape.volume
    p_WC = X_WO.multiply(shape.p_OC)
    fit_index = [i for i, c in enumerate(kept) if c.fits]
    unplanned = []  # fitting couples of the axis groups left out by max_axes
    bases = []
    for idx, c in enumerate(kept):
        p1, p2 = X_WO.multiply(c.p1_O), X_WO.multiply(c.p2_O)
        g = 0.5 * (p1 + p2)
        y = X_WO.rotation().multiply(c.axis_O)
        bases.append(
            dict(
                index=idx,
                section=c.section,
                ray=c.ray,
                alpha_deg=c.alpha_deg,
                beta_deg=c.beta_deg,
                contacts=np.vstack([p1, p2]),
                grasp_center=g,
                closing_axis=y,
                width=c.width,
                friction_cone_deg=c.cone_angles_deg,
                offset=c.offset,
                gravity_torque=gravity_torque(p_WC, g, y, mass),
                group=None,
            )
        )
    if o.strict:
        groups = [[i] for i in fit_index]
    else:
        criteria = [c for c in o.ranking.criteria() if c.name in ("friction_cone", "gravity_torque")]
        axes = np.array([bases[i]["closing_axis"] for i in fit_index]).reshape(-1, 3)
        pre = np.zeros(len(fit_index))
        for cr in criteria:
            v = [
                max(bases[i]["friction_cone_deg"])
                if cr.name == "friction_cone"
                else bases[i]["gravity_torque"]
                for i in fit_index
            ]
            pre += cr.weight * (np.abs(v) / cr.scale) ** 2
        grouped = axis_groups(axes, pre, o.merge_angle_deg)
        # Every group whose best couple is met near-perpendicularly is planned (the paper's
        # couples are among them); of the others, extra_axes spread over the directions.
        cone = np.array([max(bases[fit_index[g[0]]]["friction_cone_deg"]) for g in grouped])
        near = np.flatnonzero(cone <= o.perpendicular_tol_deg)
        rest = np.flatnonzero(cone > o.perpendicular_tol_deg)
        if o.extra_axes is not None and len(rest) > o.extra_axes:
            heads = [grouped[k][0] for k in rest]
            rest = rest[spread_axes(axes[heads], pre[heads], o.extra_axes)]
        keep = sorted({*near.tolist(), *rest.tolist()})
        for k in sorted(set(range(len(grouped))) - set(keep)):
            unplanned.extend(fit_index[i] for i in grouped[k])
        grouped = [grouped[k] for k in keep]
        groups = [[fit_index[k] for k in g] for g in grouped]
    for members in groups:
        for i in members:
            bases[i]["group"] = min(members)  # the group's seed, its first couple in list order
    return bases, groups, unplanned


def _ik_items(kept, groups, bases, records, p_S, reach, spec, o: PlanOptions) -> list:
    """Per axis group, the ``(index, g, y)`` of the couples the IK may try, in order; fills
    ``records`` for the couples that do not fit, are out of reach, or are left out."""

    def reject(idx, code, why):
        records[idx] = Candidate(feasible=False, reason=why, code=code, **bases[idx])

    items = []
    for members in groups:
        planned = []
        for idx in members:
            g = bases[idx]["grasp_center"]
            d = float(np.linalg.norm(g - p_S))
            if d > reach:
                reject(
                    idx, Code.OUT_OF_REACH, f"out of reach: {d:.3f} m from the shoulder, reach {reach:.3f} m"
                )
            else:
                planned.append((idx, g, bases[idx]["closing_axis"]))
        for idx, _, _ in planned[o.alternates :]:
            reject(idx, Code.NOT_PLANNED, f"not planned: {o.alternates} lines of its axis group come first")
        if planned:
            items.append(tuple(planned[: o.alternates]))
    for idx, c in enumerate(kept):
        if records[idx] is None and not c.fits:
            reject(idx, *rejection(c, opening_min=spec.opening_min, opening_max=spec.opening_max, options=o))
    if o.max_candidates is not None and len(items) > o.max_candidates:
        # Evenly spread over the groups (sections in order), so that a short plan still sees
        # every part of the object rather than its first sections only.
        pick = set(np.round(np.linspace(0, len(items) - 1, o.max_candidates)).astype(int).tolist())
        for k, item in enumerate(items):
            if k not in pick:
                for idx, _, _ in item:
                    reject(idx, Code.NOT_PLANNED, "not planned (max_candidates)")
        items = [item for k, item in enumerate(items) if k in pick]
    return items


def _solve_block(station: Station, solver: GraspIK, block) -> list:
    """IK of a block of axis groups, each warm-started from the block's previous answer.

    Each group's couples are tried in order until the hand can be placed at one (its sweep
    finds a free rotation); that one is solved and the group's later couples are not.
    Warm starts never cross a block boundary, so the answers do not depend on how the
    blocks are shared among processes. Returns ``[(index, Candidate fields), ...]``.
    """
    out = []
    warm = None
    for group in block:
        for n, (idx, g, y) in enumerate(group):
            sweep = solver.sweep(g, y)
            if not sweep.arcs:
                why = "the hand meets the scene at every rotation about the closing axis: " + "; ".join(
                    sweep.blocked_by
                )
                out.append((idx, {"feasible": False, "reason": why, "code": Code.HAND_BLOCKED}))
                continue
            fields = _solve_one(station, solver, idx, g, y, sweep.arcs, warm)
            out.append((idx, fields))
            if fields["feasible"]:
                warm = station.q_full(fields["q"])
            for later, _, _ in group[n + 1 :]:
                why = f"not planned: #{idx} of its axis group was"
                out.append((later, {"feasible": False, "reason": why, "code": Code.NOT_PLANNED}))
            break
    return out


def _solve_one(station: Station, solver: GraspIK, idx, g, y, arcs, warm) -> dict:
    """The Candidate fields of one couple's IK."""
    sol = solver.solve(g, y, index=idx, arcs=arcs, warm=warm)
    if not sol.feasible:
        code = Code.NO_POSTURE if sol.verification is None else Code.UNVERIFIED
        return {"feasible": False, "reason": sol.reason, "code": code}
    q_full = station.q_full(sol.q)
    p_S, p_E, p_W = station.arm_points(q_full)
    try:
        phi = elbow_elevation(p_S, p_E, p_W)
        gamma = solver.human_elevation(p_W)
    except DegenerateArmError as exc:
        return {
            "feasible": False,
            "reason": f"elbow elevation undefined: {exc}",
            "code": Code.ELBOW_UNDEFINED,
        }
    v = sol.verification
    gamma_deg = float(np.degrees(gamma))
    station.set_q(q_full)
    pad = solver.pad_point(solver.hand.CalcPoseInWorld(station.plant_context), g)
    return {
        "feasible": True,
        "reason": "",
        "code": Code.FEASIBLE,
        "q": sol.q,
        "wrist_joint_angle_deg": float(np.degrees(q_full[station.wrist_index])),
        "elbow_elevation_deg": phi.unsigned_deg,
        "elbow_elevation_signed_deg": phi.signed_deg,
        "human_elbow_elevation_deg": abs(gamma_deg),
        "human_elbow_elevation_signed_deg": gamma_deg,
        "elevation_difference_deg": abs(gamma_deg) - phi.unsigned_deg,
        "min_distance": v.min_distance,
        "pinch_error": v.position_error,
        "pad_point": (float(pad[1]), float(pad[2])),
        "axis_error_deg": v.angle_error_deg,
    }


_WORKER: dict = {}


class _Pool:
    """Worker processes kept between plans of the same setup (robot, object placement,
    obstacles, IK and human-model options), so a loop of plans pays their start-up once."""

    def __init__(self, key: bytes, setup: tuple, workers: int):
        import concurrent.futures as cf
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        self.key = key
        self.counter = ctx.Value("i", 0)
        self.workers = workers
        self.executor = cf.ProcessPoolExecutor(
            workers - 1, mp_context=ctx, initializer=_worker_init, initargs=(*setup, self.counter)
        )

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


_POOL: list = []  # at most one live _Pool
_POOL_LOCK = threading.Lock()


@dataclasses.dataclass
class _Setup:
    """What a station and its IK are built from: robot, object mesh and pose, obstacles, IK
    and human-model options. The object's convex pieces are made only when needed."""

    spec: RobotSpec
    name: str
    mesh_O: object  # trimesh.Trimesh
    decompose: bool  # convex pieces (CoACD) rather than the hull
    X_WO: RigidTransform
    obstacles: tuple
    options: PlanOptions

    @functools.cached_property
    def key(self) -> bytes:
        import hashlib
        import pickle

        o = self.options
        mesh = hashlib.sha256(
            np.ascontiguousarray(self.mesh_O.vertices, float).tobytes()
            + np.ascontiguousarray(self.mesh_O.faces, np.int64).tobytes()
        ).digest()
        return pickle.dumps((self.spec, self.name, mesh, self.decompose, self.X_WO.GetAsMatrix4().tobytes(),
                             self.obstacles, o.ik, o.human_model, o.human_coefficients, o.human_upper_arm,
                             o.human_forearm))  # fmt: skip

    @functools.cached_property
    def placement(self) -> ObjectPlacement:
        pieces = convex_pieces(self.mesh_O) if self.decompose else [self.mesh_O.convex_hull]
        return ObjectPlacement(name=self.name, pieces_O=tuple(pieces), X_WO=self.X_WO)

    def args(self) -> tuple:
        """What a worker process builds its own station from."""
        return self.spec, self.placement, self.obstacles, self.options


_STATION: list = []  # the idle cached entry, at most one: (key, stamps, station, solver, placement)
_STATION_LOCK = threading.Lock()


def _station_for(setup: _Setup) -> tuple:
    """Check out the station, grasp IK and object placement of a setup: the ones the last
    plan of the same setup returned (a loop of plans builds its plant, scene graph and
    contexts once), else new ones. A plan in another thread meanwhile builds its own, and
    files the models were read from are checked for changes. Every use sets the posture it
    queries, so nothing carries over between plans but the built objects."""
    with _STATION_LOCK:
        if _STATION and _STATION[0][0] == setup.key:
            _, stamps, *built = _STATION.pop()
            if _stamps(p for p, _, _ in stamps) == stamps:
                return tuple(built)
    spec, placement, obstacles, o = setup.args()
    return (*_build(spec, placement, obstacles, o), placement)


def _build(spec, placement, obstacles, options) -> tuple:
    """A new station and its grasp IK (each process builds its own: they are not shared)."""
    station = Station(
        spec,
        obj=placement,
        obstacles=obstacles,
        support_offset=options.ik.collision_margin - options.ik.table_margin,
    )
    l1, l2 = station.arm_length()
    return station, GraspIK(station, _human(options, spec, l1 + l2), options.ik)


def _return_station(setup: _Setup, station, solver, placement) -> None:
    """Keep a checked-out station for the next plan of the same setup."""
    with _STATION_LOCK:
        _STATION[:] = [(setup.key, _stamps(_model_files(setup, station)), station, solver, placement)]


def _model_files(setup: _Setup, station) -> set:
    """The files a station was built from: robot model, package.xml, obstacle meshes and
    every mesh the scene graph read from a file."""
    from pydrake.geometry import Convex, Mesh

    files = {setup.spec.model_file, setup.spec.package_xml}
    files |= {ob.params.get("path") for ob in setup.obstacles}
    inspector = station.scene_graph.model_inspector()
    for gid in inspector.GetAllGeometryIds():
        shape = inspector.GetShape(gid)
        if isinstance(shape, Mesh | Convex) and shape.source().is_path():
            files.add(shape.source().path())
    return {str(f) for f in files if f}


def _stamps(paths) -> tuple:
    """(path, modification time, size) of each file, sorted; a missing file stamps as -1."""
    out = []
    for path in sorted(paths):
        try:
            st = os.stat(path)
            out.append((path, st.st_mtime_ns, st.st_size))
        except OSError:
            out.append((path, -1, -1))
    return tuple(out)


def _pool_for(setup: _Setup, workers: int) -> _Pool:
    import atexit

    key = setup.key + str(workers).encode()
    if _POOL and _POOL[0].key == key:
        return _POOL[0]
    if _POOL:
        _POOL.pop().close()
    else:
        atexit.register(lambda: _POOL and _POOL.pop().close())
    _POOL.append(_Pool(key, setup.args(), workers))
    return _POOL[0]


def _plan_parallel(station, solver, blocks, setup, take) -> None:
    """Blocks shared between this process and ``workers - 1`` forked ones.

    Every process takes the next unplanned block from a shared counter, so the load balances
    itself and this process starts at once, while the workers are still building their own
    plants (Drake's programs are not shareable between processes or threads).
    """
    from threadpoolctl import threadpool_limits

    with _POOL_LOCK:  # one plan at a time uses the worker pool and its counter
        pool = _pool_for(setup, setup.options.workers)
        with pool.counter.get_lock():
            pool.counter.value = 0
        futures = [pool.executor.submit(_worker_run, blocks) for _ in range(pool.workers - 1)]
        with threadpool_limits(1):
            for k in _claim(pool.counter, len(blocks)):
                take(_solve_block(station, solver, blocks[k]))
        for f in futures:
            for results in f.result():
                take(results)


def _claim(counter, n: int):
    """Indices of blocks, each claimed by exactly one process."""
    while True:
        with counter.get_lock():
            k = counter.value
            counter.value += 1
        if k >= n:
            return
        yield k


def _worker_init(spec, placement, obstacles, options, counter) -> None:
    """Each worker process builds its own plant, scene graph and IK (they are not shared),
    and keeps numpy's BLAS to one thread: two workers with two threads each on two cores
    ran 25 % slower than one thread each."""
    from threadpoolctl import threadpool_limits

    _WORKER["limits"] = threadpool_limits(1)
    station, solver = _build(spec, placement, obstacles, options)
    _WORKER.update(station=station, solver=solver, counter=counter)


def _worker_run(blocks) -> list:
    w = _WORKER
    return [_solve_block(w["station"], w["solver"], blocks[k]) for k in _claim(w["counter"], len(blocks))]


def _plan_motion(station, solver, records, best, o: PlanOptions) -> tuple:
    """The reaching motion to the best grasp. A best grasp with no collision-free motion is
    marked infeasible with the reason and the ranking redone, up to ``motion_attempts``;
    the error then counts the reasons (reach, joint limits, collision, optimizer)."""
    planner = MotionPlanner(station, solver.human_elevation, o.motion)
    q_home = station.q_full(station.home_q)
    why = {}
    for _ in range(o.motion_attempts):
        if best is None:
            break
        try:
            motion = planner.plan(q_home, station.q_full(records[best].q))
            return records, best, motion, None
        except MotionPlanningError as exc:
            text = str(exc)
            kinds = (("out of reach", "reach"), ("joint limits", "limits"), ("collision", "colli"))
            kind = next((k for k, word in kinds if word in text), "optimizer")
            why[kind] = why.get(kind, 0) + 1
            records[best] = dataclasses.replace(
                records[best],
                feasible=False,
                reason=f"no reaching motion: {exc}",
                code=Code.NO_MOTION,
                score=None,
                pareto=False,
            )
            records, best = _rank(records, o)
    tried = sum(why.values())
    counts = ", ".join(f"{n} {k}" for k, n in sorted(why.items(), key=lambda kv: -kv[1]))
    return records, best, None, f"no reaching motion for the {tried} best candidates ({counts})"


def _rank(records: list, o: PlanOptions) -> tuple:
    """Scores and Pareto flags of the feasible records, and the best one's index."""
    criteria = o.ranking.criteria(paper_only=o.strict)
    feas = [i for i, c in enumerate(records) if c.feasible]
    v = values([records[i] for i in feas], criteria)
    scores, best_k = rank(v, criteria, o.ranking.rule)
    front = set(pareto_front(v).tolist()) if feas else set()
    out = list(records)
    for k, i in enumerate(feas):
        out[i] = dataclasses.replace(records[i], score=float(scores[k]), pareto=k in front)
    return out, (feas[best_k] if best_k is not None else None)


def plan_scene(scene, *, options: PlanOptions | None = None) -> GraspPlan:
    """Plan the grasp and the reaching motion in a scene (a Scene or a scene file path)."""
    from .scene import Scene, check_overlaps, load_scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    spec = get_robot(scene.robot)
    spec = dataclasses.replace(spec, table=scene.table)
    t = scene.target
    t0 = time.perf_counter()
    shape = analyze_object(t.mesh, scale=t.scale, pitch=(options or PlanOptions()).voxel_pitch)
    t_shape = time.perf_counter() - t0
    X_WO = object_pose(shape.mesh_O, xyz=t.xyz, rpy_deg=t.rpy_deg, spot_xy=spec.workspace_xy)
    placed = shape.mesh_O.copy()
    placed.apply_transform(X_WO.GetAsMatrix4())
    check_overlaps(scene, placed)
    block = {
        "source": relative_to_repo(scene.source) if scene.source else None,
        "table": dataclasses.asdict(scene.table),
        "obstacles": [ob.to_dict() for ob in scene.obstacles],
    }
    plan = plan_grasp(
        t.mesh,
        X_WO=X_WO,
        scale=t.scale,
        robot=spec,
        options=options,
        shape=shape,
        obstacles=scene.obstacles,
        home_q=scene.home_q,
        scene_block=block,
    )
    timings = dict(plan.timings_s)
    timings["shape"] = round(t_shape, 4)
    timings["total"] = round(timings["total"] + t_shape, 4)
    return dataclasses.replace(plan, timings_s=timings)
