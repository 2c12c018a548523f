"""The closed forms of :mod:`~drake_grasp.analytic_ik`: each solves the chain's joint angles
for a batch of target poses by Paden-Kahan subproblems (:mod:`~drake_grasp.subproblems`),
and :func:`detect` picks the first that a chain's joint axes allow (a :class:`Chain
<drake_grasp.analytic_ik.Chain>`: its axes ``w``, points ``r`` and target frame ``M`` at
q = 0). Frames and branch layouts are those of the module that uses them.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .analytic_ik import Chain
from .subproblems import SIGNS, SP2, SP3, SP4, Axis, dot, norm, rotate, rotation, sp1

GEOMETRY_TOL = 1e-6  # [m] and [rad]: axes this close meet or are parallel
# [rad] A branch whose first angles lie farther than this outside their joint limits is not
# completed (see _Form.limit); more than any slack a caller measures a branch's excess within
# (grasp_branches.LIMIT_SLACK).
PRUNE_SLACK = 0.5
DOWN_W = np.array([0.0, 0.0, -1.0])  # swivel 0: the elbow below the shoulder-wrist line


class ClosedForm(enum.Enum):
    SPHERICAL_WRIST = "spherical wrist"
    SPHERICAL_SHOULDER = "spherical shoulder"
    THREE_PARALLEL = "three parallel axes"
    SRS = "spherical shoulder and wrist, swivel angle free"
    GIVEN_JOINT = "one end joint's angle given, the other six a closed form"

    @property
    def free(self) -> bool:
        """Whether the form has a free angle the caller samples (7-joint arms)."""
        return self in (ClosedForm.SRS, ClosedForm.GIVEN_JOINT)


def _t(R):
    return np.swapaxes(R, -1, -2)


class _Euler:
    """Three rotations about axes a, b, c through one point (a, b and b, c not parallel):
    ``angles(R)`` gives (ta, tb, tc), each (..., 2), with rot(a) rot(b) rot(c) = R, and
    exactness (...). a . R c = a . rot(b) c fixes tb; then ta and tc are subproblem 1."""

    def __init__(self, a: Axis, b: Axis, c: Axis):
        self.a, self.b, self.c = a, b, c
        ka, kc = a.k, c.k
        self.ac = np.outer(ka, kc)
        kp, hk = kc @ b.k, ka @ b.k
        A = ka @ kc - kp * hk  # a . rot(b, t) c = A cos t + B sin t + kp hk
        B = ka @ b.cross(kc)
        self.offset, self.rho, self.phi = kp * hk, np.hypot(A, B), np.arctan2(B, A)
        self.bc, self.bbc = b.cross(kc), b.cross(b.cross(kc))
        self.ba, self.bba = b.cross(ka), b.cross(b.cross(ka))

    def solvable(self, R_a, R_c) -> np.ndarray:
        """Whether rot(a) rot(b) rot(c) = R has a solution, from R^T a and R c alone: R_a
        (..., 3) the first axis carried back, R_c the last carried forward (a . R c =
        R^T a . c)."""
        return np.abs((dot(R_a, R_c) - self.offset) / self.rho) <= 1.0 + 1e-9

    def angles(self, R) -> tuple:
        x = ((R * self.ac).sum((-1, -2)) - self.offset) / self.rho
        ok = np.abs(x) <= 1.0 + 1e-9
        tb = self.phi + np.arccos(np.minimum(np.maximum(x, -1.0), 1.0))[..., None] * SIGNS
        s, c1 = np.sin(tb)[..., None], (1.0 - np.cos(tb))[..., None]
        Rc = (R @ self.c.k)[..., None, :]
        ta = sp1(self.a, self.c.k + s * self.bc + c1 * self.bbc, Rc)
        tc = -sp1(self.c, self.a.k - s * self.ba + c1 * self.bba, (self.a.k @ R)[..., None, :])
        return ta, tb, tc, ok


class _Form:
    """One closed form on one chain: ``solve(R, p, swivel)`` for target rotations (N,3,3)
    and positions (N,3) returns q (N, B, n) and exactness (N, B)."""

    def __init__(self, chain: Chain):
        self.ax = [Axis(w) for w in chain.w]
        self.r = chain.r
        self.RMT = chain.M[:3, :3].T.copy()
        self.Minv = np.linalg.inv(chain.M)

    def in_target(self, p) -> np.ndarray:
        """A point p (world, q = 0) of the last link in the target frame's coordinates."""
        return self.Minv[:3, :3] @ p + self.Minv[:3, 3]

    def reaches(self, R, p) -> np.ndarray:
        """Whether a target (N,) may have a solution: False only where none can (a cheap
        test before the whole solve; default: every target)."""
        return np.ones(len(R), bool)

    def limit(self, lower, upper) -> None:
        """The joint limits in the form's own order [rad]: a form may leave a branch whose
        first angles lie more than ``PRUNE_SLACK`` outside them uncompleted (its later angles
        0, its exactness the whole solve's: it is outside the limits whatever they are)."""
        self.limits = (np.asarray(lower, float), np.asarray(upper, float))

    limits = None

    def within(self, q, joints: slice) -> np.ndarray:
        """Whether the angles q (..., m) of the form's ``joints`` have a turn within their
        limits widened by ``PRUNE_SLACK`` (all, without limits)."""
        if self.limits is None:
            return np.ones(q.shape[:-1], bool)
        lo, hi = (x[joints] - s for x, s in zip(self.limits, (PRUNE_SLACK, -PRUNE_SLACK), strict=True))
        width = hi - lo
        wide = width >= 2.0 * np.pi  # every turn (no limits: inf)
        with np.errstate(invalid="ignore"):
            d = np.mod(q - np.where(wide, 0.0, lo), 2.0 * np.pi)
            return (wide | (d <= np.where(wide, 0.0, width))).all(-1)


class _SphericalWrist(_Form):
    """6 joints, axes 3, 4, 5 meet at W0; axes 0 and 1 meet at P01 (or, if None, axes 1 and
    2 are parallel). 8 branches: 2 for the position's first angle, 2 for the next two, 2 for
    the wrist."""

    def __init__(self, chain, W0, P01):
        super().__init__(chain)
        a, r = self.ax, self.r
        self.W0, self.P01 = W0, P01
        self.w0_T = self.in_target(W0)
        self.wrist = _Euler(*a[3:6])
        if P01 is not None:
            self.sp3 = SP3(a[2], W0 - r[2], P01 - r[2])  # |e2 W0 - P01| = |W - P01|
            self.sp2 = SP2(a[0], a[1])
        else:
            self.d0 = float(a[1].k @ (W0 - r[0]))  # preserved by the parallel joints 1, 2
            self.sp4 = SP4(a[1].k, a[0])
            self.sp3 = SP3(a[2], W0 - r[2], r[1] - r[2])

    def reaches(self, R, p) -> np.ndarray:
        if self.P01 is None:
            return super().reaches(R, p)
        return self.sp3(norm(R @ self.w0_T + p - self.P01))[1]  # the elbow spans the wrist

    def solve(self, R, p, swivel=None):
        a, r, W0, P01 = self.ax, self.r, self.W0, self.P01
        N = len(R)
        W = R @ self.w0_T + p  # wrist centre of each target
        if P01 is not None:
            q2, ok2 = self.sp3(norm(W - P01))  # (N,2)
            W2 = (r[2] - P01) + rotate(a[2], q2, W0 - r[2])  # (N,2,3), from P01
            q0, q1, ok01 = self.sp2(W2, (W - P01)[:, None, :])  # (N,2,2)
            q2 = q2[..., None]
            ok = ok2[:, None, None] & ok01[..., None]
        else:
            t, ok0 = self.sp4(W - r[0], self.d0)  # t = -q0, (N,2)
            c = r[0] + rotate(a[0], t, (W - r[0])[:, None, :])  # (N,2,3): joint 0 undone
            q2, ok2 = self.sp3(norm(c - r[1]))  # (N,2,2)
            W2 = r[2] + rotate(a[2], q2, W0 - r[2])  # (N,2,2,3)
            q1 = sp1(a[1], W2 - r[1], c[:, :, None, :] - r[1])
            q0 = -t[..., None]
            ok = ok0[:, None, None] & ok2[..., None]
        q012 = np.stack(np.broadcast_arrays(q0, q1, q2), -1)  # (N,2,2,3)
        ok = np.broadcast_to(ok, (N, 2, 2))
        # The wrist of the branches whose first three angles are within the limits (or near).
        near = self.within(q012, slice(0, 3))
        n, i, j = np.nonzero(ok & near)
        Q = np.zeros((N, 2, 2, 2, 6))
        Q[..., :3] = q012[:, :, :, None, :]
        L = q012[n, i, j]
        R012 = rotation(a[0], L[:, 0]) @ rotation(a[1], L[:, 1]) @ rotation(a[2], L[:, 2])  # (L,3,3)
        R345 = _t(R012) @ (R @ self.RMT)[n]
        w3, w4, w5, oke = self.wrist.angles(R345)
        Q[n, i, j, :, 3], Q[n, i, j, :, 4], Q[n, i, j, :, 5] = w3, w4, w5
        okw = np.ones((N, 2, 2), bool)
        okw[n, i, j] = oke
        # The others' wrist angles stay 0; whether the wrist could take the rest exactly, from
        # the wrist's first axis carried through the first three (a branch outside the limits
        # that holds the target still counts as exact).
        n, i, j = np.nonzero(ok & ~near)
        if len(n):
            v = self.wrist.a.k
            for k in (2, 1, 0):
                v = rotate(a[k], q012[n, i, j, k], v)
            okw[n, i, j] = self.wrist.solvable(v, (R @ self.RMT @ self.wrist.c.k)[n])
        return Q.reshape(N, 8, 6), (ok & okw)[..., None].repeat(2, -1).reshape(N, 8)


class _ThreeParallel(_Form):
    """6 joints, axes 1, 2, 3 parallel and axes 4, 5 meeting at P45 (the UR family). 8
    branches: 2 for the first joint, 2 for the fifth, 2 for the elbow (the third)."""

    def __init__(self, chain, P45):
        super().__init__(chain)
        a, r = self.ax, self.r
        self.P45 = P45
        self.c_T = self.in_target(P45)
        self.d0 = float(a[1].k @ (P45 - r[0]))  # preserved by the parallel joints 1, 2, 3
        self.sp4_0 = SP4(a[1].k, a[0])
        self.sp4_4 = SP4(a[1].k, a[4])
        self.sp3 = SP3(a[2], r[3] - r[2], r[1] - r[2])

    def solve(self, R, p, swivel=None):
        a, r, P45 = self.ax, self.r, self.P45
        N = len(R)
        k1 = a[1].k
        c = R @ self.c_T + p  # where axes 4 and 5 meet, (N,3)
        t, ok0 = self.sp4_0(c - r[0], self.d0)  # t = -q0, (N,2)
        R0T = rotation(a[0], t)  # (N,2,3,3)
        A = R0T @ (R @ self.RMT)[:, None]  # R123 R4 R5
        q4, ok4 = self.sp4_4(a[5].k, A @ a[5].k @ k1)  # (N,2,2)
        R4 = rotation(a[4], q4)
        q5 = -sp1(a[5], k1 @ R4, (k1 @ A)[:, :, None, :])
        R123 = A[:, :, None] @ rotation(a[5], -q5) @ _t(R4)  # (N,2,2,3,3)
        c1 = r[0] + rotate(a[0], t, (c - r[0])[:, None, :])  # (N,2,3): joint 0 undone
        c2 = c1[:, :, None, :] - R123 @ (P45 - r[3])  # (N,2,2,3): where joints 1, 2 put r3
        q2, ok2 = self.sp3(norm(c2 - r[1]))  # (N,2,2,2)
        E2 = r[2] + rotate(a[2], q2, r[3] - r[2])
        q1 = sp1(a[1], E2 - r[1], c2[..., None, :] - r[1])
        R12 = rotation(a[1], q1) @ rotation(a[2], q2)
        v = a[3].normal
        q3 = sp1(a[3], v, (R123 @ v)[..., None, None, :] @ R12)[..., 0]
        Q = np.empty((N, 2, 2, 2, 6))
        Q[..., 0] = -t[:, :, None, None]
        Q[..., 1] = q1
        Q[..., 2] = q2
        Q[..., 3] = q3
        Q[..., 4] = q4[..., None]
        Q[..., 5] = q5[..., None]
        ok = ok0[:, None, None, None] & ok4[:, :, None, None] & ok2[..., None]
        return Q.reshape(N, 8, 6), np.broadcast_to(ok, (N, 2, 2, 2)).reshape(N, 8)


class _SRS(_Form):
    """7 joints, axes 0-2 meet at S, axes 4-6 at W0. The elbow E (the point of axis 3 nearest
    S) turns about the shoulder-wrist line by the swivel angle, 0 below it; per swivel angle
    8 branches: 2 for the elbow joint, 2 for the shoulder, 2 for the wrist."""

    def __init__(self, chain, S, W0):
        super().__init__(chain)
        a, r = self.ax, self.r
        self.S, self.W0 = S, W0
        self.w0_T = self.in_target(W0)
        self.shoulder = _Euler(*a[0:3])
        self.wrist = _Euler(*a[4:7])
        self.sp3 = SP3(a[3], W0 - r[3], S - r[3])  # |e3 W0 - S| = |W - S|
        self.E0 = r[3] + ((S - r[3]) @ a[3].k) * a[3].k

    def solve(self, R, p, swivel):
        ax, r, S, W0, E0 = self.ax, self.r, self.S, self.W0, self.E0
        N, K = len(R), swivel.shape[-1]
        W = R @ self.w0_T + p
        SW = W - S
        L = norm(SW)
        q3, ok3 = self.sp3(L)  # (N,2)
        W3 = r[3] + rotate(ax[3], q3, W0 - r[3])  # (N,2,3): the wrist, shoulder at zero
        n = SW / (L[:, None] + 1e-300)
        u = DOWN_W - (n @ DOWN_W)[:, None] * n
        lu = norm(u)
        flat = lu < 1e-9  # a vertical shoulder-wrist line: x for reference
        if flat.any():
            u[flat] = X_W - n[flat, :1] * n[flat]
            lu = norm(u)
        u /= lu[:, None]
        # The shoulder's rotation at swivel 0 maps W3 onto W and puts E0 in the half-plane of
        # n and u (the frame (n, u, n x u)); a swivel turns it about n.
        F1 = np.empty((N, 3, 3))
        F1[..., 0], F1[..., 1], F1[..., 2] = n, u, _cross(n, u)
        R_ref = F1[:, None] @ _t(_frame(W3 - S, E0 - S))  # (N,2,3,3)
        NR = _cross(n[:, None, :, None], R_ref, axis=-2)  # n x each column
        NNR = _cross(n[:, None, :, None], NR, axis=-2)
        sw = swivel[..., None, None, None]  # (K,) for every target or (N, K) each its own
        Rsh = R_ref[:, None] + np.sin(sw) * NR[:, None] + (1.0 - np.cos(sw)) * NNR[:, None]  # (N,K,2,3,3)
        Q = np.empty((N, K, 2, 2, 2, 7))
        s0, s1, s2, oks = self.shoulder.angles(Rsh)  # (N,K,2,2)
        Q[..., 0] = s0[..., None]
        Q[..., 1] = s1[..., None]
        Q[..., 2] = s2[..., None]
        Q[..., 3] = q3[:, None, :, None, None]
        R456 = _t(Rsh @ rotation(ax[3], q3)[:, None]) @ (R @ self.RMT)[:, None, None]
        w4, w5, w6, okw = self.wrist.angles(R456)  # (N,K,2,2)
        Q[..., 4] = w4[:, :, :, None]
        Q[..., 5] = w5[:, :, :, None]
        Q[..., 6] = w6[:, :, :, None]
        ok = ok3[:, None, None, None, None] & (oks & okw)[:, :, :, None, None]
        return Q.reshape(N, K * 8, 7), np.broadcast_to(ok, (N, K, 2, 2, 2)).reshape(N, K * 8)


class _GivenJoint:
    """7 joints, the last one's angle t given (the first one's when ``first``): the other
    six are a 6-joint form on the sub-chain, its target frame at the identity,
    X(q) M^-1 e^(-w_7 t) = e^(w_1 q_1) ... e^(w_6 q_6), or with ``first`` at M,
    e^(-w_1 t) X(q) = e^(w_2 q_2) ... e^(w_7 q_7) M. Per given angle the six's 8 branches."""

    def __init__(self, chain, first: bool, form: ClosedForm, reverse: bool, solver):
        self.chain, self.first = chain, first
        self.form, self.reverse, self.solver = form, reverse, solver
        j = 0 if first else chain.n - 1
        self.axis, self.r_j = Axis(chain.w[j]), chain.r[j]
        self.Minv = np.linalg.inv(chain.M)

    def limit(self, lower, upper) -> None:
        """The chain's joint limits: the six's go to their form, in its own order."""
        sub = slice(1, None) if self.first else slice(0, -1)
        lo, hi = np.asarray(lower, float)[sub], np.asarray(upper, float)[sub]
        self.solver.limit(*((lo[::-1], hi[::-1]) if self.reverse else (lo, hi)))

    @classmethod
    def detect(cls, chain) -> _GivenJoint | None:
        for first in (False, True):
            if first:
                sub = dataclasses.replace(chain, w=chain.w[1:], r=chain.r[1:])
            else:
                sub = dataclasses.replace(chain, w=chain.w[:-1], r=chain.r[:-1], M=np.eye(4))
            form, reverse, solver = detect(sub)
            if form is not None:
                return cls(chain, first, form, reverse, solver)
        return None

    def targets(self, R, p, t) -> tuple:
        """The six's target rotations and positions (N*K, 3, 3), (N*K, 3) at the given angles
        t (N, K) or (K,), in the six's own direction."""
        N = len(R)
        t = np.broadcast_to(np.asarray(t, float), (N, np.shape(t)[-1]))
        K = t.shape[-1]
        Rj = rotation(self.axis, -t)  # (N, K, 3, 3): the given joint undone
        pj = self.r_j - Rj @ self.r_j
        if self.first:  # e^(-w_1 t) X
            R6 = Rj @ R[:, None]
            p6 = (Rj @ p[:, None, :, None])[..., 0] + pj
        else:  # X M^-1 e^(-w_7 t)
            RM = R @ self.Minv[:3, :3]
            pM = (R @ self.Minv[:3, 3]) + p
            R6 = RM[:, None] @ Rj
            p6 = (RM[:, None] @ pj[..., None])[..., 0] + pM[:, None]
        R6, p6 = R6.reshape(N * K, 3, 3), p6.reshape(N * K, 3)
        if self.reverse:
            R6 = _t(R6)
            p6 = -(R6 @ p6[..., None])[..., 0]
        return R6, p6

    def reaches(self, R, p, t) -> np.ndarray:
        """Whether the six's elbow can span each target at each given angle (N, K): False
        only where no branch can exist (a cheap test before :meth:`solve`)."""
        N, K = len(R), np.shape(t)[-1]
        return self.solver.reaches(*self.targets(R, p, t)).reshape(N, K)

    def solve(self, R, p, t):
        N = len(R)
        t = np.broadcast_to(np.asarray(t, float), (N, np.shape(t)[-1]))
        K = t.shape[-1]
        R6, p6 = self.targets(R, p, t)
        # Only the targets the six's elbow can span are solved (about a third of a grasp's
        # rows are not).
        q6 = np.full((N * K, 8, 6), np.nan)
        ok = np.zeros((N * K, 8), bool)
        live = np.flatnonzero(self.solver.reaches(R6, p6))
        if len(live):
            q6[live], ok[live] = self.solver.solve(R6[live], p6[live], None)
        if self.reverse:
            q6 = q6[..., ::-1]
        Q = np.empty((N, K, 8, 7))
        tq = np.broadcast_to(t[:, :, None], (N, K, 8))
        if self.first:
            Q[..., 0], Q[..., 1:] = tq, q6.reshape(N, K, 8, 6)
        else:
            Q[..., :6], Q[..., 6] = q6.reshape(N, K, 8, 6), tq
        return Q.reshape(N, K * 8, 7), ok.reshape(N, K * 8)


X_W = np.array([1.0, 0.0, 0.0])


def _cross(a, b, axis=-1) -> np.ndarray:
    """a x b along ``axis`` (numpy's cross costs tens of microseconds on small arrays)."""
    a, b = np.broadcast_arrays(np.moveaxis(a, axis, -1), np.moveaxis(b, axis, -1))
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.moveaxis(out, -1, axis)


def _frame(x, y) -> np.ndarray:
    """Rotations whose columns are x and y orthonormalised, and their cross product."""
    e1 = x / norm(x)[..., None]
    e2 = y - dot(y, e1)[..., None] * e1
    e2 = e2 / (norm(e2)[..., None] + 1e-300)
    F = np.empty((*e2.shape, 3))
    F[..., 0] = e1
    F[..., 1] = e2
    F[..., 2] = _cross(e1, e2)
    return F


def detect(chain) -> tuple:
    """(form, reversed, solver) of the first closed form that the chain's axes allow."""
    if chain.n == 7:
        S, W0 = chain.meet(0, 1, 2), chain.meet(4, 5, 6)
        if S is not None and W0 is not None:
            r3, k3 = chain.r[3], chain.w[3]
            E0 = r3 + ((S - r3) @ k3) * k3
            if min(np.linalg.norm(E0 - S), np.linalg.norm(E0 - W0)) > GEOMETRY_TOL:
                return ClosedForm.SRS, False, _SRS(chain, S, W0)
        given = _GivenJoint.detect(chain)
        if given is not None:
            return ClosedForm.GIVEN_JOINT, False, given
    if chain.n != 6:
        return None, False, None
    for reverse, form in ((False, ClosedForm.SPHERICAL_WRIST), (True, ClosedForm.SPHERICAL_SHOULDER)):
        ch = chain.reversed() if reverse else chain
        W0 = ch.meet(3, 4, 5)
        if W0 is None:
            continue
        P01 = ch.meet(0, 1)
        if P01 is not None or (ch.parallel(1, 2) and not ch.parallel(0, 1)):
            return form, reverse, _SphericalWrist(ch, W0, P01)
    for reverse in (False, True):
        ch = chain.reversed() if reverse else chain
        P45 = ch.meet(4, 5)
        if P45 is not None and ch.parallel(1, 2, 3) and not ch.parallel(0, 1):
            return ClosedForm.THREE_PARALLEL, reverse, _ThreeParallel(ch, P45)
    return None, False, None
