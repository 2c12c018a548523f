"""Matplotlib figures of a plan (PNG): the elbow elevation response (paper Fig. 6)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import OptionsError


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_elbow_response(plan, path: str | os.PathLike) -> Path:
    """Robot versus human elbow elevation over the reaching motion, as a PNG.

    The robot's curve is |phi| of each sample; the human's is the model's prediction for the
    wrist position of that sample. The pre-grasp and the grasp are marked.
    """
    m = plan.motion
    if m is None:
        raise OptionsError(
            "the plan has no reaching motion to plot"
            + (f" ({plan.motion_error})" if plan.motion_error else "")
        )
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.8), dpi=120)
    ax.plot(m.t, m.elbow_elevation_deg, color="tab:orange", lw=2, label="robot elbow elevation")
    ax.plot(
        m.t,
        m.human_elbow_elevation_deg,
        color="tab:blue",
        lw=2,
        ls="--",
        label="human (characteristic equation)",
    )
    t_pre = m.t[m.pregrasp_index]
    ax.axvline(t_pre, color="0.5", lw=1, ls=":")
    ax.annotate(
        "pre-grasp",
        (t_pre, ax.get_ylim()[1]),
        textcoords="offset points",
        xytext=(3, -12),
        fontsize=8,
        color="0.35",
    )
    ax.axvline(m.t[-1], color="0.5", lw=1, ls=":")
    ax.annotate(
        "grasp",
        (m.t[-1], ax.get_ylim()[1]),
        textcoords="offset points",
        xytext=(-30, -12),
        fontsize=8,
        color="0.35",
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("elbow elevation [deg]")
    b = plan.best
    ax.set_title(
        f"Elbow elevation response: {Path(plan.object['path'] or 'object').stem}, "
        f"candidate #{plan.best_index} (theta_6 {b.wrist_joint_angle_deg:.1f} deg)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.set_xlim(m.t[0], m.t[-1])
    finite = np.r_[m.elbow_elevation_deg, m.human_elbow_elevation_deg]
    finite = finite[np.isfinite(finite)]
    if finite.size:
        ax.set_ylim(min(0.0, finite.min() - 2), finite.max() + 5)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
