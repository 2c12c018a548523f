"""Perpendicular ray couples and the hand-fit filter (METHOD.md section 3, paper 3.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import ContactSet
from .errors import OptionsError

# Why a couple was set aside.
OK = "ok"
TOO_WIDE = "too_wide"
TOO_NARROW = "too_narrow"
DUPLICATE = "duplicate"
OBLIQUE = "oblique"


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
    status: str  # OK, TOO_WIDE, TOO_NARROW, OBLIQUE or DUPLICATE
    duplicate_of: int | None = None  # index of the kept couple this one repeats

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
        return sum(c.status == status for c in self.couples)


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


def _cone_angles(axis: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """Angle between each pushing direction (M, 3) and the inward normal -outward [deg]."""
    c = -np.einsum("ij,ij->i", axis, outward) / np.linalg.norm(outward, axis=1)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _first_of_duplicates(axes, centres, cos_merge: float, tol: float, eligible):
    """For each eligible couple, the index of the earlier kept couple it repeats, or -1."""
    from scipy.spatial import cKDTree

    n = len(axes)
    if n == 0:
        return np.zeros(0, dtype=int)
    # A duplicate is near in both centre (within tol) and axis, either sign (within the
    # chord of the merge angle): within sqrt 2 in these scaled 6-D points, each couple taken
    # with both signs of its axis. The exact tests follow.
    chord = max(np.sqrt(2.0 - 2.0 * cos_merge), 1e-6)  # axes closer than 1e-8 dot to 1.0
    c, a = centres / max(tol, 1e-12), axes / chord
    points = np.vstack([np.hstack([c, a]), np.hstack([c, -a])])
    pairs = cKDTree(points).query_pairs(np.sqrt(2.0) * (1 + 1e-9), output_type="ndarray").reshape(-1, 2)
    pairs = np.unique(np.sort(pairs % n, axis=1), axis=0)
    i, j = pairs[pairs[:, 0] < pairs[:, 1]].T  # a couple is not its own duplicate
    near = (
        (np.abs(np.einsum("ij,ij->i", axes[i], axes[j])) >= cos_merge)
        & (np.linalg.norm(centres[i] - centres[j], axis=1) <= tol)
        & eligible[i]
        & eligible[j]
    )
    earlier = [[] for _ in range(n)]
    for a, b in sorted(zip(j[near].tolist(), i[near].tolist(), strict=True)):
        earlier[a].append(b)
    dup = [-1] * n
    kept = [False] * n
    for k in np.flatnonzero(eligible).tolist():
        first = next((m for m in earlier[k] if kept[m]), -1)
        if first >= 0:
            dup[k] = first
        else:
            kept[k] = True
    return np.array(dup, dtype=int)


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
    if not (0 <= opening_min < opening_max - clearance):
        raise OptionsError(
            f"finger opening must satisfy 0 <= min < max - clearance, got min {opening_min}, "
            f"max {opening_max}, clearance {clearance}"
        )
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
    status = np.select(
        [oblique, dup >= 0, width > opening_max - clearance, width < opening_min],
        [OBLIQUE, DUPLICATE, TOO_WIDE, TOO_NARROW],
        OK,
    )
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
