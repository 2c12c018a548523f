"""Paden-Kahan subproblems: the closed-form pieces of analytic inverse kinematics.

Rotation axes are fixed for an arm, so each subproblem is an object built once from what
does not change (its axes, and its fixed vectors) and called on batches of the rest: arrays
whose last axis has length 3, relative to a point of the rotation axis, broadcast against
each other. Angles [rad] come back with the batch shape; where there are two solutions they
are stacked on a last axis of length 2, with a flag (batch shape) saying whether they are
exact; inexact ones are the nearest angles, which a forward-kinematics check rejects.

The code is written for small batches: numpy's cost per call, not its arithmetic, is what a
single target pays, so it keeps to plain ufuncs and matrix products.
"""

from __future__ import annotations

import numpy as np

SIGNS = np.array([1.0, -1.0])
I3 = np.eye(3)
SLACK = 1e-9  # on the existence tests (rounding)


class Axis:
    """A unit rotation axis k with its cross-product matrices (k x p = p @ KT)."""

    __slots__ = ("K", "K2", "K2T", "KT", "k", "normal")

    def __init__(self, k):
        k = np.asarray(k, float)
        self.k = k / np.sqrt(k @ k)
        x, y, z = self.k
        self.K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        self.K2 = self.K @ self.K
        self.KT = self.K.T.copy()
        self.K2T = self.K2.T.copy()
        v = self.cross(np.array([1.0, 0.0, 0.0]))
        if v @ v < 0.25:
            v = self.cross(np.array([0.0, 1.0, 0.0]))
        self.normal = v / np.sqrt(v @ v)  # a unit vector normal to k

    def cross(self, p) -> np.ndarray:
        """k x p."""
        return p @ self.KT


def dot(a, b) -> np.ndarray:
    return (a * b).sum(-1)


def norm(a) -> np.ndarray:
    return np.sqrt((a * a).sum(-1))


def rotation(ax: Axis, theta) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of angles ``theta`` (...) about the axis."""
    theta = np.asarray(theta, float)[..., None, None]
    return I3 + np.sin(theta) * ax.K + (1.0 - np.cos(theta)) * ax.K2


def rotate(ax: Axis, theta, p) -> np.ndarray:
    """p rotated by theta about the axis (Rodrigues), batched."""
    theta = np.asarray(theta, float)[..., None]
    return p + np.sin(theta) * (p @ ax.KT) + (1.0 - np.cos(theta)) * (p @ ax.K2T)


def sp1(ax: Axis, p, q) -> np.ndarray:
    """Subproblem 1: theta with rotate(ax, theta, p) = q, both projected on the plane normal
    to the axis."""
    return np.arctan2(dot(p @ ax.KT, q), -dot(p @ ax.K2T, q))


class SP3:
    """Subproblem 3 for fixed p and q: theta with |rotate(ax, theta, p) - q| = d."""

    def __init__(self, ax: Axis, p, q):
        p, q = np.asarray(p, float), np.asarray(q, float)
        pp, qq = -(p @ ax.K2T), -(q @ ax.K2T)  # projections on the plane normal to k
        self.h2 = float((p - q) @ ax.k) ** 2
        self.s = float(pp @ pp + qq @ qq)
        self.two = 2.0 * float(np.sqrt((pp @ pp) * (qq @ qq))) + 1e-300
        self.theta0 = float(sp1(ax, p, q))

    def __call__(self, d) -> tuple:
        """Angles (..., 2) and exactness (...) for distances d (...)."""
        x = (self.s - d * d + self.h2) / self.two
        exact = np.abs(x) <= 1.0 + SLACK
        phi = np.arccos(np.minimum(np.maximum(x, -1.0), 1.0))
        return self.theta0 + phi[..., None] * SIGNS, exact


class SP4:
    """Subproblem 4 for a fixed direction h: theta with h . rotate(ax, theta, p) = d."""

    def __init__(self, h, ax: Axis):
        h = np.asarray(h, float)
        self.ax = ax
        self.hk = float(h @ ax.k)
        self.u = h - self.hk * ax.k  # h . rot p = (p.u) cos + (p.v) sin + (p.k)(h.k)
        self.v = -ax.cross(h)  # h x k

    def __call__(self, p, d) -> tuple:
        """Angles (..., 2) and exactness (...) for vectors p (..., 3) and values d (...)."""
        a = p @ self.u
        b = p @ self.v
        x = (d - self.hk * (p @ self.ax.k)) / (np.hypot(a, b) + 1e-300)
        exact = np.abs(x) <= 1.0 + SLACK
        phi = np.arccos(np.minimum(np.maximum(x, -1.0), 1.0))
        return np.arctan2(b, a)[..., None] + phi[..., None] * SIGNS, exact


class SP2:
    """Subproblem 2: (theta1, theta2) with rotate(a1, theta1, rotate(a2, theta2, p)) = q,
    for |p| = |q| and axes that are not parallel. The component of q along a1 fixes theta2
    (subproblem 4), then theta1 is subproblem 1."""

    def __init__(self, a1: Axis, a2: Axis):
        self.a1, self.a2 = a1, a2
        self.sp4 = SP4(a1.k, a2)

    def __call__(self, p, q) -> tuple:
        """``theta1, theta2`` (..., 2) and exactness (...)."""
        theta2, exact = self.sp4(p, q @ self.a1.k)
        theta1 = sp1(self.a1, rotate(self.a2, theta2, p[..., None, :]), q[..., None, :])
        return theta1, theta2, exact
