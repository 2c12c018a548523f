"""Grasp candidates: the couples of a plan in the world, why each was set aside (a code for
programs, a sentence for people), and the order in which the IK takes them.

Two rules make couples (:mod:`~drake_grasp.couples`): the paper's (``strict``) and, by
default, antipodal couples in the friction cone on the COM's lines and on lines beside it.
The default rule finds many couples along nearly the same axis (a line and its offsets, and
the nearby directions a wide cone admits); they form an *axis group*, ordered by the criteria
known before any IK (friction cone angle, gravity torque). The IK plans one couple per
group: the first whose hand can be placed (the hand sweep finds a free rotation), so that a
small part whose COM line brings the fingers into the table is held on a higher line.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from . import couples as couples_mod
from .contacts import line_offsets, sample_contacts, sample_lines
from .couples import find_antipodal_couples, find_couples

GRAVITY_W = np.array([0.0, 0.0, -9.81])  # [m/s^2]


class Code:
    """Why a candidate is not feasible (``FEASIBLE`` when it is): stable strings for programs."""

    FEASIBLE = "feasible"
    TOO_WIDE = "too_wide"
    TOO_NARROW = "too_narrow"
    OBLIQUE = "oblique"
    OUTSIDE_CONE = "outside_cone"
    NOT_PLANNED = "not_planned"
    OUT_OF_REACH = "out_of_reach"
    HAND_BLOCKED = "hand_blocked"
    NO_POSTURE = "no_posture"
    UNVERIFIED = "unverified"
    ELBOW_UNDEFINED = "elbow_undefined"
    NO_MOTION = "no_motion"

    # What the IK stage declared infeasible (a finer search could overturn it).
    NO_IK = ("unverified", "no_posture", "hand_blocked", "elbow_undefined")

    ALL = (
        FEASIBLE, TOO_WIDE, TOO_NARROW, OBLIQUE, OUTSIDE_CONE, NOT_PLANNED, OUT_OF_REACH, HAND_BLOCKED,
        NO_POSTURE, UNVERIFIED, ELBOW_UNDEFINED, NO_MOTION,
    )  # fmt: skip


@dataclass(frozen=True)
class Candidate:
    """One couple of contacts and what became of it (world frame, SI units; _deg in deg)."""

    index: int
    section: int
    ray: int
    alpha_deg: float
    beta_deg: float
    contacts: np.ndarray  # (2, 3) p1, p2 [m]
    grasp_center: np.ndarray  # (3,) [m]
    closing_axis: np.ndarray  # (3,) unit, p1 -> p2
    width: float  # [m]
    friction_cone_deg: tuple  # angle of the couple axis from each inward normal
    feasible: bool
    reason: str  # why not feasible, for people ("" when feasible)
    code: str = Code.FEASIBLE  # why not feasible, for programs (a Code)
    offset: float = 0.0  # [m] of the couple's line from the COM
    gravity_torque: float = 0.0  # [N m] about the closing axis, the object held at rest
    group: int | None = None  # index of the first candidate of its axis group
    criteria: dict = field(default_factory=dict)  # value of every ranking criterion (feasible ones)
    q: np.ndarray | None = None  # [rad], in the order of the robot's joint names
    wrist_joint_angle_deg: float | None = None
    elbow_elevation_deg: float | None = None  # |phi|, the paper's theta_elbow
    elbow_elevation_signed_deg: float | None = None
    human_elbow_elevation_deg: float | None = None  # |gamma|
    human_elbow_elevation_signed_deg: float | None = None
    elevation_difference_deg: float | None = None  # human - robot (unsigned, paper eq. 2)
    score: float | None = None
    pareto: bool = False
    min_distance: float | None = None  # [m] smallest checked clearance at q
    pinch_error: float | None = None  # [m] of the couple's line from the allowed pad face
    pad_point: tuple | None = None  # (a, t) [m]: where the line crosses the pad face
    axis_error_deg: float | None = None
    # Which search the IK's answer rests on: "fast" (the fast grid; the reason says what it
    # tried) or "reference" (the exhaustive reference's own: every rotation 1 deg apart, every
    # branch); None: not planned.
    search: str | None = None

    @property
    def friction_cone_max_deg(self) -> float:
        """The larger of the two contacts' angles between the couple axis and the normal."""
        return float(max(self.friction_cone_deg))

    def to_dict(self) -> dict:
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            d[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        d["friction_cone_deg"] = list(self.friction_cone_deg)
        d["friction_cone_max_deg"] = self.friction_cone_max_deg
        if d["pad_point"] is not None:
            d["pad_point"] = list(d["pad_point"])
        if d["min_distance"] is not None and not np.isfinite(d["min_distance"]):
            d["min_distance"] = None
        return d

    @classmethod
    def set_aside(cls, **fields) -> Candidate:
        """A candidate from its fields, the rest at their defaults, as the dataclass would
        make it, without its per-field ``__init__`` (thousands of couples are set aside in
        every plan)."""
        c = object.__new__(cls)
        c.__dict__.update(_DEFAULTS, criteria={}, **fields)
        return c

    @classmethod
    def from_dict(cls, d: dict) -> Candidate:
        d = {k: v for k, v in d.items() if k != "friction_cone_max_deg"}
        for k in ("contacts", "grasp_center", "closing_axis"):
            d[k] = np.asarray(d[k], float)
        d["q"] = None if d.get("q") is None else np.asarray(d["q"], float)
        d["friction_cone_deg"] = tuple(d["friction_cone_deg"])
        if d.get("pad_point") is not None:
            d["pad_point"] = tuple(d["pad_point"])
        return cls(**d)


_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Candidate) if f.default is not dataclasses.MISSING}


def search_couples(shape, *, opening_min: float, opening_max: float, options) -> tuple:
    """The COM rays (for counts and views) and the couples of the plan's rule.

    Returns ``(contacts, search)``: a :class:`~drake_grasp.contacts.ContactSet` and a
    :class:`~drake_grasp.couples.CoupleSearch`.
    """
    o = options
    contacts = sample_contacts(
        shape, alpha_step_deg=o.alpha_step_deg, beta_step_deg=o.beta_step_deg, refine=o.refine_contacts
    )
    if o.strict:
        search = find_couples(
            contacts,
            eps_deg=o.perpendicular_tol_deg,
            opening_min=opening_min,
            opening_max=opening_max,
            clearance=o.hand_clearance,
            merge_angle_deg=o.merge_angle_deg,
            max_cone_deg=o.max_cone_deg,
        )
        return contacts, search
    lines = sample_lines(
        shape,
        alpha_step_deg=o.alpha_step_deg,
        beta_step_deg=o.beta_step_deg,
        offsets=line_offsets(shape.pitch, o.line_offsets, o.line_offset_step),
    )
    search = find_antipodal_couples(
        lines,
        mu=o.friction_coefficient,
        opening_min=opening_min,
        opening_max=opening_max,
        clearance=o.hand_clearance,
        merge_angle_deg=o.merge_angle_deg,
    )
    perpendicular, tolerance = couples_mod.perpendicular_rays(contacts, eps_deg=o.perpendicular_tol_deg)
    return contacts, dataclasses.replace(search, perpendicular=perpendicular, tolerance_deg=tolerance)


def rejection(c, *, opening_min: float, opening_max: float, options) -> tuple:
    """``(code, reason)`` of a couple that does not fit the hand."""
    o = options
    if c.status == couples_mod.TOO_WIDE:
        limit = (opening_max - o.hand_clearance) * 1000
        return Code.TOO_WIDE, f"too wide: {c.width * 1000:.1f} mm > {limit:.1f} mm"
    if c.status == couples_mod.OBLIQUE:
        return Code.OBLIQUE, (
            f"oblique: the surface normal is {max(c.cone_angles_deg):.1f} deg off the couple axis "
            f"(at most {o.max_cone_deg:g})"
        )
    if c.status == couples_mod.OUTSIDE_CONE:
        cone = _cone_deg(o.friction_coefficient)
        return Code.OUTSIDE_CONE, (
            f"outside the friction cone: a surface normal is {max(c.cone_angles_deg):.1f} deg off the "
            f"couple axis (cone {cone:.1f} deg for mu {o.friction_coefficient:g})"
        )
    if c.status == couples_mod.TOO_NARROW:
        return Code.TOO_NARROW, f"too narrow: {c.width * 1000:.1f} mm < {opening_min * 1000:.1f} mm"
    return Code.NOT_PLANNED, "not planned (max_candidates)"


@functools.lru_cache(maxsize=8)
def _cone_deg(mu: float) -> float:
    return float(np.degrees(np.arctan(mu)))


def gravity_torque(p_WC: np.ndarray, g_W: np.ndarray, y_W: np.ndarray, mass: float) -> float:
    """Torque [N m] about the closing axis y through the grasp centre g of the object's
    weight at its COM C: ``((p_C - g) x (m g_W)) . y``; zero on any line through the COM."""
    return float(np.cross(np.asarray(p_WC) - np.asarray(g_W), mass * GRAVITY_W) @ np.asarray(y_W))


def axis_groups(axes: np.ndarray, priority: np.ndarray, merge_angle_deg: float) -> list:
    """Group couples by axis: taken in list order (the COM's lines first, by section and
    ray), each joins the first group whose head lies within ``merge_angle_deg`` of its axis
    (either sign), or heads a new one. Within a group, members by ``priority`` (least first,
    to 1e-9; list order at ties). Returns lists of indices, groups in the order of their heads.
    """
    a = np.asarray(axes, float)
    p = np.round(np.asarray(priority, float), 9)
    cos = np.cos(np.radians(merge_angle_deg))
    heads, members = [], []
    for i in range(len(a)):
        if heads:
            near = np.flatnonzero(np.abs(a[heads] @ a[i]) >= cos)
            if len(near):
                members[near[0]].append(i)
                continue
        heads.append(i)
        members.append([i])
    return [sorted(m, key=lambda i: (p[i], i)) for m in members]


def spread_axes(axes: np.ndarray, priority: np.ndarray, count: int, *, priority_deg: float = 10.0) -> list:
    """Up to ``count`` of the axes (n, 3), spread over directions and preferring low priority
    values: the least priority first, then each time the axis farthest (either sign) from
    those taken, less ``priority_deg`` degrees per unit of priority (farthest-point sampling).
    Returns indices in the order taken."""
    a = np.asarray(axes, float)
    p = np.asarray(priority, float)
    n = len(a)
    if n == 0 or count <= 0:
        return []
    taken = [int(np.argmin(p))]
    nearest = np.degrees(np.arccos(np.clip(np.abs(a @ a[taken[0]]), 0.0, 1.0)))
    nearest[taken[0]] = -np.inf
    while len(taken) < min(count, n):
        k = int(np.argmax(nearest - priority_deg * p))
        taken.append(k)
        nearest = np.minimum(nearest, np.degrees(np.arccos(np.clip(np.abs(a @ a[k]), 0.0, 1.0))))
        nearest[taken] = -np.inf
    return taken


@dataclass(frozen=True)
class CandidateSet:
    """A plan's couples in the world, before the IK: the candidates already decided (not
    fitting the hand, out of reach, left out), and the axis groups the IK takes, each a tuple
    of ``(index, base fields)`` in the order its couples are tried."""

    records: list  # Candidate, or None where the IK decides
    items: list
    groups: int  # axis groups found (planned or not)
    members: dict = None  # group -> its couples' (index, base fields), in the order they are tried


def prepare(
    kept, shape, X_WO, *, opening_min, opening_max, p_WS, reach, options, weighted, every: bool = False
) -> CandidateSet:
    """World-frame fields of every kept couple (contacts, axis, friction cone, gravity torque),
    their axis groups (strict rule: each couple its own group), and which groups go to the IK.

    The antipodal rule plans every axis group whose best couple is met near-perpendicularly
    (within ``perpendicular_tol_deg``: the paper's couples are among them) and, of the
    others, ``extra_axes`` spread over the directions; within a group, couples are ordered
    by the criteria known before the IK, at most ``alternates`` of them are tried. ``every``:
    every fitting couple within reach, each its own item (the search of an arm with a closed
    form, whose bound orders them)."""
    o = options
    mass = o.density * shape.volume
    p_WC = X_WO.multiply(shape.p_OC)
    bases = _bases(kept, X_WO, p_WC, mass)
    records = [None] * len(kept)

    def reject(idx, code, why):
        records[idx] = Candidate.set_aside(feasible=False, reason=why, code=code, **bases[idx])

    fit_index = [i for i, c in enumerate(kept) if c.fits]
    if o.strict:
        groups, left_out = [[i] for i in fit_index], []
    elif every:
        groups, left_out = _groups(bases, fit_index, dataclasses.replace(o, extra_axes=None), [
            w for w in weighted if w.criterion.before_ik])  # fmt: skip
    else:
        groups, left_out = _groups(bases, fit_index, o, [w for w in weighted if w.criterion.before_ik])
    for idx in left_out:
        why = f"not planned: only {o.extra_axes} oblique axis groups are, spread over directions (extra_axes)"
        reject(idx, Code.NOT_PLANNED, why)
    for members in groups:
        for i in members:
            bases[i]["group"] = min(members)  # the group's seed, its first couple in list order
    items = []
    order = {}
    for members in [*groups, *_left_out_groups(left_out, bases)]:
        order[bases[members[0]]["group"]] = [(i, bases[i]) for i in members]
    for members in groups:
        planned = []
        for idx in members:
            d = float(np.linalg.norm(bases[idx]["grasp_center"] - p_WS))
            if d > reach:
                reject(
                    idx, Code.OUT_OF_REACH, f"out of reach: {d:.3f} m from the shoulder, reach {reach:.3f} m"
                )
            else:
                planned.append((idx, bases[idx]))
        if every:
            items.extend((p,) for p in planned)  # every couple its own item: each one solved
            continue
        for idx, _ in planned[o.alternates :]:
            reject(idx, Code.NOT_PLANNED, f"not planned: {o.alternates} lines of its axis group come first")
        if planned:
            items.append(tuple(planned[: o.alternates]))
    for idx, c in enumerate(kept):
        if records[idx] is None and not c.fits:
            reject(idx, *rejection(c, opening_min=opening_min, opening_max=opening_max, options=o))
    if o.max_candidates is not None and len(items) > o.max_candidates:
        # Evenly spread over the groups (sections in order), so that a short plan still sees
        # every part of the object rather than its first sections only.
        pick = set(np.round(np.linspace(0, len(items) - 1, o.max_candidates)).astype(int).tolist())
        for k, item in enumerate(items):
            if k not in pick:
                for idx, _ in item:
                    reject(idx, Code.NOT_PLANNED, "not planned (max_candidates)")
        items = [item for k, item in enumerate(items) if k in pick]
    return CandidateSet(
        records=records,
        items=items,
        groups=len(groups) + len({bases[i]["group"] for i in left_out}),
        members=order,
    )


def _left_out_groups(left_out, bases) -> list:
    """The left-out couples as groups (lists of indices, in order)."""
    groups = {}
    for i in left_out:
        groups.setdefault(bases[i]["group"], []).append(i)
    return list(groups.values())


# The fields of a couple before the IK (what _bases makes, and the IK stage starts from).
BASE_FIELDS = ("index", "section", "ray", "alpha_deg", "beta_deg", "contacts", "grasp_center", "closing_axis",
               "width", "friction_cone_deg", "offset", "gravity_torque", "group")  # fmt: skip


def _bases(kept, X_WO, p_WC, mass) -> list:
    """The world-frame fields of every couple, one numpy pass over them all."""
    if not kept:
        return []
    R, t = X_WO.rotation().matrix(), X_WO.translation()
    p1 = np.array([c.p1_O for c in kept]) @ R.T + t
    p2 = np.array([c.p2_O for c in kept]) @ R.T + t
    g = 0.5 * (p1 + p2)
    y = np.array([c.axis_O for c in kept]) @ R.T
    torque = np.einsum("ij,ij->i", np.cross(np.asarray(p_WC) - g, mass * GRAVITY_W), y).tolist()
    contacts = np.stack([p1, p2], axis=1)
    return [
        dict(
            index=idx,
            section=c.section,
            ray=c.ray,
            alpha_deg=c.alpha_deg,
            beta_deg=c.beta_deg,
            contacts=contacts[idx],
            grasp_center=g[idx],
            closing_axis=y[idx],
            width=c.width,
            friction_cone_deg=c.cone_angles_deg,
            offset=c.offset,
            gravity_torque=torque[idx],
            group=None,
        )
        for idx, c in enumerate(kept)
    ]  # the keys are BASE_FIELDS


def pre_ik_scores(bases: list, weighted) -> np.ndarray:
    """The part of each couple's score known before the IK (the ``before_ik`` criteria of
    ``weighted``: friction cone, gravity torque), from its base fields (dicts)."""
    from .criteria import Posture

    pre = np.zeros(len(bases))
    for w in weighted:
        if w.criterion.before_ik:
            v = [w.criterion.value(Posture(SimpleNamespace(**b), None, None)) for b in bases]
            pre += w.weight * (np.abs(v) / w.scale) ** 2
    return pre


def _groups(bases, fit_index, o, before_ik) -> tuple:
    """Axis groups of the fitting couples, and the couples of the groups left out."""
    axes = np.array([bases[i]["closing_axis"] for i in fit_index]).reshape(-1, 3)
    pre = pre_ik_scores([bases[i] for i in fit_index], before_ik)
    grouped = axis_groups(axes, pre, o.merge_angle_deg)
    cone = np.array([max(bases[fit_index[g[0]]]["friction_cone_deg"]) for g in grouped])
    near = np.flatnonzero(cone <= o.perpendicular_tol_deg)
    rest = np.flatnonzero(cone > o.perpendicular_tol_deg)
    if o.extra_axes is not None and len(rest) > o.extra_axes:
        heads = [grouped[k][0] for k in rest]
        rest = rest[spread_axes(axes[heads], pre[heads], o.extra_axes)]
    keep = sorted({*near.tolist(), *rest.tolist()})
    left_out = [fit_index[i] for k in sorted(set(range(len(grouped))) - set(keep)) for i in grouped[k]]
    for k in sorted(set(range(len(grouped))) - set(keep)):
        for i in grouped[k]:
            bases[fit_index[i]]["group"] = fit_index[min(grouped[k])]
    return [[fit_index[i] for i in grouped[k]] for k in keep], left_out
