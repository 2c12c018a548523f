"""A local refinement of one closed-form branch of a couple (docs/method.md, "IK").

The grid of hand poses the closed form is solved at is coarse (every 15 deg about the
closing axis, the declared pinch point). Along one branch, the cost is a smooth sum of
squares of the hand's free parameters: the rotation psi about the closing axis, the point
(a, t) of the pad face the couple's line crosses, the 7-joint arms' free angle (the elbow's
swivel angle, or a given joint's within its limits),
and the tolerances the grasp program allows, the closing axis tilted within
``angle_bound_deg`` and the line off midway between the pads within ``position_bound``.
Damped Gauss-Newton steps minimise it, their Jacobian by forward differences, each step and
its differences one batch of the closed form. Every posture met is exact for its hand pose,
so the result needs only the verification's distance query. :class:`BranchRefinement`
drives it for the closed-form grasp IK: from a verified branch, with the psi search nearby
first, the second start, and the verification of the path back from the refined end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grasp_geometry import Branches, Grid


@dataclass(frozen=True)
class Start:
    """A branch to refine: its hand pose, kind and posture."""

    sign: int
    psi: float  # [rad]
    slide: np.ndarray  # (2,) (a, t) on the pad face [m]
    swivel: float | None  # [rad], 7-joint arms: the swivel or the given joint's angle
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
    """Refines branches of one :class:`~drake_grasp.grasp_branches.GraspBranches`. ``pull``
    [1/m^2]: a pad-face term added to the cost, ``pull * |(a, t) - pinch point|^2`` (0: none),
    that draws the line toward the declared pinch point."""

    def __init__(self, branches, *, tolerances: bool = True, pull: float = 0.0):
        self.B = branches
        self.pull = pull
        o = branches.gik.options
        face = branches.gik.pad_face
        self.iterations = o.refine_iterations
        self.rtol = 1e-3  # stop when an iteration gains less than this fraction of the cost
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
        """``(cost (M,), residuals (M, 2), with the pull's (M, 4), q (M, n))`` of the branch ``start.kind`` at
        parameter rows X; cost inf and residuals NaN where the branch misses the pose, leaves
        the joint limits or brings the hand within the margin of the table."""

        B = self.B
        srs = start.swivel is not None
        j = 4 if srs else 3
        M = len(X)
        grid = Grid(np.full(M, float(start.sign)), X[:, 0], X[:, 1:3])
        R, p = B.hand_poses(g, y, grid, X[:, j : j + 2], X[:, j + 2])
        T = np.zeros((M, 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, p, 1.0
        b = B.ik.solve(T, swivel=X[:, 3:4] if srs else None)
        B.gik.counts["poses"] += M
        B.gik.counts["solves"] += M
        q = b.q[:, start.kind]
        ok = b.valid[:, start.kind] & (B.table_gaps(R, p) >= self.margin)
        r = np.full((M, 4 if self.pull else 2), np.nan)
        if ok.any():
            r[ok, :2] = B.residuals(q[ok])
            if self.pull:
                r[ok, 2:] = np.sqrt(self.pull) * (X[ok, 1:3] - B.pinch)
        cost = np.where(np.isfinite(r).all(1), (r * r).sum(1), np.inf)
        return cost, r, q

    def refine(self, g, y, start: Start, clear=None) -> Refined:
        """Levenberg-Marquardt from the start. The closing axis's tilt is found on the
        bound's circle (the cost falls linearly with a small tilt, so its least is on the
        circle): its direction from the differences at no tilt, then its angle is a
        parameter like the others. A pad-face coordinate or the offset at its bound, with the
        step pushing out, is held there. Each iteration tries the step, its half and its
        quarter, with the differences about the full step in the same batch. ``clear(q)``
        (optional): whether a posture keeps the margins; a step is taken only to a clear
        one, so the result is the best clear posture met on a path of clear ones."""
        srs = start.swivel is not None
        j = 4 if srs else 3  # where the tilt starts in the evaluation's rows
        x0 = np.array([start.psi, *start.slide] + ([start.swivel] if srs else []) + [0.0, 0.0, 0.0], float)
        scale, h = self._layout(srs)
        work = [0, 0]
        lo = np.full(len(x0), -np.inf)
        hi = np.full(len(x0), np.inf)
        lo[1:3], hi[1:3] = self.lo, self.hi
        lo[j + 2], hi[j + 2] = -self.off, self.off
        if srs and self.B.given:  # a given joint's angle stays within its limits
            lo[3], hi[3] = self.B.ik.lower[self.B.given_joint], self.B.ik.upper[self.B.given_joint]

        def rows_of(Y):
            """Evaluation rows (psi, a, t, [swivel], tilt a, tilt b, off) of parameters Y
            (psi, a, t, [swivel], tilt angle, off): the tilt on its circle."""
            X = np.empty((len(Y), len(x0)))
            X[:, :j] = Y[:, :j]
            X[:, j] = self.tilt * np.cos(Y[:, j])
            X[:, j + 1] = self.tilt * np.sin(Y[:, j])
            X[:, j + 2] = Y[:, j + 1]
            return X

        def batch(X):
            X = self._project(X, srs)
            work[0] += 1
            work[1] += len(X)
            return (X, *self.evaluate(g, y, start, X))

        # The start and its differences at no tilt: the tilt's direction.
        X, f, r, q = batch(np.vstack([x0[None], x0 + np.diag(np.where(x0 + h > hi, -h, h))]))
        if not np.isfinite(f[0]):
            return Refined(start.psi, start.slide.copy(), start.swivel, np.zeros(2), 0.0, start.q.copy(),
                           float(start.cost), *work)  # fmt: skip
        best = (f[0], X[0], q[0])
        J0 = np.nan_to_num((r[1:] - r[0]) / np.where(x0 + h > hi, -h, h)[:, None])  # (params, 2) at no tilt
        grad = J0[j : j + 2] @ r[0]
        theta = float(np.arctan2(-grad[1], -grad[0])) if self.tilt > 0 else 0.0
        c, sn = np.cos(theta), np.sin(theta)
        # Parameters on the circle: psi, a, t, [swivel], tilt angle, off; their first
        # Jacobian and residuals from the differences at no tilt (the tilt is small).
        ylo, yhi = np.r_[lo[:j], -np.inf, lo[j + 2]], np.r_[hi[:j], np.inf, hi[j + 2]]
        ys = np.r_[scale[:j], 0.3, scale[j + 2]]
        yh = 1e-4 * ys
        y0 = np.r_[x0[:j], theta, 0.0]
        r_y0 = r[0] + self.tilt * (c * J0[j] + sn * J0[j + 1])
        J_y0 = np.vstack([J0[:j], self.tilt * (-sn * J0[j] + c * J0[j + 1]), J0[j + 2]])
        current = (float((r_y0 * r_y0).sum()), y0, None, r_y0, J_y0)  # (cost, y, q, residuals, Jacobian)
        path, lam, tried_y0 = [], 1e-3, False
        for _ in range(self.iterations):
            f0, yc, _, r0, J = current
            Js = np.where(np.isfinite(J), J, 0.0).T * ys  # (2, d) in scaled parameters
            delta = self._step(Js, r0, lam, yc, ylo, yhi, ys)
            trials = yc + np.array([1.0, 0.5, 0.25])[:, None] * delta
            if not tried_y0:  # the circle's own point, its cost so far only estimated
                trials = np.vstack([trials, y0])
            step = np.where(trials[0] + yh > yhi, -yh, yh)
            Y = np.clip(np.vstack([trials, trials[0] + np.diag(step)]), ylo, yhi)
            X, f, r, q = batch(rows_of(Y))
            n = len(trials)
            if not tried_y0:
                tried_y0 = True
                ok = np.isfinite(f[n - 1]) and (clear is None or clear(q[n - 1]))
                f0 = float(f[n - 1]) if ok else best[0]
                current = (f0, y0, q[n - 1], r[n - 1], J_y0)
                if ok and f0 < best[0]:
                    best = (f0, X[n - 1], q[n - 1])
                n -= 1
            k = self._pick(f[:n], q[:n], f0, clear)
            if k is None:
                lam *= 10.0
                if lam > 1e3 or not np.isfinite(f0):
                    break
                continue
            gain = f0 - f[k]
            if current[2] is not None:
                path.append((current[0], current[2]))
            # The full step's differences; a shorter step keeps the Jacobian it came from.
            J = (r[len(trials) :] - r[k]) / step[:, None] if k == 0 else J
            current = (float(f[k]), Y[k], q[k], r[k], J)
            if f[k] < best[0]:
                best = (f[k], X[k], q[k])
            lam = max(lam / 3.0, 1e-6)
            if gain < 1e-9 + self.rtol * f0:
                break
        f, x, q = best
        return Refined(float(x[0]), x[1:3].copy(), float(x[3]) if srs else None, x[j : j + 2].copy(),
                       float(x[j + 2]), np.asarray(q).copy(), float(f), *work, tuple(path[1:]))  # fmt: skip

    @staticmethod
    def _pick(f, q, f0, clear) -> int | None:
        """The cheapest trial below ``f0`` that is clear, or None."""
        for k in np.argsort(f, kind="stable"):
            if not f[k] < f0 - 1e-12 - 1e-9 * f0:
                return None
            if clear is None or clear(q[k]):
                return int(k)
        return None

    @staticmethod
    def _step(J, r, lam, y, lo, hi, scale) -> np.ndarray:
        """The damped Gauss-Newton step, parameters at a bound that it would push out held
        there, within a trust region of one scale per parameter (direction kept)."""
        d = J.shape[1]
        free = np.ones(d, bool)
        for _ in range(3):
            A = J[:, free].T @ J[:, free]
            g = J[:, free].T @ r
            step = np.zeros(d)
            step[free] = -np.linalg.solve(
                A + lam * (np.trace(A) / max(free.sum(), 1) + 1e-12) * np.eye(free.sum()), g
            )
            out = free & (((y <= lo + 1e-12) & (step < 0)) | ((y >= hi - 1e-12) & (step > 0)))
            if not out.any():
                break
            free &= ~out
        step = step / max(1.0, float(np.abs(step).max()))
        return step * scale


class BranchRefinement:
    """The refinement of :class:`~drake_grasp.grasp_branches.GraspBranches`' verified
    branches, driven from here (a mixin: it needs the branches' ``gik``, ``step``, ``cost``,
    ``branches``, ``_first_verified``, ``_shortfall``, ``_solution`` and the refiners
    ``_refiner`` and ``_pulled``, made on first use)."""

    def start(self, br: Branches, grid: Grid, i: int):
        """Branch i of a batch as the refinement's :class:`~drake_grasp.grasp_refine.Start`."""
        k = int(br.pose[i])
        sw = None if br.swivel is None else float(br.swivel[i])
        return Start(int(grid.sign[k]), float(grid.psi[k]), grid.slide[k].copy(), sw, int(br.kind[i]),
                     br.q[i].copy(), float(br.cost[i]))  # fmt: skip

    def refine(
        self, g, y, start, check, work: dict, *, local: bool = True, pulled: bool = False, first: bool = True
    ) -> tuple:
        """A verified branch refined locally (:mod:`~drake_grasp.grasp_refine`): ``(q,
        verification, cost)`` of its posture of least cost nearby when that passes the
        verification too, else of the branch itself. ``local``: first the least-cost clear
        branch of a 1 deg grid of the rotation within half a grid step of it (the cost's
        least often lies against a collision, where the steps cannot go). ``pulled``: a
        second start too, where a refinement with the pad-face pull toward the pinch point
        (the SNOPT program's ``slide_scale``) ends; the cost alone often stops against a
        collision with the line at the pad face's edge, the pull keeps it off that edge on
        the way. ``first=False``: the second start alone (the caller has the first's)."""
        if self._refiner is None:
            self._refiner = Refiner(self)
        if local:
            start, check = self._local(g, y, start, check, work)
        station = self.gik.station

        def clear(q):
            return self._shortfall(station.q_full(q))[0] <= 0.0

        best = None
        if first:
            r = self._run(self._refiner, g, y, start, clear, work)
            best = self._verified(g, y, [(r.cost, r.q), *reversed(r.path)], start.cost, work)
        best = best or (start.q.copy(), check, start.cost)
        if pulled:
            if self._pulled is None:
                self._pulled = Refiner(self, pull=1.0 / self.gik.options.slide_scale**2)
            p = self._run(self._pulled, g, y, start, clear, work)
            at = Start(
                start.sign, p.psi, p.slide.copy(), p.swivel, start.kind, p.q, float(self.cost(p.q[None])[0])
            )
            r2 = self._run(self._refiner, g, y, at, clear, work)
            best = (
                self._verified(g, y, [(r2.cost, r2.q), *reversed(r2.path), (at.cost, at.q)], best[2], work)
                or best
            )
        return best

    @staticmethod
    def _run(refiner, g, y, start, clear, work: dict):
        r = refiner.refine(g, y, start, clear=clear)
        work["batches"] += r.batches
        work["evaluations"] = work.get("evaluations", 0) + r.evaluations
        return r

    def _verified(self, g, y, postures, below: float, work: dict) -> tuple | None:
        """``(q, verification, cost)`` of the first of ``postures`` (``(cost, q)``, from the
        refined end back along its path) that costs less than ``below`` and passes the
        verification; None when one that costs ``below`` or more, or one clear of collisions
        that fails (the steps between do not help), comes first."""
        for cost, q in postures:
            if not cost < below:
                break
            work["fk"] += 1
            check = self.gik.verify(self.gik.station.q_full(q), g, y)
            if check.ok:
                return np.asarray(q).copy(), check, cost
            if check.clear:
                break
        return None

    def _local(self, g, y, start, check, work: dict) -> tuple:
        """The least-cost clear branch at the start's sign, pad-face point (and swivel),
        psi within half a grid step of it every 1 deg, if it is cheaper: ``(start, check)``."""
        half = int(np.floor(np.degrees(self.step) / 2))
        offsets = np.radians([k for k in range(-half, half + 1) if k])
        n = len(offsets)
        grid = Grid(np.full(n, float(start.sign)), start.psi + offsets, np.repeat(start.slide[None], n, 0))
        swivel = None if start.swivel is None else np.full((n, 1), start.swivel)
        br = self.branches(g, y, grid, swivel, clear_only=True)
        work["batches"] += 1
        i, check_i, _, _ = self._first_verified(g, y, br, None, work, ceiling=start.cost)
        return (start, check) if i is None else (self.start(br, grid, i), check_i)
