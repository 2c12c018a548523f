"""A local refinement of one closed-form branch of a couple (docs/method.md, "IK").

The grid of hand poses the closed form is solved at is coarse (every 15 deg about the
closing axis, the declared pinch point). Along one branch, the cost is a smooth sum of
squares of the hand's free parameters: the rotation psi about the closing axis, the point
(a, t) of the pad face the couple's line crosses, the elbow's swivel angle (7-joint arms),
and the tolerances the grasp program allows, the closing axis tilted within
``angle_bound_deg`` and the line off midway between the pads within ``position_bound``.
Damped Gauss-Newton steps minimise it, their Jacobian by forward differences, each step and
its differences one batch of the closed form. Every posture met is exact for its hand pose,
so the result needs only the verification's distance query.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Start:
    """A branch to refine: its hand pose, kind and posture."""

    sign: int
    psi: float  # [rad]
    slide: np.ndarray  # (2,) (a, t) on the pad face [m]
    swivel: float | None  # [rad], 7-joint arms
    kind: int  # which of the closed form's 8 sign choices
    q: np.ndarray  # (n,) the robot's joint order [rad]
    cost: float


@dataclass(frozen=True)
class Refined:
    """The best point met: its parameters, posture and cost, and the work done."""

    psi: float
    slide: np.ndarray  # (2,) [m]
    swivel: float | None
    tilt: np.ndarray  # (2,) of the closing axis about e1, e2 [rad]
    off: float  # [m] of the line from midway between the pads
    q: np.ndarray
    cost: float
    batches: int  # closed-form calls
    evaluations: int  # hand poses solved
    path: tuple = ()  # the postures accepted on the way, (cost, q) from the start's side


class Refiner:
    """Refines branches of one :class:`~drake_grasp.grasp_branches.GraspBranches`."""

    def __init__(self, branches, *, tolerances: bool = True):
        self.B = branches
        o = branches.gik.options
        face = branches.gik.pad_face
        self.iterations = o.refine_iterations
        self.margin = o.collision_margin
        # The program's own bounds (the verification allows twice them).
        self.tilt = np.radians(o.angle_bound_deg) * 0.999 if tolerances else 0.0
        self.off = o.position_bound * 0.999 if tolerances else 0.0
        self.lo = np.array([face.approach[0], face.third[0]])
        self.hi = np.array([face.approach[1], face.third[1]])

    # -- parameters: psi, a, t, [swivel], tilt (2), off ---------------------------------------
    def _layout(self, srs: bool) -> tuple:
        """(scale, finite-difference step) per parameter; the steps' scale equalises them."""
        scale = (
            [0.15, 0.005, 0.005]
            + ([0.15] if srs else [])
            + [max(self.tilt, 1e-9)] * 2
            + [max(self.off, 1e-9)]
        )
        scale = np.array(scale)
        return scale, 1e-4 * scale

    def _project(self, X: np.ndarray, srs: bool) -> np.ndarray:
        """Rows onto the allowed set: the pad face, the tilt disk, the off-midway bound."""
        X = X.copy()
        X[:, 1:3] = np.clip(X[:, 1:3], self.lo, self.hi)
        j = 4 if srs else 3
        tilt = X[:, j : j + 2]
        n = np.sqrt((tilt * tilt).sum(1))
        over = n > self.tilt
        if over.any():
            tilt[over] *= (self.tilt / n[over])[:, None]
        X[:, j : j + 2] = tilt
        X[:, j + 2] = np.clip(X[:, j + 2], -self.off, self.off)
        return X

    def evaluate(self, g, y, start: Start, X: np.ndarray) -> tuple:
        """``(cost (M,), residuals (M, 4), q (M, n))`` of the branch ``start.kind`` at
        parameter rows X; cost inf and residuals NaN where the branch misses the pose, leaves
        the joint limits or brings the hand within the margin of the table."""
        from .grasp_branches import Grid

        B = self.B
        srs = start.swivel is not None
        j = 4 if srs else 3
        M = len(X)
        grid = Grid(np.full(M, float(start.sign)), X[:, 0], X[:, 1:3])
        R, p = B.hand_poses(g, y, grid, X[:, j : j + 2], X[:, j + 2])
        T = np.zeros((M, 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, p, 1.0
        b = B.ik.solve(T, swivel=X[:, 3:4] if srs else None)
        q = b.q[:, start.kind]
        ok = b.valid[:, start.kind] & (B.table_gaps(R, p) >= self.margin)
        r = np.full((M, 4), np.nan)
        if ok.any():
            r[ok] = B.residuals(q[ok], grid.slide[ok])
        cost = np.where(np.isfinite(r).all(1), (r * r).sum(1), np.inf)
        return cost, r, q

    def refine(self, g, y, start: Start) -> Refined:
        """Levenberg-Marquardt from the start: each iteration tries the step, its half and
        its quarter, with the differences about the full step in the same batch."""
        srs = start.swivel is not None
        x = np.array([start.psi, *start.slide] + ([start.swivel] if srs else []) + [0.0, 0.0, 0.0], float)
        scale, h = self._layout(srs)
        d = len(x)
        work = [0, 0]

        def batch(X):
            X = self._project(X, srs)
            work[0] += 1
            work[1] += len(X)
            return (X, *self.evaluate(g, y, start, X))

        def fd_rows(x0):
            """Forward differences, backward at an upper bound."""
            step = np.where(self._project((x0 + np.diag(h)), srs).diagonal() - x0 > 0.5 * h, h, -h)
            return x0 + np.diag(step), step

        rows, steps = fd_rows(x)
        X, f, r, q = batch(np.vstack([x[None], rows]))
        best = (f[0], X[0], q[0], r[0])
        if not np.isfinite(f[0]):
            best = (float(start.cost), x, np.asarray(start.q, float), None)
        path = []
        fd = (r[1:], steps) if best[3] is not None else None
        lam = 1e-3
        for _ in range(self.iterations):
            if fd is None or best[3] is None:
                break
            f0, x0, _, r0 = best
            J = (fd[0] - r0) / fd[1][:, None]  # (d, 4): row j the derivative along parameter j
            J = np.where(np.isfinite(J), J, 0.0).T * scale  # (4, d) in scaled parameters
            A = J.T @ J
            grad = J.T @ r0
            delta = -np.linalg.solve(A + lam * (np.trace(A) / d + 1e-12) * np.eye(d), grad)
            delta = delta / max(1.0, float(np.abs(delta).max())) * scale  # a trust region, direction kept
            trials = x0 + np.array([1.0, 0.5, 0.25])[:, None] * delta
            rows, steps = fd_rows(self._project(trials[:1], srs)[0])
            X, f, r, q = batch(np.vstack([trials, rows]))
            k = int(np.argmin(f[:3]))
            if not f[k] < f0 - 1e-12 - 1e-9 * f0:
                lam *= 10.0
                if lam > 1e3:
                    break
                continue
            gain = f0 - f[k]
            path.append((best[0], best[2]))
            best = (f[k], X[k], q[k], r[k])
            lam = max(lam / 3.0, 1e-6)
            if k == 0:
                fd = (r[3:], steps)
            else:
                rows, steps = fd_rows(X[k])
                _, _, r2, _ = batch(rows)
                fd = (r2, steps)
            if gain < 1e-9 + 1e-6 * f0:
                break
        f, x, q, _ = best
        j = 4 if srs else 3
        return Refined(float(x[0]), x[1:3].copy(), float(x[3]) if srs else None, x[j : j + 2].copy(),
                       float(x[j + 2]), np.asarray(q).copy(), float(f), *work, tuple(path[1:]))  # fmt: skip
