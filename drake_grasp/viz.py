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
    Meshcat,
    Rgba,
)
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud

from .paths import resolve_path
from .shape import load_mesh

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
        from .plan import robot_from_block
        from .scene import Obstacle, Table
        from .station import StationSetup, build_station

        self.plan = plan
        self.meshcat = meshcat or Meshcat()
        scene = plan.scene
        spec = robot_from_block(plan.robot, home_q=scene.get("home_q"))
        table = Table(
            **{k: tuple(v) for k, v in (scene.get("table") or {}).items() if k in ("size", "center_xy")}
        )
        obstacles = tuple(Obstacle.from_dict(ob) for ob in scene.get("obstacles", []))
        self.table = table
        self.obstacles = obstacles
        self.station = build_station(StationSetup(spec, table, None, obstacles), meshcat=self.meshcat)
        self.visualizer = self.station.visualizer
        self.plant = self.station.plant
        self.diagram = self.station.diagram
        self.context = self.station.context
        self.plant_context = self.station.plant_context
        self._index = [self.plant.GetJointByName(n).position_start() for n in plan.robot["joint_names"]]

    @property
    def url(self) -> str:
        return self.meshcat.web_url()

    # -- the scene --------------------------------------------------------------------------
    def _set(self, path, shape, X: RigidTransform, rgba: Rgba):
        self.meshcat.SetObject(path, shape, rgba)
        self.meshcat.SetTransform(path, X)

    def draw_scene(self) -> None:
        """Table, object (its mesh, as planned) and obstacles."""
        self._set(f"{ROOT}/table", Box(*self.table.size), self.table.X_WT_box(), TABLE_RGBA)
        obj = self.plan.object
        mesh = load_mesh(resolve_path(obj["path"]), scale=obj["scale"], body=obj.get("body"))
        self._mesh(f"{ROOT}/object", mesh, RigidTransform(np.array(obj["X_WO"])), OBJECT_RGBA)
        for ob in self.obstacles:
            path = f"{ROOT}/obstacles/{ob.name}"
            if ob.kind == "mesh":
                self._mesh(path, ob.mesh(), ob.X_WK, OBSTACLE_RGBA)
            else:
                self._set(path, ob.shape, ob.X_WK, OBSTACLE_RGBA)

    def _mesh(self, path, mesh, X: RigidTransform, rgba: Rgba) -> None:
        self.meshcat.SetTriangleMesh(path, mesh.vertices.T.astype(float), mesh.faces.T.astype(np.int32), rgba)
        self.meshcat.SetTransform(path, X)

    def draw_voxels(self, *, visible: bool = False) -> None:
        """The filled voxels as a point cloud (one point per voxel centre)."""
        shape, _ = self._analysis()
        X_WO = RigidTransform(np.array(self.plan.object["X_WO"]))
        centres = shape.voxels.centers_O()
        p_WV = (X_WO.rotation().matrix() @ centres.T) + X_WO.translation()[:, None]
        cloud = PointCloud(p_WV.shape[1], Fields(BaseField.kXYZs))
        cloud.mutable_xyzs()[:] = p_WV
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
        from .outputs import HTML_MARK, write_text

        html = self.meshcat.StaticHtml()
        head = html.find("<head>")
        html = html[: head + 6] + "\n  " + HTML_MARK + html[head + 6 :] if head >= 0 else HTML_MARK + html
        return write_text(path, html)

    # -- helpers ----------------------------------------------------------------------------
    def _analysis(self):
        if not hasattr(self, "_cached"):
            self._cached = self.plan.reanalyze()
        return self._cached


def show_plan(plan, *, meshcat: Meshcat | None = None, section: int | None = None, voxels=False) -> PlanView:
    """Show a plan in meshcat and return the view (its ``url`` is the page to open)."""
    view = PlanView(plan, meshcat=meshcat)
    view.show(section=section, voxels=voxels)
    return view
