"""Regenerate the shipped models: the arm and hand URDFs and the example object meshes.

Run from the repository root with the project's environment:

    .venv/bin/python models/generate_models.py

The outputs are committed; this script documents how they were made and keeps the
numbers (link lengths, hand opening, object sizes) in one readable place.

Conventions (see README, "Models"):
- World W: origin on the table top, x forward (away from the robot), y to the robot's left,
  z up. The arm's base is welded to W at the identity.
- Right shoulder centre S at (0, 0, 0.40) m: 40 cm above the table, like a seated person.
- Zero posture: the arm hangs straight down, palm facing medially (+y), fingers down.
- The table's near edge is at x = 0.05 m, in front of the shoulder, as for a seated person.
- Object frame O: the mesh's own origin, at the centre of its base, z up.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent

# Arm dimensions [m].
SHOULDER_HEIGHT = 0.40
UPPER_ARM = 0.30
FOREARM = 0.28
# Pinch hand, as depths along the fingers from the wrist centre [m].
PALM_T = (0.020, 0.080)
FINGER_T = (0.080, 0.145)
OPENING = 0.080  # gap between the pad faces [m]
PAD_THICKNESS = 0.008
FINGER_WIDTH = 0.020
FINGER_THICKNESS = 0.012
PINCH_T = 0.135  # midway between the pads, 55 mm from the palm and 10 mm from the fingertips
# In the hand link of an arm (origin at the wrist centre), the fingers run along -z.
PINCH_Z = -PINCH_T


def _origin(xyz=(0, 0, 0), rpy=(0, 0, 0)):
    return '<origin xyz="{} {} {}" rpy="{} {} {}"/>'.format(*xyz, *rpy)


def _inertial(mass, com, ixx, iyy, izz):
    return (
        f'<inertial>{_origin(com)}<mass value="{mass}"/>'
        f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'
        "</inertial>"
    )


def _cylinder_inertial(mass, radius, length, com):
    ixx = mass * (3 * radius**2 + length**2) / 12
    return _inertial(mass, com, ixx, ixx, mass * radius**2 / 2)


def _box_inertial(mass, size, com):
    x, y, z = size
    return _inertial(
        mass, com, mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12
    )


def _geom(kind, shape, xyz, name, material=None):
    mat = f'<material name="{material}"/>' if material and kind == "visual" else ""
    return f'<{kind} name="{name}">{_origin(xyz)}<geometry>{shape}</geometry>{mat}</{kind}>'


def _box(size):
    return '<box size="{} {} {}"/>'.format(*size)


def _cyl(radius, length):
    return f'<cylinder radius="{radius}" length="{length}"/>'


def _both(shape, xyz, name, material):
    return _geom("visual", shape, xyz, name + "_visual", material) + _geom(
        "collision", shape, xyz, name, material
    )


def _link(name, body=""):
    return f'  <link name="{name}">{body}</link>\n'


def _joint(name, parent, child, xyz, axis, lower, upper, *, effort=40.0, velocity=2.0):
    return (
        f'  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'{_origin(xyz)}<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
        f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="{velocity}"/></joint>\n'
    )


def _hand_geometry(mass: float = 0.5, *, sign: float = -1.0, depth0: float = 0.0, wrist: bool = True) -> str:
    """Palm, fingers and pads of the fixed pinch hand, in a link whose z axis runs along the
    fingers times ``sign``, with the closing axis along y; a point at depth t along the
    fingers (from the wrist centre) sits at z = sign * (t - depth0).

    Each pad covers the whole inner face of its finger, from the palm to the fingertip, so
    that the object may touch the finger anywhere on that face (a small part on the table is
    held near the tips).
    """

    def z(t):
        return sign * (t - depth0)

    palm_size = (0.025, 0.11, PALM_T[1] - PALM_T[0])
    palm_z = z(sum(PALM_T) / 2)
    hand = _box_inertial(mass, palm_size, (0, 0, palm_z))
    if wrist:
        hand += _geom("visual", '<sphere radius="0.03"/>', (0, 0, z(0.0)), "wrist_visual", "hand")
    hand += _both(_box(palm_size), (0, 0, palm_z), "palm", "hand")
    length = FINGER_T[1] - FINGER_T[0]
    finger_z = z(sum(FINGER_T) / 2)
    for tag, s in (("a", 1.0), ("b", -1.0)):
        y_pad = s * (OPENING / 2 + PAD_THICKNESS / 2)
        y_finger = s * (OPENING / 2 + PAD_THICKNESS + FINGER_THICKNESS / 2)
        finger = (FINGER_WIDTH, FINGER_THICKNESS, length)
        pad = (FINGER_WIDTH, PAD_THICKNESS, length)
        hand += _both(_box(finger), (0, y_finger, finger_z), f"finger_{tag}", "hand")
        hand += _both(_box(pad), (0, y_pad, finger_z), f"pad_{tag}", "pad")
    return hand


def _hand_frames(link: str) -> str:
    """hand_frame (z along the fingers, y closing) and pinch_frame on the hand link."""
    pi = math.pi
    return (
        f'  <frame name="wrist_center" link="{link}" xyz="0 0 0" rpy="0 0 0"/>\n'
        f'  <frame name="hand_frame" link="{link}" xyz="0 0 0" rpy="0 {pi} 0"/>\n'
        f'  <frame name="pinch_frame" link="{link}" xyz="0 0 {PINCH_Z}" rpy="0 {pi} 0"/>\n'
    )


XMLNS = 'xmlns:drake="http://drake.mit.edu"'  # so that any XML parser reads the drake: tags
MATERIALS = (
    '  <material name="torso"><color rgba="0.55 0.57 0.62 1"/></material>\n'
    '  <material name="arm"><color rgba="0.90 0.62 0.25 1"/></material>\n'
    '  <material name="hand"><color rgba="0.25 0.28 0.32 1"/></material>\n'
    '  <material name="pad"><color rgba="0.15 0.55 0.85 1"/></material>\n'
)


def humanoid_arm_urdf(side: str = "right", *, seven: bool = False) -> str:
    """The anthropomorphic 6-DOF arm (paper Fig. 1) with a fixed two-finger pinch hand.

    Joints (positive direction, right arm): shoulder flexion (forward), abduction (outward),
    humeral rotation (internal), elbow flexion, forearm pronation, wrist flexion (theta_6).
    ``seven`` adds wrist deviation after the flexion: a 3-1-3 arm whose elbow can swing with
    the hand pose fixed. The left arm is the mirror image through the x-z plane.
    """
    m = 1.0 if side == "right" else -1.0  # mirror y for the left arm
    dummy = _inertial(0.1, (0, 0, 0), 1e-4, 1e-4, 1e-4)
    ua_len, fa_len = UPPER_ARM - 0.08, FOREARM - 0.06
    name = f"humanoid{'7' if seven else ''}_arm_{side}"
    parts = ['<?xml version="1.0"?>\n', f'<robot name="{name}" {XMLNS}>\n', MATERIALS]
    torso_size = (0.20, 0.28, 0.45)
    torso_xyz = (-0.03, m * 0.20, 0.325)
    # The stand is a column from the floor (75 cm below the table top) to the torso, just
    # behind the table's near edge (x = 0.05 m), so the arm can hang down at the side.
    stand_size = (0.14, 0.14, 0.85)
    stand_xyz = (-0.03, m * 0.20, -0.325)
    parts.append(
        _link(
            "torso",
            _box_inertial(20.0, torso_size, torso_xyz)
            + _both(_box(torso_size), torso_xyz, "torso", "torso")
            + _both(_box(stand_size), stand_xyz, "stand", "torso")
            + _geom("visual", '<sphere radius="0.05"/>', (0, 0, SHOULDER_HEIGHT), "shoulder_visual", "arm"),
        )
    )
    parts.append(
        '  <joint name="base_weld" type="fixed"><parent link="world"/><child link="torso"/></joint>\n'
    )
    parts.append(_link("shoulder_link1", dummy))
    parts.append(_link("shoulder_link2", dummy))
    parts.append(
        _link(
            "upper_arm",
            _cylinder_inertial(2.0, 0.045, UPPER_ARM, (0, 0, -UPPER_ARM / 2))
            + _both(_cyl(0.045, ua_len), (0, 0, -0.04 - ua_len / 2), "upper_arm", "arm"),
        )
    )
    parts.append(
        _link(
            "forearm",
            _cylinder_inertial(1.5, 0.035, FOREARM, (0, 0, -FOREARM / 2))
            + _geom("visual", '<sphere radius="0.042"/>', (0, 0, 0), "elbow_visual", "arm")
            + _both(_cyl(0.035, fa_len), (0, 0, -0.03 - fa_len / 2), "forearm", "arm"),
        )
    )
    parts.append(_link("wrist_link", dummy))
    if seven:
        parts.append(_link("wrist_link2", dummy))
    parts.append(_link("hand", _hand_geometry()))

    # Joint axes at the zero posture (arm down). Mirroring through x-z flips the sign of
    # axes that lie in that plane (x and z components) for revolute joints.
    def ax(v):
        return v if side == "right" else (-v[0], v[1], -v[2])

    parts.append(
        _joint(
            "shoulder_flexion", "torso", "shoulder_link1", (0, 0, SHOULDER_HEIGHT), ax((0, -1, 0)), -0.8, 3.0
        )
    )
    parts.append(
        _joint("shoulder_abduction", "shoulder_link1", "shoulder_link2", (0, 0, 0), ax((-1, 0, 0)), -0.6, 2.6)
    )
    parts.append(
        _joint("shoulder_rotation", "shoulder_link2", "upper_arm", (0, 0, 0), ax((0, 0, 1)), -1.3, 1.4)
    )
    parts.append(
        _joint(
            "elbow_flexion",
            "upper_arm",
            "forearm",
            (0, 0, -UPPER_ARM),
            ax((0, -1, 0)),
            0.0873,
            2.5,
            velocity=2.5,
        )
    )
    parts.append(
        _joint("forearm_rotation", "forearm", "wrist_link", (0, 0, -FOREARM), ax((0, 0, 1)), -1.4, 1.4)
    )
    flex_child = "wrist_link2" if seven else "hand"
    parts.append(
        _joint("wrist_flexion", "wrist_link", flex_child, (0, 0, 0), ax((0, -1, 0)), -1.2, 1.2, velocity=3.0)
    )
    if seven:
        parts.append(
            _joint(
                "wrist_deviation", "wrist_link2", "hand", (0, 0, 0), ax((1, 0, 0)), -0.5, 0.35, velocity=3.0
            )
        )

    # Named frames. The torso frame has x to the robot's right, y forward, z up for either
    # arm (the human model mirrors a left arm itself). The hand frame H: z_H along the
    # fingers (approach), y_H the closing axis, origin at the wrist centre; it is the hand
    # link rotated by pi about y.
    parts.append(
        f'  <frame name="torso_frame" link="torso" xyz="0 0 {SHOULDER_HEIGHT}" rpy="0 0 {-math.pi / 2}"/>\n'
    )
    parts.append('  <frame name="shoulder_center" link="shoulder_link2" xyz="0 0 0" rpy="0 0 0"/>\n')
    parts.append('  <frame name="elbow_center" link="forearm" xyz="0 0 0" rpy="0 0 0"/>\n')
    parts.append(_hand_frames("hand"))
    # Neighbouring arm segments overlap near the elbow and wrist at the joint limits.
    parts.append(
        '  <drake:collision_filter_group name="elbow"><drake:member link="upper_arm"/>'
        '<drake:member link="forearm"/><drake:ignored_collision_filter_group name="elbow"/>'
        "</drake:collision_filter_group>\n"
    )
    wrist_links = ["forearm", "wrist_link", *(["wrist_link2"] if seven else []), "hand"]
    members = "".join(f'<drake:member link="{n}"/>' for n in wrist_links)
    parts.append(
        f'  <drake:collision_filter_group name="wrist">{members}'
        '<drake:ignored_collision_filter_group name="wrist"/></drake:collision_filter_group>\n'
    )
    parts.append("</robot>\n")
    return "".join(parts)


# UR5e standard Denavit-Hartenberg parameters (Universal Robots' published values) [m, rad].
UR5E_DH = {
    "d": (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996),
    "a": (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0),
    "alpha": (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0),
}
UR5E_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
UR5E_RADII = (0.075, 0.06, 0.045, 0.045, 0.045, 0.04)  # collision tube radius of each link
UR5E_MASSES = (3.7, 8.4, 2.3, 1.2, 1.2, 0.25)


def _segment_cylinder(p: np.ndarray, radius: float, name: str) -> str:
    """A cylinder from the link origin to p (in the link frame), visual and collision."""
    length = float(np.linalg.norm(p))
    z = np.array([0.0, 0.0, 1.0])
    axis = p / length
    v = np.cross(z, axis)
    if np.linalg.norm(v) < 1e-9:
        rpy = (0.0, 0.0, 0.0) if axis[2] > 0 else (math.pi, 0.0, 0.0)
    elif abs(abs(axis[0]) - 1.0) < 1e-9:  # along x: a quarter turn about y
        rpy = (0.0, math.copysign(math.pi / 2, axis[0]), 0.0)
    else:
        from scipy.spatial.transform import Rotation

        angle = math.acos(float(np.clip(z @ axis, -1, 1)))
        rpy = tuple(Rotation.from_rotvec(v / np.linalg.norm(v) * angle).as_euler("xyz"))
    mid = tuple(float(c) for c in p / 2)
    origin = _origin(mid, rpy)
    shape = _cyl(radius, length)
    return (
        f'<visual name="{name}_visual">{origin}<geometry>{shape}</geometry><material name="arm"/></visual>'
        f'<collision name="{name}">{origin}<geometry>{shape}</geometry></collision>'
    )


def ur5e_urdf() -> str:
    """A UR5e-like 6-DOF arm built from the published DH parameters, with the pinch hand as a
    parallel gripper on the flange, on a pedestal whose top is the table's plane (z = 0).

    Link J_i is the DH frame i-1 turned by joint i about its z; the next joint sits at
    Tz(d_i) Tx(a_i) Rx(alpha_i) in it. Collision tubes follow the link offsets, and joint
    housings are cylinders along each axis.
    """
    d, a, alpha = UR5E_DH["d"], UR5E_DH["a"], UR5E_DH["alpha"]
    parts = ['<?xml version="1.0"?>\n', f'<robot name="ur5e_pinch" {XMLNS}>\n', MATERIALS]
    pedestal = (0.16, 0.16, 0.75)
    parts.append(
        _link(
            "base",
            _box_inertial(20.0, pedestal, (0, 0, -pedestal[2] / 2))
            + _both(_box(pedestal), (0, 0, -pedestal[2] / 2), "pedestal", "torso")
            + _both(_cyl(0.075, 0.06), (0, 0, 0.03), "base_housing", "arm"),
        )
    )
    # The pedestal stands just behind the table's near edge (x = 0.05 m).
    parts.append(
        '  <joint name="base_weld" type="fixed"><parent link="world"/><child link="base"/>'
        '<origin xyz="-0.10 0 0" rpy="0 0 0"/></joint>\n'
    )
    limits = [(-2 * math.pi, 2 * math.pi)] * 6
    limits[2] = (-math.pi, math.pi)  # the elbow cannot pass through itself
    parent = "base"
    for i in range(6):
        child = f"link{i + 1}"
        p_next = np.array([a[i], 0.0, d[i]])
        geom = _cylinder_inertial(
            UR5E_MASSES[i], UR5E_RADII[i], max(np.linalg.norm(p_next), 0.05), tuple(p_next / 2)
        )
        if i > 0:
            geom += _both(_cyl(UR5E_RADII[i] + 0.005, 0.11), (0, 0, 0), f"{child}_housing", "arm")
        if np.linalg.norm(p_next) > 0.06:
            geom += _segment_cylinder(p_next, UR5E_RADII[i], f"{child}_tube")
        parts.append(_link(child, geom))
        if i == 0:
            origin = ((0, 0, 0), (0, 0, 0))
        else:
            origin = ((a[i - 1], 0.0, d[i - 1]), (alpha[i - 1], 0.0, 0.0))
        parts.append(
            f'  <joint name="{UR5E_JOINTS[i]}" type="revolute">'
            f'<parent link="{parent}"/><child link="{child}"/>{_origin(*origin)}<axis xyz="0 0 1"/>'
            f'<limit lower="{limits[i][0]:.6f}" upper="{limits[i][1]:.6f}" effort="150" velocity="3.14"/>'
            "</joint>\n"
        )
        parent = child
    # Flange (tool0) = DH frame 6; the hand link has the fingers along -z, so it is the
    # flange turned by pi about x (fingers along +z of the flange, away from the wrist).
    parts.append(_link("hand", _hand_geometry(0.8)))
    parts.append(
        f'  <joint name="flange_hand" type="fixed"><parent link="link6"/><child link="hand"/>'
        f"{_origin((a[5], 0.0, d[5] + 0.03), (math.pi, 0.0, 0.0))}</joint>\n"
    )
    # The hand link's origin is 3 cm out from the flange (a coupling), so the wrist centre
    # frame of the pinch hand sits there; the arm's own wrist centre is wrist_1's origin.
    parts.append(_hand_frames("hand").replace('name="wrist_center"', 'name="hand_root"'))
    parts.append('  <frame name="shoulder_center" link="link2" xyz="0 0 0" rpy="0 0 0"/>\n')
    parts.append('  <frame name="elbow_center" link="link3" xyz="0 0 0" rpy="0 0 0"/>\n')
    parts.append('  <frame name="wrist_center" link="link4" xyz="0 0 0" rpy="0 0 0"/>\n')
    parts.append(f'  <frame name="body_frame" link="base" xyz="0 0 {d[0]}" rpy="0 0 {-math.pi / 2}"/>\n')
    wrist = "".join(f'<drake:member link="{n}"/>' for n in ("link4", "link5", "link6", "hand"))
    parts.append(
        f'  <drake:collision_filter_group name="wrist">{wrist}'
        '<drake:ignored_collision_filter_group name="wrist"/></drake:collision_filter_group>\n'
    )
    parts.append("</robot>\n")
    return "".join(parts)


def pinch_hand_urdf() -> str:
    """The pinch hand on its own, to mount on any arm (a robot file's ``gripper`` key).

    One link, ``pinch_hand``, whose origin is the centre of the mounting face (the back of
    the palm) with z along the fingers and y the closing axis: the same palm, fingers and
    pads as the arms' hands, whose wrist centre lies 20 mm behind the mounting face. The
    pinch point is 115 mm out from the mounting face.
    """
    parts = ['<?xml version="1.0"?>\n', f'<robot name="pinch_hand" {XMLNS}>\n', MATERIALS]
    parts.append(_link("pinch_hand", _hand_geometry(0.5, sign=1.0, depth0=PALM_T[0], wrist=False)))
    parts.append(
        f'  <frame name="pinch_frame" link="pinch_hand" xyz="0 0 {PINCH_T - PALM_T[0]:.3f}" rpy="0 0 0"/>\n'
    )
    parts.append("</robot>\n")
    return "".join(parts)


# Parallel gripper, along z from its mounting face [m].
GRIPPER_HOUSING = (0.040, 0.070)  # radius, length of the body
GRIPPER_PALM_Z = (0.070, 0.090)
GRIPPER_FINGER_Z = (0.090, 0.150)
GRIPPER_PAD_Z = (0.125, 0.150)  # pads at the fingertips only
GRIPPER_OPENING = 0.085


def parallel_gripper_urdf() -> str:
    """A parallel gripper with pads at the fingertips (its fingers held open at 85 mm).

    One link, ``parallel_gripper``, origin at the centre of the mounting face, z along the
    fingers, y the closing axis. Its robot files name only the pads: the pinch point and the
    closing axis are derived from them (midway between the pad faces, 137.5 mm out).
    """
    radius, length = GRIPPER_HOUSING
    palm = (0.030, 0.130, GRIPPER_PALM_Z[1] - GRIPPER_PALM_Z[0])
    finger_len = GRIPPER_FINGER_Z[1] - GRIPPER_FINGER_Z[0]
    pad_len = GRIPPER_PAD_Z[1] - GRIPPER_PAD_Z[0]
    pad_t, finger_t, width = 0.006, 0.010, 0.022
    body = _cylinder_inertial(0.9, radius, length, (0, 0, length / 2))
    body += _both(_cyl(radius, length), (0, 0, length / 2), "housing", "hand")
    body += _both(_box(palm), (0, 0, sum(GRIPPER_PALM_Z) / 2), "palm", "hand")
    for side, s in (("left", 1.0), ("right", -1.0)):
        y_pad = s * (GRIPPER_OPENING / 2 + pad_t / 2)
        y_finger = s * (GRIPPER_OPENING / 2 + pad_t + finger_t / 2)
        body += _both(
            _box((width, finger_t, finger_len)),
            (0, y_finger, sum(GRIPPER_FINGER_Z) / 2),
            f"{side}_finger",
            "hand",
        )
        body += _both(_box((width, pad_t, pad_len)), (0, y_pad, sum(GRIPPER_PAD_Z) / 2), f"{side}_pad", "pad")
    tcp = sum(GRIPPER_PAD_Z) / 2
    return "".join(
        [
            '<?xml version="1.0"?>\n',
            f'<robot name="parallel_gripper" {XMLNS}>\n',
            MATERIALS,
            _link("parallel_gripper", body),
            f'  <frame name="gripper_tcp" link="parallel_gripper" xyz="0 0 {tcp}" rpy="0 0 0"/>\n',
            "</robot>\n",
        ]
    )


def _save(mesh: trimesh.Trimesh, name: str) -> None:
    if not mesh.is_watertight:
        raise RuntimeError(f"{name} is not watertight")
    path = HERE / "objects" / name
    mesh.export(path, file_type="obj", include_normals=False, include_color=False, include_texture=False)
    print(
        f"wrote {path.relative_to(HERE.parent)}: {len(mesh.faces)} faces, extents {np.round(mesh.extents, 4)}"
    )


def objects() -> None:
    """Example objects, each frame at the centre of its base, z up, sized for the 80 mm hand."""
    # Bottle: 64 mm body, 17 cm tall with shoulder and neck (a surface of revolution).
    profile = np.array(
        [[0, 0], [0.032, 0], [0.032, 0.110], [0.028, 0.125], [0.016, 0.140], [0.013, 0.150],
         [0.013, 0.170], [0, 0.170]]
    )  # fmt: skip
    bottle = trimesh.creation.revolve(profile, sections=64)
    _save(bottle, "bottle.obj")
    box = trimesh.creation.box((0.05, 0.04, 0.10))
    box.apply_translation((0, 0, 0.05))
    _save(box, "box.obj")
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    ball.apply_translation((0, 0, 0.03))
    _save(ball, "ball.obj")
    # Mug: 66 mm cylinder with a handle (non-convex: the handle leaves a hole).
    body = trimesh.creation.cylinder(radius=0.033, height=0.09, sections=64)
    body.apply_translation((0, 0, 0.045))
    handle = trimesh.creation.annulus(r_min=0.018, r_max=0.026, height=0.012, sections=48)
    handle.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
    handle.apply_translation((0.038, 0, 0.045))
    _save(trimesh.boolean.union([body, handle], engine="manifold"), "mug.obj")


def main() -> None:
    outputs = {
        "humanoid_arm/humanoid_arm_right.urdf": humanoid_arm_urdf("right"),
        "humanoid_arm/humanoid_arm_left.urdf": humanoid_arm_urdf("left"),
        "humanoid_arm/humanoid7_arm_right.urdf": humanoid_arm_urdf("right", seven=True),
        "ur5e/ur5e_pinch.urdf": ur5e_urdf(),
        "hands/pinch_hand.urdf": pinch_hand_urdf(),
        "hands/parallel_gripper.urdf": parallel_gripper_urdf(),
    }
    for rel, text in outputs.items():
        path = HERE / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path.relative_to(HERE.parent)}")
    objects()


if __name__ == "__main__":
    main()
