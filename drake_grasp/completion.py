"""A robot file's description completed from its model.

The vendor model is prepared (:func:`~drake_grasp.assembly.prepare_urdf`) and composed with
the base weld and any gripper into model directives; a scratch plant of the result at the
home posture gives what the file leaves out (:mod:`drake_grasp.derive`): the centres, the hand
frame (the last joint's child link), the pads named by link, the pinch point, closing and
approach axes, the opening, the body frame and the workspace spot. Frames derived for the
centres, the pinch point and the body are added to the directives by name, so that the plan's
model file shows them to any checker.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from . import derive
from .assembly import (
    Weld,
    add_robot,
    compose,
    disable_pairs,
    is_directives,
    prepare_model,
    prepare_urdf,
    urdf_root_link,
    user_directives,
)
from .robot import RobotSpec
from .scene import Table
from .station import find_frame, joint_indices

DERIVED_FRAME = "drake_grasp_{}"
R_WT = RollPitchYaw(0.0, 0.0, -np.pi / 2).ToRotationMatrix()  # body frame: x right, y forward, z up
OBJECT_HEIGHT = 0.08  # [m] the height at which the default workspace spot is reached well
REACH_FRACTION = 0.60  # of the arm's full reach, to the spot at that height


class _Scratch:
    """The robot alone in a plant at its home posture (the same loader as the station's)."""

    def __init__(self, spec: RobotSpec):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.added = add_robot(plant, spec)
        self.model_instances = self.added.instances
        plant.Finalize()
        disable_pairs(plant, scene_graph, spec.disabled_pairs)
        self.plant, self.scene_graph = plant, scene_graph
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        q_index, _ = joint_indices(plant, spec)
        q = np.zeros(plant.num_positions())
        q[q_index] = spec.home_q
        plant.SetPositions(self.plant_context, q)

    def frame(self, name: str):
        return find_frame(self.plant, self.model_instances, name)

    def position(self, name: str) -> np.ndarray:
        return self.frame(name).CalcPoseInWorld(self.plant_context).translation().copy()


def _instance(name: str) -> str:
    return re.sub(r"\W", "_", name) or "robot"


def complete(draft: RobotSpec, *, gripper: dict | None = None) -> RobotSpec:
    """The draft of a robot file (empty frame names and None for what it leaves out) made
    whole; see the module docstring."""
    packages, fixed = dict(draft.packages), dict(draft.fixed_joints)
    model = Path(draft.model_file)
    inst = _instance(draft.name)
    arm = None
    if is_directives(model):
        arm, _ = user_directives(model, packages, fixed)
        prepared = model
    else:
        prepared = prepare_model(model, packages, fixed, base_link=draft.base_link)
    roles = ("shoulder", "elbow", "wrist", "hand", "pinch", "body")
    missing = [k for k in roles if not getattr(draft, f"{k}_frame")]
    given = {k for k in ("p_HP", "closing_axis_H", "approach_axis_H") if getattr(draft, k) is not None}
    compose_needed = arm is not None or gripper is not None or prepared != model or bool(missing)

    def scoped(link: str) -> str:
        return link if "::" in link or arm is not None else f"{inst}::{link}"

    welds, models = [], []
    if draft.base_link is not None:
        welds.append(Weld("world", scoped(draft.base_link), RigidTransform(np.array(draft.base_pose))))
    record = None
    if gripper is not None:
        g_file = prepare_urdf(gripper["model"], packages, {})
        root = gripper["root"] or urdf_root_link(g_file)
        models.append(("gripper", g_file))
        welds.append(Weld(scoped(gripper["parent"]), f"gripper::{root}", gripper["X_PG"]))
        record = (str(gripper["model"]), gripper["parent"], tuple(map(tuple, gripper["X_PG"].GetAsMatrix4())))

    def composed(frames=()):
        if not compose_needed:
            return model
        return compose(prepared, name=inst, arm=arm, welds=tuple(welds), models=tuple(models), frames=frames)

    stage = dataclasses.replace(draft, model_file=composed(), gripper=record)
    easy = not missing and not isinstance(draft.pad_geometries, dict) and len(given) == 3
    if easy and draft.opening_max is not None and draft.workspace_xy is not None:
        return _finish(stage, draft, model, prepared, compose_needed, ())
    st = _Scratch(stage)
    joints = draft.joint_names
    derived, frames, values = [], [], {}
    centres = {}
    if any(k in missing for k in ("shoulder", "elbow", "wrist", "body")):
        centres = derive.derive_centres(derive.joint_axes(st, joints))

    def add_frame(role: str, body, X_BF: RigidTransform) -> str:
        name = DERIVED_FRAME.format(role)
        scope = st.plant.GetModelInstanceName(body.model_instance())
        frames.append((f"{scope}::{name}", f"{scope}::{body.name()}", X_BF))
        derived.append(role)
        return name

    def at(role, body, p_W, R_W=None):
        X_WB = body.EvalPoseInWorld(st.plant_context)
        X_WF = RigidTransform(R_W if R_W is not None else X_WB.rotation(), p_W)
        return add_frame(role, body, X_WB.inverse().multiply(X_WF))

    names = {k: getattr(draft, f"{k}_frame") for k in roles}
    for role in ("shoulder", "elbow", "wrist"):
        if role in missing:
            c = centres[role]
            names[role] = at(role, st.plant.GetBodyByName(c.body), c.p_W)
    home = {
        r: centres[r].p_W if r in missing else st.position(names[r]) for r in ("shoulder", "elbow", "wrist")
    }
    p_S = home["shoulder"]
    if "hand" in missing:
        names["hand"] = st.plant.GetJointByName(joints[-1]).child_body().name()
        derived.append("hand")
    hand_frame = st.frame(names["hand"])
    X_HW = hand_frame.CalcPoseInWorld(st.plant_context).inverse()
    pads = draft.pad_geometries
    ids, pad_names = derive.find_pads(st, pads)
    if isinstance(pads, dict):
        pads = pad_names
        derived.append("pads")
    # The approach runs from the hand body's origin (the flange side) to the pads.
    p_HB = X_HW.multiply(hand_frame.body().EvalPoseInWorld(st.plant_context).translation())
    hand = derive.hand_geometry(
        st, ids, pad_names, names["hand"], draft.closing_axis_H, draft.approach_axis_H, p_HB
    )
    values["closing_axis_H"] = draft.closing_axis_H or _clean(hand.u_H)
    if draft.p_HP is not None:
        p_HP = np.asarray(draft.p_HP, float)
    elif "pinch" not in missing:
        p_HP = X_HW.multiply(st.position(names["pinch"]))
        derived.append("pinch_point")
    else:
        p_HP = hand.p_mid_H
        derived.append("pinch_point")
    values["p_HP"] = _clean(p_HP)
    p_HP = np.asarray(values["p_HP"])
    if draft.approach_axis_H is None:
        values["approach_axis_H"] = _clean(hand.a_H)
        derived.append("approach_axis")
    if draft.opening_max is None:
        values["opening_max"] = float(hand.gap)
        derived.append("opening")
    if "pinch" in missing:
        X_WH = X_HW.inverse()
        names["pinch"] = at("pinch", hand_frame.body(), X_WH.multiply(p_HP), X_WH.rotation())
    if "body" in missing:
        base = st.plant.GetJointByName(joints[0]).parent_body()
        names["body"] = at("body", base, p_S, R_WT)
    if draft.closing_axis_H is None:
        derived.append("closing_axis")
    if draft.workspace_xy is None:
        values["workspace_xy"] = _workspace(st, draft, names["hand"], home, p_HP)
        derived.append("workspace_xy")
    spec = dataclasses.replace(
        stage,
        model_file=composed(tuple(frames)) if frames else stage.model_file,
        **{f"{k}_frame": v for k, v in names.items()},
        pad_geometries=tuple(pads),
        **values,
    )
    return _finish(spec, draft, model, prepared, compose_needed, tuple(dict.fromkeys(derived)))


def _clean(v) -> tuple:
    """Derived numbers without round-off dust (1e-9 m, 1e-9 of a unit vector)."""
    return tuple(float(x) + 0.0 for x in np.round(np.asarray(v, float), 9))


def _finish(spec, draft, model, prepared, compose_needed, derived) -> RobotSpec:
    source = str(draft.model_file) if (compose_needed or prepared != model) else None
    return dataclasses.replace(spec, source_model=source, derived=derived)


def _workspace(st: _Scratch, draft: RobotSpec, hand_frame: str, home: dict, p_HP) -> tuple:
    """A spot on the table in front of the shoulder, where an object's middle (8 cm up) lies at
    60 % of the arm's full reach: the shoulder-elbow and elbow-wrist lengths and the wrist to
    pinch point distance at home."""
    p_S, p_E, p_W = home["shoulder"], home["elbow"], home["wrist"]
    X_WH = st.frame(hand_frame).CalcPoseInWorld(st.plant_context)
    reach = np.linalg.norm(p_E - p_S) + np.linalg.norm(p_W - p_E) + np.linalg.norm(X_WH.multiply(p_HP) - p_W)
    dz = p_S[2] - OBJECT_HEIGHT
    d = float(np.sqrt(max((REACH_FRACTION * reach) ** 2 - dz * dz, 0.0)))
    t = Table()  # the default table: a robot file places no table
    near = t.center_xy[0] - t.size[0] / 2 + 0.10
    return (float(max(p_S[0] + d, near)), float(p_S[1]))
