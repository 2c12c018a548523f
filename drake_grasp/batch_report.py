"""A batch's summary (success per object and robot) and figures (PNG): success over the
orientations, histograms of the elevation difference and theta_6, and a sweep's success and
best score over the sphere of orientations.

An orientation is drawn as the direction of the object that points up (the world's z axis
in the object frame O), in longitude and latitude of O: each point says which side of the
object was on top; rows turned only about the vertical share a point.
"""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import numpy as np

from .plots import _pyplot

OUTCOMES = (  # exit code, label, colour
    (0, "grasp", "tab:green"),
    (4, "grasp, no motion", "tab:orange"),
    (3, "none feasible", "tab:red"),
    (2, "input error", "tab:purple"),
    (1, "failed", "black"),
)


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def summary(records) -> list:
    """One row per object and robot (in first-seen order), then ``all``: counts by outcome,
    the verified grasps, the success share (exit 0) and median best score and plan time."""
    groups: dict = {}
    for r in records:
        groups.setdefault((_name(r), r["robot"]), []).append(r)
    out = []
    for (obj, robot), rs in [*groups.items(), (("all", ""), list(records))]:
        exits = Counter(r["exit"] for r in rs)
        checked = [r for r in rs if r["verified"] in ("yes", "no")]
        out.append(
            {
                "object": obj,
                "robot": robot,
                "rows": len(rs),
                "grasp": exits[0],
                "no motion": exits[4],
                "none feasible": exits[3],
                "errors": exits[1] + exits[2],
                "verified": f"{sum(r['verified'] == 'yes' for r in checked)}/{len(checked)}"
                if checked
                else "not checked",
                "success": f"{100 * exits[0] / len(rs):.0f} %" if rs else "-",
                "best_score": _median(r["best_score"] for r in rs),
                "plan_s": _median(r["plan_s"] for r in rs),
            }
        )
    return out


def _name(r) -> str:
    return Path(r["object"] or r["scene"] or "?").name


def summary_text(records) -> str:
    """The summary as a markdown table, with the commonest reasons of the rows without a grasp."""
    rows = summary(records)
    cols = list(rows[0]) if rows else []

    def fmt(v):
        return "-" if v is None else f"{v:.3g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(fmt(r[c]) for c in cols) + " |" for r in rows]
    why = Counter(r["reason_class"] for r in records if r["exit"] != 0)
    if why:
        reasons = ", ".join(f"{k} {n}" for k, n in why.most_common())
        lines += ["", f"rows without a grasp, by reason: {reasons}"]
    return "\n".join(lines)


def up_direction(roll_deg, pitch_deg, yaw_deg) -> np.ndarray:
    """The world's z axis in the object frame, (n, 3): the object's side that is on top, for
    R_WO = Rz(yaw) Ry(pitch) Rx(roll) (yaw turns nothing here)."""
    r, p = np.radians(np.asarray(roll_deg, float)), np.radians(np.asarray(pitch_deg, float))
    return np.stack([-np.sin(p), np.cos(p) * np.sin(r), np.cos(p) * np.cos(r)], axis=-1)


def _lonlat(records) -> tuple:
    u = up_direction([r["roll_deg"] for r in records], [r["pitch_deg"] for r in records],
                     [r["yaw_deg"] for r in records])  # fmt: skip
    return np.arctan2(u[:, 1], u[:, 0]), np.arcsin(np.clip(u[:, 2], -1.0, 1.0))


def _oriented(records) -> list:
    return [r for r in records if r["roll_deg"] is not None]


def _outcome_scatter(ax, records, size=18) -> None:
    lon, lat = _lonlat(records)
    exits = np.array([r["exit"] for r in records])
    for code, label, colour in OUTCOMES:
        m = exits == code
        if m.any():
            ax.scatter(lon[m], lat[m], s=size, color=colour, label=f"{label} ({m.sum()})", edgecolors="none")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.tick_params(labelsize=6)


def plot_success_map(records, path: str | os.PathLike, *, max_panels: int = 12) -> Path:
    """One panel per object and robot (the first ``max_panels``): each row's outcome at the
    object's side that was on top."""
    plt = _pyplot()
    groups: dict = {}
    for r in _oriented(records):
        groups.setdefault((_name(r), r["robot"]), []).append(r)
    keys = list(groups)[:max_panels] or [("no rows", "")]
    cols = min(3, len(keys))
    rows = int(np.ceil(len(keys) / cols))
    fig = plt.figure(figsize=(4.6 * cols, 2.9 * rows + 0.4), dpi=110)
    for k, key in enumerate(keys):
        ax = fig.add_subplot(rows, cols, k + 1, projection="mollweide")
        if key in groups:
            _outcome_scatter(ax, groups[key])
            _legend(ax)
        ax.set_title(f"{key[0]} ({key[1]})" if key[1] else key[0], fontsize=9)
    fig.suptitle("outcome by the side of the object on top (longitude, latitude in its frame)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_histograms(records, path: str | os.PathLike) -> Path:
    """The best grasp's elevation difference and theta_6 over the rows with a grasp."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.4), dpi=110)
    grasps = [r for r in records if r["best_index"] is not None]
    for ax, key, label in (
        (axes[0], "difference_deg", "elevation difference, human - robot [deg]"),
        (axes[1], "theta_6_deg", "theta_6, the wrist joint [deg]"),
    ):
        v = np.array([r[key] for r in grasps if r[key] is not None], float)
        if v.size:
            ax.hist(v, bins=min(30, max(5, v.size // 3)), color="tab:blue", alpha=0.8)
            ax.axvline(float(np.median(v)), color="k", lw=1, ls="--", label=f"median {np.median(v):.1f}")
            ax.legend(fontsize=8)
        ax.set_xlabel(label)
        ax.set_ylabel("rows")
    fig.suptitle(f"best grasps of {len(grasps)} of {len(records)} rows", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_sphere(records, path: str | os.PathLike) -> Path:
    """A sweep over orientations: the outcome and the best score (lower is more human-like)
    at the object's side that was on top."""
    plt = _pyplot()
    rs = _oriented(records)
    fig = plt.figure(figsize=(11.0, 3.8), dpi=110)
    ax = fig.add_subplot(1, 2, 1, projection="mollweide")
    _outcome_scatter(ax, rs, size=26)
    ok = sum(r["exit"] == 0 for r in rs)
    ax.set_title(f"success {ok} of {len(rs)} ({100 * ok / max(len(rs), 1):.0f} %)", fontsize=9)
    _legend(ax)
    ax = fig.add_subplot(1, 2, 2, projection="mollweide")
    scored = [r for r in rs if r["best_score"] is not None]
    none = [r for r in rs if r["best_score"] is None]
    if scored:
        from matplotlib.colors import LogNorm

        lon, lat = _lonlat(scored)
        v = np.array([r["best_score"] for r in scored], float)
        norm = LogNorm(v.min(), v.max()) if v.min() > 0 and v.max() > 10 * v.min() else None
        sc = ax.scatter(lon, lat, c=v, norm=norm, s=26, cmap="viridis_r", edgecolors="none")
        fig.colorbar(sc, ax=ax, shrink=0.7, label="best score (less is more human-like)")
    if none:
        lon, lat = _lonlat(none)
        ax.scatter(lon, lat, marker="x", s=18, color="0.5", lw=0.8, label=f"no grasp ({len(none)})")
        _legend(ax)
    ax.set_title("best score", fontsize=9)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.tick_params(labelsize=6)
    name = _name(rs[0]) if rs else ""
    fig.suptitle(f"{name}: by the side of the object on top (longitude, latitude in its frame)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _legend(ax) -> None:
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, frameon=False)


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")  # the legends below the panels included
    _pyplot().close(fig)
    return path
