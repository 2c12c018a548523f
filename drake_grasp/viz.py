"""Meshcat views of a plan: live (a local server), recorded, and as a self-contained HTML page.

Built on Drake's own Meshcat (``pydrake.geometry.Meshcat``) and ``MeshcatVisualizer``. The
robot is drawn by the visualizer from its model file; everything else lives under
``/drake_grasp`` in the scene tree, where each part can be toggled in meshcat's controls:

- ``table``, ``object`` and ``obstacles/<name>``: the scene;
- ``voxels``: the object's filled voxels (hidden at first);
- ``rays``: the rays of one section (alpha) from the COM to their contacts, green where the
  ray met the surface perpendicularly;
- ``couples/feasible/<i>`` coloured by score (yellow best, dark worst), ``couples/rejected``
  in red, ``couples/best`` thick and blue;
- the robot in the chosen posture, and the reaching motion as a recording with meshcat's
  playback controls.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Box,
    Cylinder,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import DiagramBuilder

from .assembly import add_robot
from .robot import MODELS_DIR, resolve_path
from .shape import load_mesh, load_obstacle_mesh

ROOT = "/drake_grasp"
OBJECT_RGBA = Rgba(0.85, 0.15, 0.15, 1.0)
TABLE_RGBA = Rgba(0.62, 0.52, 0.40, 1.0)
OBSTACLE_RGBA = Rgba(0.35, 0.45, 0.75, 0.9)
CAMERA = (np.array([0.95, -0.75, 0.60]), np.array([0.25, 0.0, 0.15]))  # eye and target in W [m]


def _viridis(x: float) -> Rgba:
    import matplotlib

    r, g, b, _ = matplotlib.colormaps["viridis"](float(np.clip(x, 0.0, 1.0)))
    return Rgba(r, g, b, 1.0)


class PlanView:
    """A meshcat view of a plan (a :class:`~drake_grasp.planner.GraspPlan`).

    Args:
        plan: the plan to show.
        meshcat: a Meshcat to draw into (default: a new one on a free local port).
    """

    def __init__(self, plan, *, meshcat: Meshcat | None = None):
        self.plan = plan
        self.meshcat = meshcat or Meshcat()
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        add_robot(plant, plan_robot(plan.robot))
        plant.Finalize()
        params = MeshcatVisualizerParams()
        params.role = Role.kIllustration
        params.prefix = "robot"
        self.visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, self.meshcat, params)
        self.plant = plant
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._index = [plant.GetJointByName(n).position_start() for n in plan.robot["joint_names"]]

    @property
    def url(self) -> str:
        return self.meshcat.web_url()

    # -- the scene --------------------------------------------------------------------------
    def _set(self, path, shape, X: RigidTransform, rgba: Rgba):
        self.meshcat.SetObject(path, shape, rgba)
        self.meshcat.SetTransform(path, X)

    def draw_scene(self) -> None:
        """Table, object (its mesh) and obstacles."""
        mc = self.meshcat
        table = self.plan.scene.get("table") or {"size": (1.2, 1.4, 0.04), "center_xy": (0.65, 0.0)}
        size = table["size"]
        cx, cy = table["center_xy"]
        self._set(f"{ROOT}/table", Box(*size), RigidTransform([cx, cy, -size[2] / 2]), TABLE_RGBA)
        obj = self.plan.object
        mesh = load_mesh(resolve_path(obj["path"]), scale=obj["scale"], body=obj.get("body"))
        mc.SetTriangleMesh(
            f"{ROOT}/object", mesh.vertices.T.astype(float), mesh.faces.T.astype(np.int32), OBJECT_RGBA
        )
        mc.SetTransform(f"{ROOT}/object", RigidTransform(np.array(obj["X_WO"])))
        for ob in self.plan.scene.get("obstacles", []):
            path = f"{ROOT}/obstacles/{ob['name']}"
            X = RigidTransform(np.array(ob["X_WG"]))
            if ob["shape"] == "box":
                self._set(path, Box(*ob["size"]), X, OBSTACLE_RGBA)
            elif ob["shape"] == "cylinder":
                self._set(path, Cylinder(ob["radius"], ob["length"]), X, OBSTACLE_RGBA)
            elif ob["shape"] == "sphere":
                self._set(path, Sphere(ob["radius"]), X, OBSTACLE_RGBA)
            else:
                m = load_obstacle_mesh(resolve_path(ob["path"]), scale=ob["scale"])
                mc.SetTriangleMesh(
                    path, m.vertices.T.astype(float), m.faces.T.astype(np.int32), OBSTACLE_RGBA
                )
                mc.SetTransform(path, X)

    def draw_voxels(self, *, visible: bool = False) -> None:
        """The filled voxels as a point cloud (one point per voxel centre)."""
        shape, _ = self._analysis()
        X_WO = RigidTransform(np.array(self.plan.object["X_WO"]))
        centres = shape.voxels.centers_O()
        p_W = (X_WO.rotation().matrix() @ centres.T) + X_WO.translation()[:, None]
        cloud = PointCloud(p_W.shape[1], Fields(BaseField.kXYZs))
        cloud.mutable_xyzs()[:] = p_W
        self.meshcat.SetObject(f"{ROOT}/voxels", cloud, shape.pitch, Rgba(0.9, 0.5, 0.1, 1.0))
        self.meshcat.SetProperty(f"{ROOT}/voxels", "visible", visible)

    def draw_rays(self, section: int | None = None) -> int:
        """The rays of one section from the COM to their contacts; returns the section.

        Default section: that of the best candidate (else 0).
        """
        from .couples import perpendicular_rays

        _, contacts = self._analysis()
        if section is None:
            best = self.plan.best
            section = best.section if best is not None else 0
        if not 0 <= section < contacts.num_sections:
            from .errors import OptionsError

            raise OptionsError(f"section must be in [0, {contacts.num_sections - 1}], got {section}")
        perp, _ = perpendicular_rays(contacts, eps_deg=self.plan.options["perpendicular_tol_deg"])
        X_WO = RigidTransform(np.array(self.plan.object["X_WO"]))
        origin = X_WO.multiply(contacts.p_OC)
        self.meshcat.Delete(f"{ROOT}/rays")
        for label, mask, rgba in (
            ("perpendicular", perp[section] & contacts.hit[section], Rgba(0.1, 0.7, 0.2, 1)),
            ("other", ~perp[section] & contacts.hit[section], Rgba(0.55, 0.55, 0.55, 1)),
        ):
            pts = contacts.points_O[section][mask]
            if len(pts) == 0:
                continue
            end = X_WO.rotation().matrix() @ pts.T + X_WO.translation()[:, None]
            start = np.repeat(origin[:, None], end.shape[1], axis=1)
            self.meshcat.SetLineSegments(f"{ROOT}/rays/{label}", start, end, 2.0, rgba)
        return section

    def draw_couples(self) -> None:
        """Every candidate couple as a line between its contacts."""
        mc = self.meshcat
        mc.Delete(f"{ROOT}/couples")
        cands = self.plan.candidates
        feas = [c for c in cands if c.feasible]
        scores = np.array([c.score for c in feas]) if feas else np.zeros(0)
        lo, hi = (scores.min(), scores.max()) if len(scores) else (0.0, 1.0)
        for c in feas:
            x = 1.0 - (c.score - lo) / (hi - lo) if hi > lo else 1.0
            a, b = c.contacts
            mc.SetLineSegments(f"{ROOT}/couples/feasible/{c.index}", a[:, None], b[:, None], 3.0, _viridis(x))
        rejected = [c for c in cands if not c.feasible]
        if rejected:
            start = np.array([c.contacts[0] for c in rejected]).T
            end = np.array([c.contacts[1] for c in rejected]).T
            mc.SetLineSegments(f"{ROOT}/couples/rejected", start, end, 1.0, Rgba(0.8, 0.2, 0.2, 0.6))
        best = self.plan.best
        if best is not None:
            a, b = best.contacts
            mc.SetLineSegments(f"{ROOT}/couples/best", a[:, None], b[:, None], 6.0, Rgba(0.1, 0.3, 0.95, 1))

    # -- the robot --------------------------------------------------------------------------
    def set_posture(self, q, t: float = 0.0) -> None:
        full = self.plant.GetPositions(self.plant_context).copy()
        full[self._index] = np.asarray(q, float)
        self.context.SetTime(t)
        self.plant.SetPositions(self.plant_context, full)
        self.diagram.ForcedPublish(self.context)

    def record_motion(self) -> bool:
        """Record the reaching motion for meshcat's playback; False if the plan has none."""
        m = self.plan.motion
        if m is None:
            return False
        self.visualizer.StartRecording(set_transforms_while_recording=True)
        for t, q in zip(m.t, m.q, strict=True):
            self.set_posture(q, float(t))
        self.visualizer.StopRecording()
        self.visualizer.PublishRecording()
        return True

    def show(self, *, section: int | None = None, voxels: bool = False) -> None:
        """Draw everything: scene, voxels (hidden unless ``voxels``), rays, couples, the chosen
        posture (or the home posture when there is none) and the motion recording."""
        self.draw_scene()
        self.draw_voxels(visible=voxels)
        self.draw_rays(section)
        self.draw_couples()
        best = self.plan.best
        if not self.record_motion():
            home = self.plan.scene.get("home_q")
            if best is not None:
                self.set_posture(best.q)
            elif home is not None:
                self.set_posture(home)
            else:
                self.diagram.ForcedPublish(self.context)
        self.meshcat.SetCameraPose(*CAMERA)

    def static_html(self, path: str | os.PathLike) -> Path:
        """Write a self-contained page (no server, no network) that replays the view."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.meshcat.StaticHtml())
        return path

    # -- helpers ----------------------------------------------------------------------------
    def _analysis(self):
        if not hasattr(self, "_cached"):
            self._cached = self.plan.reanalyze()
        return self._cached


def plan_robot(block: dict):
    """What :func:`~drake_grasp.assembly.add_robot` needs, from a plan's robot block: the
    model file the planner loaded (its composed directives or URDF), the package map and the
    base weld; when that file is gone (a cleared cache), the robot file completed again."""
    from types import SimpleNamespace

    model = resolve_path(block["model_file"])
    if not model.is_file() and block.get("robot_file"):
        from .robots import get_robot

        return get_robot(str(resolve_path(block["robot_file"])))
    xml = block.get("package_xml")
    return SimpleNamespace(
        model_file=model,
        package_xml=resolve_path(xml) if xml else MODELS_DIR / "package.xml",
        packages=tuple((k, v) for k, v in (block.get("packages") or {}).items()),
        source_model=block.get("source_model"),
        base_link=block.get("base_link"),
        base_pose=block.get("base_pose"),
    )


def show_plan(plan, *, meshcat: Meshcat | None = None, section: int | None = None, voxels=False) -> PlanView:
    """Show a plan in meshcat and return the view (its ``url`` is the page to open)."""
    view = PlanView(plan, meshcat=meshcat)
    view.show(section=section, voxels=voxels)
    return view
