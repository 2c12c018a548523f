"""What a caller gives the planner, checked: file paths, poses, vectors and postures, each
a clear :class:`~drake_grasp.errors.InvalidPoseError` (or ``MeshLoadError`` for a path) when
it is not what it must be; and the object's pose from a position and roll-pitch-yaw."""

from __future__ import annotations

import os

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from .errors import InvalidPoseError


def home_posture(home_q, spec) -> tuple:
    home = np.asarray(home_q, dtype=float)
    if home.shape != (len(spec.joint_names),) or not np.all(np.isfinite(home)):
        raise InvalidPoseError(
            f"home posture must be {len(spec.joint_names)} finite joint angles [rad], got {list(home_q)}"
        )
    return tuple(home)


def file_path(p):
    from pathlib import Path

    from .errors import MeshLoadError

    if not isinstance(p, str | os.PathLike):
        raise MeshLoadError(f"give a file path (str or os.PathLike), got {type(p).__name__}: {p!r}")
    return Path(p)


def finite_numbers(v, name: str) -> tuple:
    """A flat tuple of finite numbers, or InvalidPoseError naming them."""
    try:
        a = None if isinstance(v, str | bytes) else np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.ndim != 1 or not np.all(np.isfinite(a)):
        raise InvalidPoseError(f"{name} must be a list of finite numbers, got {v!r:.80}")
    return tuple(float(x) for x in a)


def vector3(v, name: str) -> tuple:
    try:
        if isinstance(v, str | bytes):
            raise TypeError
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InvalidPoseError(f"{name} must be 3 numbers, got {v!r}") from None
    if a.shape != (3,):
        raise InvalidPoseError(f"{name} must have 3 values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise InvalidPoseError(f"{name} has NaN or infinite values: {a.tolist()}")
    return tuple(float(x) for x in a)


# -- the object's pose ------------------------------------------------------------------------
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
    rpy = vector3(rpy_deg, "rpy")
    R = RotationMatrix(RollPitchYaw(np.radians(rpy)))
    if xyz is not None:
        return RigidTransform(R, np.asarray(vector3(xyz, "xyz")))
    v = shape_mesh.vertices @ R.matrix().T
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    return RigidTransform(R, [spot_xy[0] - centre[0], spot_xy[1] - centre[1], -lo[2]])
