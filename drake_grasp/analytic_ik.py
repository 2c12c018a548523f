"""Closed-form inverse kinematics of serial arms whose joint axes allow it.

The arm is read from the Drake plant as a product of exponentials: the direction ``w_i`` and
a point ``r_i`` of every joint axis in the world at q = 0, and the pose ``M`` of the target
frame there (:class:`Chain`). Which closed form applies is decided from that geometry alone:

- ``SPHERICAL_WRIST`` (6 joints): the last three axes meet in a point (position and
  orientation decouple) and the first two meet, or the second and third are parallel.
- ``SPHERICAL_SHOULDER``: the same, read from the hand back to the base (the first three
  axes meet; a humanoid arm with a two-axis wrist).
- ``THREE_PARALLEL`` (6 joints): axes 2, 3 and 4 are parallel and the last two meet (the UR
  family), or the same read backwards.
- ``SRS`` (7 joints): a spherical shoulder and a spherical wrist; the elbow's swivel angle
  about the shoulder-wrist line is a free parameter, sampled by the caller.
- ``GIVEN_JOINT`` (7 joints): with the last joint's angle given (or the first's), the other
  six have one of the 6-joint forms above (the Franka Panda: its wrist is offset, but its
  first six joints are a spherical shoulder with two meeting axes at the wrist). The given
  angle is the free parameter, sampled by the caller as the swivel angle is.

Each form gives up to 8 branches per target pose (per value of the free angle). Branches come back
wrapped by whole turns into the joint limits (the representative nearest a reference
posture) with a flag saying whether they are exact and within limits. Angles are solved by
Paden-Kahan subproblems (:mod:`~drake_grasp.subproblems`), batched over many targets; the
forms and their detection are in :mod:`~drake_grasp.closed_forms`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import RevoluteJoint

from .closed_forms import GEOMETRY_TOL, ClosedForm, _t, detect
from .errors import ModelError
from .subproblems import Axis, rotation

__all__ = ["AnalyticIK", "Branches", "Chain", "ClosedForm", "wrap_into_limits"]


@dataclass(frozen=True)
class Chain:
    """Revolute joints as a product of exponentials: X(q) = e^(w_1 q_1) ... e^(w_n q_n) M."""

    w: np.ndarray  # (n, 3) unit axes in the world at q = 0
    r: np.ndarray  # (n, 3) a point of each axis [m]
    M: np.ndarray  # (4, 4) the target frame at q = 0

    @classmethod
    def from_station(cls, station, frame: str) -> Chain | None:
        """The chain from the base to ``frame`` along the robot's joints, or None when one of
        them is not revolute or the chain does not reproduce the plant's poses."""
        plant = station.plant
        context = plant.CreateDefaultContext()
        plant.SetPositions(context, np.zeros(plant.num_positions()))
        w, r = [], []
        for name in station.robot.joint_names:
            joint = plant.GetJointByName(name)
            if not isinstance(joint, RevoluteJoint):
                return None
            X_WF = joint.frame_on_parent().CalcPoseInWorld(context)
            w.append(X_WF.rotation().multiply(joint.revolute_axis()))
            r.append(X_WF.translation())
        target = station.frame(frame)
        chain = cls(np.array(w), np.array(r), target.CalcPoseInWorld(context).GetAsMatrix4())
        # The same poses as the plant's at a few postures, or the joints are not one chain in
        # this order (or move in ways the product of exponentials does not describe).
        rng = np.random.default_rng(0)
        for q in rng.uniform(-np.pi, np.pi, (4, chain.n)):
            full = np.zeros(plant.num_positions())
            full[station.q_index] = q
            plant.SetPositions(context, full)
            if np.abs(chain.fk(q) - target.CalcPoseInWorld(context).GetAsMatrix4()).max() > 1e-9:
                return None
        return chain

    @property
    def n(self) -> int:
        return len(self.w)

    def fk(self, q) -> np.ndarray:
        """Poses (..., 4, 4) of the target frame at postures q (..., n)."""
        q = np.asarray(q, float)
        T = np.broadcast_to(np.eye(4), (*q.shape[:-1], 4, 4)).copy()
        for i in range(self.n):
            R = rotation(Axis(self.w[i]), q[..., i])
            X = np.zeros_like(T)
            X[..., :3, :3] = R
            X[..., :3, 3] = self.r[i] - R @ self.r[i]
            X[..., 3, 3] = 1.0
            T = T @ X
        return T @ self.M

    def reversed(self) -> Chain:
        """The chain read from the target frame back to the base: X(q)^-1 = X'(q reversed)."""
        R, p = self.M[:3, :3], self.M[:3, 3]
        return Chain(-(self.w[::-1] @ R), (self.r[::-1] - p) @ R, np.linalg.inv(self.M))

    def meet(self, *idx) -> np.ndarray | None:
        """The point where the axes ``idx`` meet (consecutive ones not parallel), or None."""
        w, r = self.w[list(idx)], self.r[list(idx)]
        if any(np.linalg.norm(np.cross(w[i], w[i + 1])) < GEOMETRY_TOL for i in range(len(idx) - 1)):
            return None
        P = np.eye(3)[None] - w[:, :, None] * w[:, None, :]  # projectors normal to each axis
        x = np.linalg.lstsq(P.sum(0), np.einsum("nij,nj->i", P, r), rcond=None)[0]
        off = np.einsum("nij,nj->ni", P, x - r)
        return x if np.all(np.linalg.norm(off, axis=1) < GEOMETRY_TOL) else None

    def parallel(self, *idx) -> bool:
        w = self.w[list(idx)]
        return all(np.linalg.norm(np.cross(w[0], v)) < GEOMETRY_TOL for v in w[1:])


@dataclass(frozen=True)
class Branches:
    """Analytic solutions of a batch of N target poses: up to B branches each."""

    q: np.ndarray  # (N, B, n) joint angles in the chain's order, wrapped into the limits [rad]
    valid: np.ndarray  # (N, B) exact and within the joint limits
    # (B,) or (N, B) the free angle of each branch (7-joint arms: the swivel angle, or the
    # given joint's angle) [rad]
    swivel: np.ndarray | None = None
    exact: np.ndarray | None = None  # (N, B) exact, within the limits or not
    excess: np.ndarray | None = None  # (N, B) how far outside the limits [rad] (0 inside)


def wrap_into_limits(q, lower, upper, reference) -> tuple:
    """Each angle moved by whole turns into [lower, upper], to the turn nearest
    ``reference`` when that is inside; returns ``(q, inside)``, ``inside`` (...) false where
    some joint has no turn within its limits."""
    two_pi = 2.0 * np.pi
    q = q + two_pi * np.floor((reference - q) / two_pi + 0.5)
    q = np.where(q > upper, q - two_pi, q)
    q = np.where(q < lower, q + two_pi, q)
    eps = 1e-9
    inside = ((q >= lower - eps) & (q <= upper + eps)).all(-1)
    return np.minimum(np.maximum(q, lower), upper), inside


class AnalyticIK:
    """The closed form of a chain, when its geometry has one (``form`` is None otherwise).

    ``lower``/``upper`` are the joint limits in the chain's order [rad]; ``reference`` the
    posture whose turn each angle is wrapped to (default the middle of the limits).
    """

    def __init__(self, chain: Chain, lower, upper, *, reference=None):
        self.chain = chain
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        if reference is None:
            reference = 0.5 * (self.lower + self.upper)
        self.reference = np.asarray(reference, float)
        self.form, self.reverse, self._solver = detect(chain)
        if self._solver is not None:
            lo, hi = (self.lower[::-1], self.upper[::-1]) if self.reverse else (self.lower, self.upper)
            self._solver.limit(lo, hi)

    def solve(self, X_WT, *, swivel=None, reference=None) -> Branches:
        """All branches for target poses X_WT (N, 4, 4) or (4, 4) of the chain's frame.

        ``swivel``: the free angles [rad] to solve at (7-joint arms: the elbow's swivel
        angle, or the given joint's; default every 30 deg), (K,) for every target or (N, K)
        for each its own; each gives 8 branches.
        ``reference``: the posture whose turn each angle is
        wrapped to (default the one given at construction).
        """
        if self.form is None:
            raise ModelError(
                "the arm has no closed form (none of: " + ", ".join(f.value for f in ClosedForm) + ")"
            )
        X = np.asarray(X_WT, float).reshape(-1, 4, 4)
        R, p = X[:, :3, :3], X[:, :3, 3]
        sw = None
        if self.form.free:
            sw = np.radians(np.arange(-180.0, 180.0, 30.0)) if swivel is None else np.atleast_1d(swivel)
            sw = np.asarray(sw, float)
        if self.reverse:
            RT = _t(R)
            q, ok = self._solver.solve(RT, -(RT @ p[..., None])[..., 0], sw)
            q = q[..., ::-1]
        else:
            q, ok = self._solver.solve(R, p, sw)
        ref = self.reference if reference is None else np.asarray(reference, float)
        wrapped, inside = wrap_into_limits(q, self.lower, self.upper, ref)
        # How far each branch lies outside the limits, on the turn wrapping chose [rad].
        excess = np.nan_to_num(np.abs(q - wrapped), nan=np.inf)
        excess = np.where(np.isinf(excess), np.inf, np.minimum(excess, 2.0 * np.pi - excess)).max(-1)
        q = wrapped
        swivel_b = None if sw is None else np.repeat(sw, 8, axis=-1)
        exact = ok & np.isfinite(q).all(-1)
        return Branches(q, exact & inside, swivel_b, exact, np.where(inside, 0.0, excess))
