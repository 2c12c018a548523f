"""Grasp couples and the hand-fit filter (docs/method.md, "Couples"; paper 3.3).

Two rules make couples. The paper's (:func:`find_couples`, the strict mode): opposite rays
from the COM that both meet the surface perpendicularly within their section, and (beyond
the paper) within a few degrees of the mesh normals. The default (:func:`find_antipodal_couples`):
the two outermost crossings of a line through or beside the COM, kept when the line lies
inside both contacts' Coulomb friction cones (antipodal), whatever the shape.
"""

from __future__ import annotations

import collections
import functools
from dataclasses import dataclass

import numpy as np

from .contacts import ContactSet, LineContacts
from .errors import OptionsError

# Why a couple was set aside.
OK = "ok"
TOO_WIDE = "too_wide"
TOO_NARROW = "too_narrow"
DUPLICATE = "duplicate"
OBLIQUE = "oblique"
OUTSIDE_CONE = "outside_cone"


@dataclass(frozen=True)
class Couple:
    """Two contacts on one line through the COM, both met perpendicularly (object frame O).

    ``p1_O`` is the contact of ray ``ray`` (beta in [0, 180) deg) and ``p2_O`` that of the
    opposite ray ``ray + N/2``.
    """

    section: int
    ray: int
    alpha_deg: float
    beta_deg: float
    p1_O: np.ndarray
    p2_O: np.ndarray
    width: float  # |p2 - p1| [m]
    cone_angles_deg: tuple  # angle between the couple axis and each inward surface normal
    status: str  # OK, TOO_WIDE, TOO_NARROW, OBLIQUE, OUTSIDE_CONE or DUPLICATE
    duplicate_of: int | None = None  # index of the kept couple this one repeats
    offset: float = 0.0  # [m] of the line from the COM (0: the COM's own line)

    @property
    def center_O(self) -> np.ndarray:
        return 0.5 * (self.p1_O + self.p2_O)

    @property
    def axis_O(self) -> np.ndarray:
        """Unit closing axis from p1 to p2."""
        return (self.p2_O - self.p1_O) / self.width

    @property
    def fits(self) -> bool:
        return self.status == OK


@dataclass(frozen=True)
class CoupleSearch:
    """Everything section 3 found: per-ray perpendicularity and every perpendicular couple."""

    perpendicular: np.ndarray  # (S, N) bool
    tolerance_deg: np.ndarray  # (S, N) tolerance each ray was tested with
    couples: tuple  # of Couple, in (section, ray) order

    @property
    def fitting(self) -> tuple:
        return tuple(c for c in self.couples if c.fits)

    def count(self, status: str) -> int:
        return self._statuses.get(status, 0)

    @functools.cached_property
    def _statuses(self) -> dict:
        return collections.Counter(c.status for c in self.couples)


def perpendicular_rays(contacts: ContactSet, *, eps_deg: float = 5.0) -> tuple:
    """Which rays meet the surface perpendicularly.

    Ray i is perpendicular when ``|d_i . c_i| / |c_i| <= sin(eps)`` with the chord
    ``c_i = p_(i+1) - p_(i-1)`` of its cyclic neighbours in the same section. With voxel
    contacts (``contacts.refined`` False) the tolerance is widened by the quantization error
    ``atan(2 pitch / |c_i|)``. A ray whose neighbours missed is not perpendicular.

    Returns ``(mask (S, N), tolerance_deg (S, N))``.
    """
    if not (np.isfinite(eps_deg) and 0 <= eps_deg < 90):
        raise OptionsError(f"perpendicularity tolerance must be in [0, 90) deg, got {eps_deg!r}")
    p = contacts.points_O
    chord = np.roll(p, -1, axis=1) - np.roll(p, 1, axis=1)
    length = np.linalg.norm(chord, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_angle = np.abs(np.einsum("snk,snk->sn", contacts.directions_O, chord)) / length
    tol = np.full(length.shape, np.radians(eps_deg))
    if not contacts.refined:
        with np.errstate(divide="ignore", invalid="ignore"):
            tol = tol + np.arctan2(2 * contacts.pitch, length)
    ok = contacts.hit & np.roll(contacts.hit, 1, axis=1) & np.roll(contacts.hit, -1, axis=1)
    ok &= length > 0
    mask = ok & (np.nan_to_num(cos_angle, nan=np.inf) <= np.sin(tol))
    return mask, np.degrees(tol)


def _cone_angles(axis: np.ndarray, outward: np.ndarray, edges: np.ndarray | None = None) -> np.ndarray:
    """Angle between each pushing direction (M, 3) and the inward normal -outward [deg].

    With ``edges`` (M, E, 3), the outward normals of the faces across convex edges near each
    contact (NaN rows: none), the angle is to the nearest inward normal of the edge: any
    direction on the arc between the face's normal and its neighbour's (a flat pad pressed
    on an edge meets it along any of them)."""
    n = outward / np.linalg.norm(outward, axis=1, keepdims=True)
    c = -np.einsum("ij,ij->i", axis, n)
    angle = np.arccos(np.clip(c, -1.0, 1.0))
    if edges is not None:
        for k in range(edges.shape[1]):
            m = edges[:, k]
            has = np.all(np.isfinite(m), axis=1)
            if has.any():
                angle[has] = np.minimum(angle[has], _arc_angle(axis[has], -n[has], -m[has]))
    return np.degrees(angle)


def _arc_angle(u: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle [rad] between unit vectors u (M, 3) and the shorter great-circle arcs from unit
    a to unit b (M, 3 each)."""
    ends = np.minimum(
        np.arccos(np.clip(np.einsum("ij,ij->i", u, a), -1.0, 1.0)),
        np.arccos(np.clip(np.einsum("ij,ij->i", u, b), -1.0, 1.0)),
    )
    w = np.cross(a, b)
    norm = np.linalg.norm(w, axis=1)
    w = w / np.where(norm > 1e-12, norm, 1.0)[:, None]
    proj = u - np.einsum("ij,ij->i", u, w)[:, None] * w
    size = np.linalg.norm(proj, axis=1)
    q = proj / np.where(size > 1e-12, size, 1.0)[:, None]
    inside = (
        (norm > 1e-12)
        & (size > 1e-12)
        & (np.einsum("ij,ij->i", np.cross(a, q), w) >= 0)
        & (np.einsum("ij,ij->i", np.cross(q, b), w) >= 0)
    )
    on_arc = np.arccos(np.clip(np.einsum("ij,ij->i", u, q), -1.0, 1.0))
    return np.where(inside, np.minimum(on_arc, ends), ends)


def _first_of_duplicates(axes, centres, cos_merge: float, tol: float, eligible, rank=None):
    """For each eligible couple, the index of the kept couple it repeats, or -1.

    Couples are taken in the order of ``rank`` (default: list order); each one repeats the
    first kept couple before it that is near in both axis and centre."""
    from scipy.spatial import cKDTree

    n = len(axes)
    if n == 0:
        return np.zeros(0, dtype=int)
    # A duplicate is near in both centre (within tol) and axis, either sign (within the
    # chord of the merge angle): within sqrt 2 in these scaled 6-D points, each couple taken
    # with both signs of its axis. The exact tests follow.
    chord = max(np.sqrt(2.0 - 2.0 * cos_merge), 1e-6)  # axes closer than 1e-8 dot to 1.0
    live = np.flatnonzero(eligible)  # only eligible couples repeat one another
    c, a = centres[live] / max(tol, 1e-12), axes[live] / chord
    points = np.vstack([np.hstack([c, a]), np.hstack([c, -a])])
    pairs = cKDTree(points).query_pairs(np.sqrt(2.0) * (1 + 1e-9), output_type="ndarray").reshape(-1, 2)
    pairs = live[pairs % len(live)] if len(live) else pairs
    lo, hi = pairs.min(1), pairs.max(1)
    key = np.unique(lo[lo < hi].astype(np.int64) * n + hi[lo < hi])  # a couple is not its own duplicate
    i, j = key // n, key % n
    near = (
        (np.abs(np.einsum("ij,ij->i", axes[i], axes[j])) >= cos_merge)
        & (np.linalg.norm(centres[i] - centres[j], axis=1) <= tol)
        & eligible[i]
        & eligible[j]
    )
    i, j = i[near], j[near]
    rank = np.arange(n) if rank is None else np.asarray(rank)
    # Each pair as (earlier, later) in rank order; the later ones in rank order, each with its
    # earlier neighbours in rank order: a couple repeats its first earlier one that is kept.
    swap = rank[i] > rank[j]
    early, late = np.where(swap, j, i), np.where(swap, i, j)
    order = np.lexsort((rank[early], rank[late]))
    dup = [-1] * n
    kept = np.asarray(eligible, bool).tolist()
    current, settled = -1, False
    for a, b in zip(early[order].tolist(), late[order].tolist(), strict=True):
        if b != current:
            current, settled = b, False
        if not settled and kept[a]:
            dup[b], kept[b], settled = a, False, True
    return np.array(dup, dtype=int)


def _check_opening(opening_min, opening_max, clearance) -> None:
    if not (0 <= opening_min < opening_max - clearance):
        raise OptionsError(
            f"finger opening must satisfy 0 <= min < max - clearance, got min {opening_min}, "
            f"max {opening_max}, clearance {clearance}"
        )


def _statuses(width, rejected, reject_code, dup, opening_min, opening_max, clearance) -> np.ndarray:
    return np.select(
        [rejected, dup >= 0, width > opening_max - clearance, width < opening_min],
        [reject_code, DUPLICATE, TOO_WIDE, TOO_NARROW],
        OK,
    )


def find_couples(
    contacts: ContactSet,
    *,
    eps_deg: float = 5.0,
    opening_min: float = 0.005,
    opening_max: float = 0.080,
    clearance: float = 0.005,
    merge_angle_deg: float = 5.0,
    max_cone_deg: float | None = None,
) -> CoupleSearch:
    """Pair opposite perpendicular rays and sort the couples by whether the hand fits.

    Args:
        eps_deg: perpendicularity tolerance [deg].
        opening_min: narrowest width the fingers hold [m].
        opening_max: the fixed gap between the finger pads [m].
        clearance: kept free within the gap, so a couple must be at most
            ``opening_max - clearance`` wide [m].
        merge_angle_deg: couples on the same line within this angle whose centres are
            within one pitch are duplicates; the first (lowest section, ray) is kept.
        max_cone_deg: beyond the paper, reject couples whose axis is more than this from
            either contact's inward mesh normal (status OBLIQUE). The in-section test sees
            only the neighbours within the section, so a ray tilted across sections passes it
            on a flat face; the normal check makes "perpendicular" hold in 3D. None: off.
    """
    _expect(contacts, ContactSet, "contacts")
    _check_opening(opening_min, opening_max, clearance)
    mask, tol = perpendicular_rays(contacts, eps_deg=eps_deg)
    half = contacts.rays_per_section // 2
    sec, ray = np.nonzero(mask[:, :half] & mask[:, half:])
    p1 = contacts.points_O[sec, ray]
    p2 = contacts.points_O[sec, ray + half]
    width = np.linalg.norm(p2 - p1, axis=1)
    good = width > 0
    sec, ray, p1, p2, width = sec[good], ray[good], p1[good], p2[good], width[good]
    axes = (p2 - p1) / width[:, None]
    cone1 = _cone_angles(axes, contacts.normals_O[sec, ray])
    cone2 = _cone_angles(-axes, contacts.normals_O[sec, ray + half])
    oblique = np.zeros(len(width), bool)
    if max_cone_deg is not None:
        oblique = np.fmax(cone1, cone2) > max_cone_deg  # a NaN (unknown normal) is not oblique
    dup = _first_of_duplicates(
        axes, 0.5 * (p1 + p2), np.cos(np.radians(merge_angle_deg)), contacts.pitch, ~oblique
    )
    status = _statuses(width, oblique, OBLIQUE, dup, opening_min, opening_max, clearance)
    alpha_deg = np.degrees(contacts.alpha_rad)
    beta_deg = np.degrees(contacts.beta_rad)
    couples = tuple(
        Couple(
            section=int(sec[k]),
            ray=int(ray[k]),
            alpha_deg=float(alpha_deg[sec[k]]),
            beta_deg=float(beta_deg[ray[k]]),
            p1_O=p1[k].copy(),
            p2_O=p2[k].copy(),
            width=float(width[k]),
            cone_angles_deg=(float(cone1[k]), float(cone2[k])),
            status=str(status[k]),
            duplicate_of=int(dup[k]) if dup[k] >= 0 else None,
        )
        for k in range(len(sec))
    )
    return CoupleSearch(perpendicular=mask, tolerance_deg=tol, couples=couples)


def find_antipodal_couples(
    lines,
    *,
    mu: float = 0.5,
    opening_min: float = 0.005,
    opening_max: float = 0.080,
    clearance: float = 0.005,
    merge_angle_deg: float = 5.0,
) -> CoupleSearch:
    """Couples from the outermost crossings of each line (:class:`~drake_grasp.contacts.LineContacts`).

    A line's two contacts are a couple when the line between them lies inside both
    contacts' friction cones, of half-angle atan(mu) about the inward normal (Coulomb
    friction, coefficient ``mu``): the antipodal condition, for any shape. A contact near
    convex edges (:meth:`~drake_grasp.contacts.LineContacts.edge_normals`, within a pitch)
    has the normals of the faces beyond them and every one between: a flat pad pressed there
    meets the edge (a carton held across its diagonal, a rounded rim), so its cone is about
    the nearest of them; the recorded ``cone_angles_deg`` stay the faces' own, which the
    ranking prefers small. A couple wider than ``opening_max - clearance`` is TOO_WIDE, one
    narrower than ``opening_min`` TOO_NARROW, whatever its cones; of the others, those that
    leave a cone are OUTSIDE_CONE; duplicates (same line within ``merge_angle_deg`` and
    centres within a pitch) keep the first, and the COM's own lines come first, then the
    offsets nearest the COM; of near-duplicates the one of least cone angle is kept.
    ``perpendicular`` in the result is all False: this rule does not use the in-section test.
    """
    _expect(lines, LineContacts, "lines")
    if not (np.isfinite(mu) and mu > 0):
        raise OptionsError(f"friction coefficient mu must be positive, got {mu!r}")
    _check_opening(opening_min, opening_max, clearance)
    S, H, K = lines.hit.shape
    # Offsets outermost in the loop: every COM line first, then the nearest offsets.
    k_idx, s_idx, r_idx = (
        a.ravel() for a in np.meshgrid(np.arange(K), np.arange(S), np.arange(H), indexing="ij")
    )
    keep = lines.hit[s_idx, r_idx, k_idx]
    k_idx, s_idx, r_idx = k_idx[keep], s_idx[keep], r_idx[keep]
    p1 = lines.p_plus_O[s_idx, r_idx, k_idx]
    p2 = lines.p_minus_O[s_idx, r_idx, k_idx]
    width = np.linalg.norm(p2 - p1, axis=1)
    axes = (p2 - p1) / width[:, None]
    n1, n2 = lines.n_plus_O[s_idx, r_idx, k_idx], lines.n_minus_O[s_idx, r_idx, k_idx]
    cone1, cone2 = _cone_angles(axes, n1), _cone_angles(-axes, n2)
    cone = np.fmax(cone1, cone2)
    # In the cone: within atan(mu) of the face's normal, or of the normals of the faces a flat
    # pad may meet there across near convex edges; those are asked for the couples that fit
    # the hand only (a couple that does not fit is too wide or too narrow, whatever its cone).
    half = np.degrees(np.arctan(mu))
    fits = (width <= opening_max - clearance) & (width >= opening_min)
    outside = ~(cone <= half)
    ask = np.flatnonzero(outside & fits)
    if len(ask):
        at = (s_idx[ask], r_idx[ask], k_idx[ask])
        e1, e2 = lines.edge_normals(at, plus=True), lines.edge_normals(at, plus=False)
        edge_cone = np.fmax(_cone_angles(axes[ask], n1[ask], e1), _cone_angles(-axes[ask], n2[ask], e2))
        outside[ask] = ~(edge_cone <= half)
    # Of near-identical couples, keep the one met most nearly head-on (then the first).
    rank = np.empty(len(cone), int)
    rank[np.lexsort((np.arange(len(cone)), np.round(np.nan_to_num(cone, nan=180.0), 6)))] = np.arange(
        len(cone)
    )
    dup = _first_of_duplicates(
        axes, 0.5 * (p1 + p2), np.cos(np.radians(merge_angle_deg)), lines.pitch, fits & ~outside, rank
    )
    status = np.select(
        [width > opening_max - clearance, width < opening_min, outside, dup >= 0],
        [TOO_WIDE, TOO_NARROW, OUTSIDE_CONE, DUPLICATE],
        OK,
    )
    alpha_deg = np.degrees(lines.alpha_rad)[s_idx].tolist()
    beta_deg = np.degrees(lines.beta_rad)[r_idx].tolist()
    offset = np.asarray(lines.offsets, float)[k_idx].tolist()
    p1, p2 = p1.copy(), p2.copy()  # each couple's points are rows of these
    couples = tuple(
        Couple(s, r, a, b, q1, q2, w, (c1, c2), st, None if d < 0 else d, k)
        for s, r, a, b, q1, q2, w, c1, c2, st, d, k in zip(
            s_idx.tolist(), r_idx.tolist(), alpha_deg, beta_deg, p1, p2, width.tolist(), cone1.tolist(),
            cone2.tolist(), status.tolist(), dup.tolist(), offset, strict=True,
        )
    )  # fmt: skip
    shape2 = lines.hit.shape[:2]
    return CoupleSearch(
        perpendicular=np.zeros((shape2[0], 2 * shape2[1]), bool),
        tolerance_deg=np.full((shape2[0], 2 * shape2[1]), np.nan),
        couples=couples,
    )


def _expect(value, kind: type, name: str) -> None:
    if not isinstance(value, kind):
        raise OptionsError(f"{name} must be a {kind.__name__}, got {type(value).__name__}: {value!r:.60}")
