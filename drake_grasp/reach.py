"""What the arm can do at the chosen grasp: the elbow elevations of the collision-free
postures that hold it (docs/method.md, "Choice").

The couple fixes the grasp centre g and the closing axis (either sign) and leaves the hand's
rotation psi about that axis free. The hand is turned about the axis through g from the
chosen posture's own pose (psi = 0 and its sign give the chosen hand pose back) in steps, for
both signs, and every closed-form posture of the arm for each hand pose
(:meth:`~drake_grasp.pose_ik.PoseIK.branches`: elbow and shoulder sides, wrist flips, and a
7-joint arm's swivel or given joint's angle on a grid) within the joint limits is kept when it clears the
scene by the margin. An arm without a closed form gets one numeric posture per hand pose.
The contact line is held where it crosses the chosen posture's pads; the IK may also slide it
over the pad face, which this sweep does not.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from .elbow import elbow_elevation
from .errors import DegenerateArmError
from .pose_ik import PoseIK


@dataclass(frozen=True)
class ElevationRange:
    """The unsigned elbow elevations [deg] the arm reaches at a grasp, collision-free, and the
    least elevation difference (human less robot, the paper's eq. 2) among those postures."""

    lo_deg: float  # least unsigned elevation (the paper's theta_elbow)
    hi_deg: float
    signed_lo_deg: float  # least signed elevation (negative: the elbow out, away from the body)
    signed_hi_deg: float
    best_difference_deg: float  # the difference of least magnitude, signed
    chosen_deg: float  # the chosen posture's elevation
    chosen_difference_deg: float
    postures: int  # collision-free postures found (the chosen one included)
    hand_poses: int  # hand rotations tried, both signs
    method: str  # "closed form" or "numeric"
    psi_step_deg: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ElevationRange:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})


def elevation_range(
    station,
    human_elevation,
    candidate,
    *,
    margin: float,
    psi_step_deg: float = 10.0,
    swivel_step_deg: float = 10.0,
    pose_ik: PoseIK | None = None,
) -> ElevationRange:
    """The elevations reachable at the candidate's grasp (see the module docstring).

    ``human_elevation`` maps a wrist position in W to the human model's signed elevation
    [rad]; ``margin`` [m] is the clearance a posture must keep (the IK's verification margin).
    """
    st = station
    r = st.robot
    ik = pose_ik or PoseIK(st, r.hand_frame)
    q_c = st.q_full(candidate.q)
    st.set_q(q_c)
    hand = st.frame(r.hand_frame)
    X_WH_c = hand.CalcPoseInWorld(st.plant_context)
    g = np.asarray(candidate.grasp_center, float)
    y = np.asarray(candidate.closing_axis, float)
    y = y / np.linalg.norm(y)
    c_H = np.asarray(r.approach_axis_H, float)
    c_H = c_H / np.linalg.norm(c_H)
    p_HP = np.asarray(r.p_HP, float)
    # The other sign: the hand turned half a turn about its approach axis through the pinch point.
    R_flip = RotationMatrix(AngleAxis(np.pi, c_H))
    flip = RigidTransform(R_flip, p_HP - R_flip.multiply(p_HP))
    swivel = np.radians(np.arange(-180.0, 180.0, swivel_step_deg))
    found = [_numbers(st, human_elevation, q_c)]
    poses = 0
    for X_WH0 in (X_WH_c, X_WH_c.multiply(flip)):
        for psi in np.radians(np.arange(0.0, 360.0, psi_step_deg)):
            R = RotationMatrix(AngleAxis(psi, y)).multiply(X_WH0.rotation())
            p_HQ0 = X_WH0.inverse().multiply(g)
            X_WH = RigidTransform(R, g - R.multiply(p_HQ0))
            poses += 1
            if ik.form is not None:
                postures = ik.branches(X_WH, swivel=swivel if len(st.q_index) == 7 else None)
            else:
                sol = ik.solve(X_WH, index=poses)
                postures = [sol.q] if sol.ok else []
            for q in postures:
                if st.min_distance(q, max_distance=margin + 0.001)[0] >= margin:
                    found.append(_numbers(st, human_elevation, q))
    found = [f for f in found if f is not None]
    el = np.array([f[0] for f in found])
    signed = np.array([f[2] for f in found])
    diff = np.array([f[1] for f in found])
    best = int(np.argmin(np.abs(diff)))
    chosen = found[0]
    return ElevationRange(
        lo_deg=float(el.min()),
        hi_deg=float(el.max()),
        signed_lo_deg=float(signed.min()),
        signed_hi_deg=float(signed.max()),
        best_difference_deg=float(diff[best]),
        chosen_deg=float(chosen[0]),
        chosen_difference_deg=float(chosen[1]),
        postures=len(found),
        hand_poses=poses,
        method="closed form" if ik.form is not None else "numeric",
        psi_step_deg=float(psi_step_deg),
    )


def _numbers(st, human_elevation, q_full):
    """(unsigned elevation, human less robot unsigned, signed elevation) [deg] at q, or None
    where undefined."""
    p_S, p_E, p_R = st.arm_points(q_full)
    try:
        e = elbow_elevation(p_S, p_E, p_R)
        gamma = abs(float(np.degrees(human_elevation(p_R))))
    except DegenerateArmError:
        return None
    return e.unsigned_deg, gamma - e.unsigned_deg, e.signed_deg
