"""Matplotlib figures of a plan (PNG): the elbow elevation response (paper Fig. 6), the
candidates' theta_6 against the elevation difference, and the contacts section by section."""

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
    return _save(fig, plt, path)


def plot_candidates(plan, path: str | os.PathLike) -> Path:
    """Left: every feasible candidate as a point of theta_6 against the elevation difference
    (the paper's two criteria), the Pareto set and the chosen one marked. Right: each ranking
    criterion's term of the score, ``weight (value / scale)^2``, for every feasible candidate,
    the chosen one marked."""
    feas = plan.feasible
    if not feas:
        raise OptionsError("the plan has no feasible candidate to plot")
    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11.0, 4.5), dpi=120, gridspec_kw={"width_ratios": [3, 2]})
    w = np.array([c.wrist_joint_angle_deg for c in feas])
    d = np.array([c.elevation_difference_deg for c in feas])
    s = np.array([c.score for c in feas])
    sc = ax.scatter(w, d, c=s, cmap="viridis_r", s=28, edgecolor="k", linewidth=0.3, label="feasible")
    fig.colorbar(sc, ax=ax, label="score")
    front = sorted((c for c in feas if c.pareto), key=lambda c: abs(c.wrist_joint_angle_deg))
    if front:
        ax.plot(
            [c.wrist_joint_angle_deg for c in front],
            [c.elevation_difference_deg for c in front],
            "o",
            mfc="none",
            ms=11,
            color="tab:red",
            label="Pareto set",
        )
    b = plan.best
    ax.plot(b.wrist_joint_angle_deg, b.elevation_difference_deg, "*", ms=18, color="tab:blue", mec="k",
            label="chosen")  # fmt: skip
    ax.axhline(0, color="0.6", lw=0.8)
    ax.axvline(0, color="0.6", lw=0.8)
    ax.set_xlabel("wrist joint angle theta_6 [deg]")
    ax.set_ylabel("elevation difference, human - robot [deg]")
    ax.set_title(f"{len(feas)} feasible of {len(plan.candidates)} candidates", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    rng = np.random.default_rng(0)
    for k, crit in enumerate(plan.criteria):
        terms = np.array([crit["weight"] * (c.criteria[crit["name"]] / crit["scale"]) ** 2 for c in feas])
        x = k + rng.uniform(-0.15, 0.15, len(terms))
        bx.plot(x, terms, "o", ms=4, color="0.55", alpha=0.7)
        chosen = crit["weight"] * (b.criteria[crit["name"]] / crit["scale"]) ** 2
        bx.plot(k, chosen, "*", ms=14, color="tab:blue", mec="k")
    bx.set_xticks(range(len(plan.criteria)))
    bx.set_xticklabels([f"{c['name']}\n(/{c['scale']:g} {c['unit']})" for c in plan.criteria], fontsize=7)
    bx.set_ylabel("term of the score")
    bx.set_yscale("symlog", linthresh=0.01)
    bx.set_ylim(bottom=0.0)
    bx.set_title("The score, criterion by criterion (chosen starred)", fontsize=10)
    bx.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return _save(fig, plt, path)


def plot_sections(plan, path: str | os.PathLike) -> Path:
    """Per-section map of the contacts: distance from the COM for every (section, ray), with
    perpendicular rays and the rays of fitting couples marked."""
    from .couples import perpendicular_rays

    _, contacts = plan.reanalyze()
    o = plan.options
    perp, _ = perpendicular_rays(contacts, eps_deg=o["perpendicular_tol_deg"])
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.2), dpi=120)
    alpha = np.degrees(contacts.alpha_rad)
    beta = np.degrees(contacts.beta_rad)
    dist = contacts.distances * 1000.0
    im = ax.imshow(
        dist,
        aspect="auto",
        origin="lower",
        cmap="Greys",
        extent=(beta[0], beta[-1] + (beta[1] - beta[0]), alpha[0], alpha[-1] + (alpha[1] - alpha[0])),
    )
    fig.colorbar(im, ax=ax, label="contact distance from the COM [mm]")
    db, da = beta[1] - beta[0], (alpha[1] - alpha[0]) if len(alpha) > 1 else 180.0
    si, ri = np.nonzero(perp)
    ax.plot(beta[ri] + db / 2, alpha[si] + da / 2, "s", ms=3, color="tab:green", label="perpendicular")
    n = contacts.rays_per_section
    for feasible, color, label in (
        (False, "tab:red", "rejected couple"),
        (True, "tab:blue", "feasible couple"),
    ):
        group = [c for c in plan.candidates if c.feasible == feasible]
        if group:
            rays = np.array([[c.ray, c.ray + n // 2] for c in group]).ravel()
            secs = np.repeat([c.section for c in group], 2)
            ax.plot(
                beta[rays] + db / 2, alpha[secs] + da / 2, "o", mfc="none", ms=6, color=color, label=label
            )
    ax.set_xlabel("ray angle beta [deg]")
    ax.set_ylabel("section angle alpha [deg]")
    ax.set_title("Contacts by section: perpendicular rays and couples", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return _save(fig, plt, path)


def figures(plan) -> dict:
    """The figures the plan supports: file name -> plotting function."""
    made = {"sections.png": plot_sections}
    if plan.feasible:
        made["candidates.png"] = plot_candidates
    if plan.motion is not None:
        made["elbow_response.png"] = plot_elbow_response
    return made


def plot_all(plan, out_dir: str | os.PathLike) -> list:
    """Every figure that the plan supports, as PNGs in ``out_dir``; returns their paths."""
    out = Path(out_dir)
    return [plot(plan, out / name) for name, plot in figures(plan).items()]


def _save(fig, plt, path) -> Path:
    """Write the figure as a PNG marked as ours (its Software text), atomically."""
    from .outputs import GENERATOR, atomic_write

    meta = {"Software": GENERATOR}
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", metadata=meta))
    finally:
        plt.close(fig)


HEIGHTS_B = (-0.30, -0.15, 0.0)  # [m] wrist heights below and at the shoulder, human size


def plot_human_models(models, path: str | os.PathLike, *, side: str = "right", heights=HEIGHTS_B) -> Path:
    """The models' predicted elbow elevation over the workspace in front of the shoulder, as a
    PNG: one row per model (a registered name or a fitted file), one column per wrist height,
    each a map over the lateral and forward position (B, human size, 0.60 m arm) coloured by the
    signed elevation, with the region the model extrapolates hatched."""
    from .errors import DegenerateArmError
    from .humans import human_model

    models = list(models)
    if not models:
        raise OptionsError("name at least one human model to plot")
    built = [human_model(m, side=side) for m in models]
    plt = _pyplot()
    x = np.linspace(-0.35, 0.35, 43) * (1.0 if side == "right" else -1.0)
    y = np.linspace(0.05, 0.60, 34)
    fig, axes = plt.subplots(
        len(models), len(heights), figsize=(3.3 * len(heights) + 1.2, 2.8 * len(models) + 0.6), dpi=110,
        squeeze=False, sharex=True, sharey=True,
    )  # fmt: skip
    maps = {}
    for row, model in enumerate(built):
        for col, z in enumerate(heights):
            e = np.full((len(y), len(x)), np.nan)
            out = np.zeros_like(e, bool)
            for i, yy in enumerate(y):
                for j, xx in enumerate(x):
                    p = np.array([xx, yy, z])
                    if np.linalg.norm(p) > 0.60:
                        continue  # beyond the arm's reach
                    try:
                        e[i, j] = np.degrees(model.elevation(p))
                    except DegenerateArmError:
                        continue
                    out[i, j] = model.extrapolating(p)
            maps[row, col] = (e, out)
    finite = np.concatenate([e[np.isfinite(e)] for e, _ in maps.values()] + [np.zeros(1)])
    top = max(10.0, 10.0 * np.ceil(np.abs(finite).max() / 10.0))
    image = None
    for (row, col), (e, out) in maps.items():
        name, z = models[row], heights[col]
        ax = axes[row, col]
        image = ax.pcolormesh(x, y, e, cmap="coolwarm", vmin=-top, vmax=top, shading="nearest")
        if np.nanmax(e) - np.nanmin(e) > 1.0:
            lines = ax.contour(x, y, e, levels=np.arange(-top, top + 1, 10.0), colors="k", linewidths=0.4)
            ax.clabel(lines, fontsize=6, fmt="%.0f")
        if out.any():
            ax.contourf(x, y, out.astype(float), levels=[0.5, 1.5], hatches=["///"], colors="none")
        ax.set_aspect("equal")
        if row == 0:
            where = (
                "at shoulder height"
                if abs(z) < 1e-9
                else f"{abs(z) * 100:.0f} cm {'below' if z < 0 else 'above'}"
            )
            ax.set_title(f"wrist {where}" + ("" if abs(z) < 1e-9 else " the shoulder"), fontsize=9)
        if col == 0:
            ax.set_ylabel(f"{Path(name).name}\nforward y [m]", fontsize=8)
        if row == len(models) - 1:
            ax.set_xlabel(
                "lateral x [m]" + (" (to the right)" if side == "right" else " (to the left)"), fontsize=8
            )
    fig.colorbar(image, ax=axes, shrink=0.8, label="signed elbow elevation [deg]")
    fig.suptitle(
        f"Human models' elbow elevation over the workspace ({side} arm, hatched: extrapolated)", fontsize=10
    )
    return _save(fig, plt, path)
