"""The hand alone at a couple, for the closed-form grasp IK: whether some rotation and
pad-face point of the hand sweep's grid leaves the hand free, found lazily (a mixin of
:class:`~drake_grasp.grasp_branches.GraspBranches`, whose hand poses it uses)."""

from __future__ import annotations

import numpy as np

from .grasp_geometry import Grid
from .hand import ApproachArc, SweepResult
from .hand_shape import perpendicular_basis


class HandFree:
    """``hand_free`` for :class:`~drake_grasp.grasp_branches.GraspBranches` (needs its
    ``gik``, ``slides``, ``psi``, ``step``, ``R_HL``, ``p_HL`` and ``hand_poses``)."""

    def hand_free(self, g, y) -> SweepResult:
        """Whether the hand alone is free at some rotation and pad-face point of the hand
        sweep's grid (the same samples as :meth:`HandSweep.sweep`), found lazily: the
        result's one arc is the first free rotation met; with none, ``blocked_by`` is the
        sweep's own.

        The table is checked for every pose at once (in numpy), the rest by a distance query
        per pose, the pinch point first at every rotation (the freest first). A query that
        finds the hand ``s`` inside the margin rules out, at that rotation, every pad-face
        point nearer than ``s`` to it: the hand only moves by that much between them."""
        hs, margin = self.gik.hand_sweep, self.gik.options.collision_margin
        g, y = np.asarray(g, float), np.asarray(y, float)
        basis = perpendicular_basis(y)
        slides = self.slides
        m = len(slides)
        apart = np.linalg.norm(slides[:, None] - slides[None], axis=-1)  # (m, m) [m]
        for sign in (1,) if hs.symmetric else (1, -1):
            R, p = self.hand_poses(g, y, Grid.product((sign,), self.psi, slides[:1]))
            R_WL, p_WL = R @ self.R_HL, p + R @ self.p_HL
            gaps = hs.table_gaps(R_WL, p_WL)[0]
            deficit = np.maximum(0.0, margin - gaps)
            for k in np.argsort(-gaps, kind="stable"):
                if deficit[k] == 0.0:
                    deficit[k] = self._hand_short(R_WL[k], p_WL[k])
                    if deficit[k] == 0.0:
                        return self._arc(sign, self.psi[k], slides[0], basis)
            # The other pad-face points, where moving the hand by as much could free it.
            retry = np.flatnonzero(deficit <= apart[0].max())
            if not len(retry) or m < 2:
                continue
            R, p = self.hand_poses(g, y, Grid.product((sign,), self.psi[retry], slides[1:]))
            R_WL, p_WL = R @ self.R_HL, p + R @ self.p_HL
            gaps = hs.table_gaps(R_WL, p_WL)[0].reshape(len(retry), m - 1)
            for row, k in enumerate(retry):
                known = [(0, deficit[k])]
                for j in np.flatnonzero(gaps[row] >= margin):
                    if any(apart[i, j + 1] < s for i, s in known):
                        continue
                    s = self._hand_short(R_WL[row * (m - 1) + j], p_WL[row * (m - 1) + j])
                    if s == 0.0:
                        return self._arc(sign, self.psi[k], slides[j + 1], basis)
                    known.append((j + 1, s))
        # Blocked: what is in the way, in the sweep's own words.
        return SweepResult((), hs.blockers(g, y, ()))

    def _hand_short(self, R_WL, p_WL) -> float:
        """How far the hand body at (R_WL, p_WL) misses the margin [m], the table aside."""
        hs, margin = self.gik.hand_sweep, self.gik.options.collision_margin
        self.gik.counts["hand_queries"] += 1
        close = hs._blocked(R_WL, p_WL)[1]
        return max(0.0, margin - min((dist for dist, _ in close), default=margin))

    def _arc(self, sign, psi, slide, basis) -> SweepResult:
        e1, e2 = basis
        arc = ApproachArc(int(sign), float(psi), self.step / 2, np.cos(psi) * e1 + np.sin(psi) * e2,
                          (float(slide[0]), float(slide[1])))  # fmt: skip
        return SweepResult((arc,), ())
