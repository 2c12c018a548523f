"""The geometry the closed-form grasp IK works on (docs/method.md, "IK"): the arm's centres
as products of exponentials, batched over postures; how far each collision geometry of the
arm can move per unit of each joint; grids of hand poses and the branches solved at them.

Frames: W world, H the hand frame, A the pad-face frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import RevoluteJoint

from .subproblems import Axis, rotation


def _turns(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of the rotation vectors w (N, 3) (Rodrigues)."""
    th = np.sqrt((w * w).sum(1))
    k = w / np.where(th > 0, th, 1.0)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K -= np.swapaxes(K, 1, 2)
    s, c = np.sin(th)[:, None, None], (1.0 - np.cos(th))[:, None, None]
    return np.eye(3) + s * K + c * (K @ K)


class ArmPoints:
    """Shoulder, elbow and wrist centres as products of exponentials of the joints that move
    them, batched over postures (joint angles in the robot's joint order)."""

    def __init__(self, station):
        plant, r = station.plant, station.robot
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, np.zeros(plant.num_positions()))
        self.axes, self.r = [], []
        for name in r.joint_names:
            joint = plant.GetJointByName(name)
            if not isinstance(joint, RevoluteJoint):
                raise ValueError(f"joint {name!r} is not revolute")
            X_WF = joint.frame_on_parent().CalcPoseInWorld(ctx)
            self.axes.append(Axis(X_WF.rotation().multiply(joint.revolute_axis())))
            self.r.append(X_WF.translation())
        self.frames, self.k, self.p0 = [], [], []
        for name in (r.shoulder_frame, r.elbow_frame, r.wrist_frame):
            frame = station.frame(name)
            body = frame.body().index()
            movers = [
                i
                for i, n in enumerate(r.joint_names)
                if body in plant.GetBodiesKinematicallyAffectedBy([plant.GetJointByName(n).index()])
            ]
            if movers != list(range(len(movers))):
                raise ValueError(f"frame {name!r} is not moved by a prefix of the joints")
            self.frames.append(frame)
            self.k.append(len(movers))
            self.p0.append(frame.CalcPoseInWorld(ctx).translation())
        self.k, self.p0 = np.array(self.k), np.array(self.p0)
        rng = np.random.default_rng(1)
        for q in rng.uniform(-np.pi, np.pi, (3, len(r.joint_names))):
            full = np.zeros(plant.num_positions())
            full[station.q_index] = q
            plant.SetPositions(ctx, full)
            for frame, p in zip(self.frames, self(q[None]), strict=True):
                if np.abs(frame.CalcPoseInWorld(ctx).translation() - p[0]).max() > 1e-9:
                    raise ValueError(f"frame {frame.name()!r} does not follow the joints' exponentials")

    def joints(self, q: np.ndarray) -> np.ndarray:
        """Where each joint's axis point lies (M, n, 3) at postures q (M, n)."""
        M, n = q.shape
        out = np.empty((M, n, 3))
        R = np.broadcast_to(np.eye(3), (M, 3, 3))
        t = np.zeros((M, 3))
        for i in range(n):
            out[:, i] = R @ self.r[i] + t
            Ri = rotation(self.axes[i], q[:, i])
            t = np.einsum("mij,mj->mi", R, self.r[i] - Ri @ self.r[i]) + t
            R = R @ Ri
        return out

    def __call__(self, q: np.ndarray) -> tuple:
        """``(p_WS, p_WE, p_WR)``, each (M, 3), at postures q (M, n): the three points
        carried back through the joints together, each joining at the last joint that
        moves it."""
        M = len(q)
        order = np.argsort(self.k)[::-1]  # the point moved by the most joints first
        top = self.k[order[0]]
        sin, cos1 = np.sin(q[:, :top]), 1.0 - np.cos(q[:, :top])
        p = np.empty((0, M, 3))
        joined = []
        for i in reversed(range(top)):
            new = [j for j in order if self.k[j] == i + 1]
            if new:
                p = np.concatenate([p, np.broadcast_to(self.p0[new], (M, len(new), 3)).transpose(1, 0, 2)])
                joined += new
            a, d = self.axes[i], p - self.r[i]
            p = self.r[i] + d + sin[:, i, None] * (d @ a.KT) + cos1[:, i, None] * (d @ a.K2T)
        out = {j: p[n] for n, j in enumerate(joined)}
        return tuple(out[j] if j in out else np.broadcast_to(self.p0[j], (M, 3)).copy() for j in range(3))


@dataclass(frozen=True)
class Branches:
    """The branches within the joint limits of a batch of hand poses, with their costs."""

    q: np.ndarray  # (M, n) joint angles, the robot's joint order [rad]
    cost: np.ndarray  # (M,) the SNOPT program's objective at q
    pose: np.ndarray  # (M,) index of the hand pose of each branch
    kind: np.ndarray  # (M,) which of the closed form's 8 sign choices (elbow up or down, ...)
    swivel: np.ndarray | None  # (M,) [rad], 7-joint arms
    exact: int  # branches that reach the pose (within the limits or not)
    R: np.ndarray  # (N, 3, 3) the hand poses, R_WH
    p: np.ndarray  # (N, 3) p_WH [m]
    near: np.ndarray  # hand poses with a branch within LIMIT_SLACK of the limits
    solved: int = -1  # hand poses solved (those clear of the table; -1: all of R)


@dataclass(frozen=True)
class Grid:
    """Hand poses: closing-axis sign, rotation psi [rad] and pad-face point (a, t) [m]."""

    sign: np.ndarray  # (N,)
    psi: np.ndarray  # (N,)
    slide: np.ndarray  # (N, 2)

    @classmethod
    def product(cls, signs, psi, slides) -> Grid:
        s, p, k = np.meshgrid(
            np.asarray(signs, float), np.asarray(psi, float), np.arange(len(slides)), indexing="ij"
        )
        return cls(s.ravel(), p.ravel(), np.asarray(slides, float)[k.ravel()])

    def __len__(self) -> int:
        return len(self.psi)


class LinkReach:
    """For each collision geometry of the arm, a bound (n,) on how far [m] any of its points
    moves per radian of each joint (0 for joints that do not move it, and for the scene):
    the distance of its farthest point from the joint's axis point along the chain, which no
    posture changes. Two postures q, q' of a serial arm move a geometry by at most
    ``w . |q' - q|``, so a pair of geometries closer than the margin by ``s`` at q stays
    closer than the margin at every q' with ``(w_A + w_B) . |q' - q| < s``.

    ``ok`` is False when the joints are not one chain that moves each body by a prefix of
    them (then nothing is bounded)."""

    def __init__(self, station, points: ArmPoints):
        from pydrake.geometry import Role

        from .hand_shape import hull_points

        plant, r = station.plant, station.robot
        inspector = station.scene_graph.model_inspector()
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, np.zeros(plant.num_positions()))
        n = len(r.joint_names)
        joints = [plant.GetJointByName(name).index() for name in r.joint_names]
        moved = [set(plant.GetBodiesKinematicallyAffectedBy([j])) for j in joints]
        link = np.array([np.linalg.norm(points.r[j + 1] - points.r[j]) for j in range(n - 1)] + [0.0])
        self.weights = {}
        self.zero = np.zeros(n)
        self.ok = True
        for gid in inspector.GetAllGeometryIds(Role.kProximity):  # what the distance queries see
            frame = inspector.GetFrameId(gid)
            if frame == inspector.world_frame_id():
                continue
            body = plant.GetBodyFromFrameId(frame)
            movers = [i for i in range(n) if body.index() in moved[i]]
            if not movers:
                continue
            k = len(movers)
            if movers != list(range(k)):
                self.ok = False
                return
            X_WG = body.EvalPoseInWorld(ctx).multiply(inspector.GetPoseInFrame(gid))
            try:
                p = X_WG.multiply(hull_points(inspector.GetShape(gid)).T).T
            except RuntimeError:  # a mesh Drake cannot take the hull of: no bound
                self.ok = False
                return
            # Hull points of a primitive lie on it; a cylinder's ring misses its rim by
            # r (1 - cos(pi / 16)) at most: a millimetre's slack covers it.
            far = float(np.max(np.linalg.norm(p - points.r[k - 1], axis=1))) + 0.001
            w = np.zeros(n)
            for i in range(k):
                w[i] = far + link[i : k - 1].sum()
            self.weights[gid] = w

    def pair(self, id_A, id_B) -> np.ndarray | None:
        if not self.ok:
            return None
        return self.weights.get(id_A, self.zero) + self.weights.get(id_B, self.zero)


def _kept(n: int, last: bool) -> list:
    """Slices of ``n`` kept items to test against: the last alone (``last``), or all, 64 at a
    time (memory: a block of postures times 64)."""
    if last:
        return [slice(n - 1, n)] if n else []
    return [slice(a, a + 64) for a in range(0, n, 64)]


class DeepPostures:
    """Postures found closer than the margin, with the depth and the :class:`LinkReach`
    weights of their closest pair: a posture nearer to one of them (in those weights) than
    its depth is closer too, and needs no distance query."""

    def __init__(self, on: bool):
        self.on = on
        self.q, self.w, self.s = [], [], []

    def add(self, q, weights, short) -> bool:
        """Keep a posture found ``short`` [m] closer than the margin; whether it was kept."""
        if not (self.on and weights is not None):
            return False
        self.q.append(np.asarray(q, float))
        self.w.append(weights)
        self.s.append(short)
        return True

    def rules_out(self, Q: np.ndarray, *, last: bool = False) -> np.ndarray:
        """Whether each of the postures ``Q`` (M, n) is ruled out (M,): by any kept posture,
        or (``last``) by the one kept last."""
        out = np.zeros(len(Q), bool)
        for k in _kept(len(self.s), last):
            D, W, S = (np.array(x[k]) for x in (self.q, self.w, self.s))
            out |= ((np.abs(Q[:, None, :] - D[None]) * W[None]).sum(-1) < S).any(-1)
        return out


class BlockedHands:
    """Hand poses found closer to the scene than the margin, each with its depth: a hand
    pose none of whose points is farther from one of them than its depth is closer too,
    whatever the arm does, and needs no distance query. Between poses (R, p) and (R', p')
    of the hand frame, a point ``radius`` from its origin moves at most
    ``2 sin(theta / 2) radius + |p' - p|`` (theta: the angle of R^T R')."""

    def __init__(self, radius: float, on: bool = True):
        self.radius, self.on = float(radius), on
        self.R, self.p, self.s = [], [], []

    def add(self, R, p, short) -> bool:
        """Keep a hand pose found ``short`` [m] closer than the margin; whether it was kept."""
        if not self.on:
            return False
        self.R.append(np.asarray(R, float))
        self.p.append(np.asarray(p, float))
        self.s.append(short)
        return True

    def rules_out(self, R: np.ndarray, p: np.ndarray, *, last: bool = False) -> np.ndarray:
        """Whether each of the hand poses (R (M, 3, 3), p (M, 3)) is ruled out (M,): by any
        kept pose, or (``last``) by the one kept last."""
        out = np.zeros(len(p), bool)
        for k in _kept(len(self.s), last):
            Rk, pk, sk = (np.array(x[k]) for x in (self.R, self.p, self.s))
            trace = np.einsum("mij,kij->mk", R, Rk)  # tr(R^T R_k)
            turn = np.sqrt(np.clip(3.0 - trace, 0.0, None))  # 2 sin(theta / 2)
            move = np.linalg.norm(p[:, None, :] - pk[None], axis=-1)
            out |= (turn * self.radius + move < sk).any(-1)
        return out
