"""Recorded arms for fitting a human model: a CSV file of shoulder, elbow and wrist positions
(``drake-grasp fit-human SAMPLES.csv``).

The file: a header line naming the nine columns (in any order), then one arm per line::

    shoulder_x,shoulder_y,shoulder_z,elbow_x,elbow_y,elbow_z,wrist_x,wrist_y,wrist_z
    0.0,0.0,0.0,0.02,0.11,-0.28,0.05,0.38,-0.20

Positions in metres in the body frame B of the recorded person: origin anywhere fixed to the
trunk (the shoulder is given on every line), x lateral (to the right for a right arm), y
forward, z up. Blank lines and lines starting with ``#`` are skipped. Every problem is a
:class:`SamplesFileError` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..elbow import elbow_elevation
from ..errors import DegenerateArmError, InputError
from . import DOWN_B

COLUMNS = tuple(f"{p}_{a}" for p in ("shoulder", "elbow", "wrist") for a in "xyz")
NAMES = ",".join(COLUMNS)
MAX_COORDINATE = 3.0  # [m] larger values are taken for millimetres
MIN_SEGMENT = 0.05  # [m] a shorter upper arm or forearm is a recording error


class SamplesFileError(InputError):
    """A samples file that cannot be fitted: the message names the file, the line and the column."""


@dataclass(frozen=True)
class ArmSamples:
    """Recorded arms in B [m]: (n, 3) arrays, and the file line each came from."""

    p_BS: np.ndarray
    p_BE: np.ndarray
    p_BR: np.ndarray
    lines: tuple

    @property
    def count(self) -> int:
        return len(self.lines)

    @property
    def upper_arm(self) -> float:
        """The median shoulder-elbow distance [m]."""
        return float(np.median(np.linalg.norm(self.p_BE - self.p_BS, axis=1)))

    @property
    def forearm(self) -> float:
        """The median elbow-wrist distance [m]."""
        return float(np.median(np.linalg.norm(self.p_BR - self.p_BE, axis=1)))


def read_samples(path, *, min_samples: int = 10) -> ArmSamples:
    """Read and check a samples file (see the module docstring).

    Raises:
        SamplesFileError: missing file, no header, unknown or missing columns, a line with the
            wrong number of fields, a value that is not a finite number, positions that look
            like millimetres, an arm whose elevation is undefined (straight, or a vertical
            shoulder-wrist line), segments shorter than 5 cm, or fewer than ``min_samples`` arms.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise SamplesFileError(f"samples file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SamplesFileError(f"cannot read samples file {path}: {exc}") from None
    rows = [
        (n, row)
        for n, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise SamplesFileError(f"{path}: no header line; the first line names the columns {NAMES}")
    head_line, head = rows[0]
    names = [c.strip().lower() for c in head]
    unknown = [c for c in names if c not in COLUMNS]
    if unknown:
        raise SamplesFileError(
            f"{path}:{head_line}: unknown column {unknown[0]!r}; the columns are {NAMES}"
            + (" (the first line is the header, not numbers)" if _number(unknown[0]) else "")
        )
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise SamplesFileError(f"{path}:{head_line}: missing column {missing[0]!r}; the columns are {NAMES}")
    if len(set(names)) != len(names):
        twice = next(c for c in names if names.count(c) > 1)
        raise SamplesFileError(f"{path}:{head_line}: column {twice!r} appears twice")
    order = [names.index(c) for c in COLUMNS]
    data, lines = [], []
    for n, row in rows[1:]:
        if len(row) != len(names):
            raise SamplesFileError(f"{path}:{n}: {len(row)} fields, the header names {len(names)}")
        values = []
        for i in order:
            cell = row[i].strip()
            try:
                v = float(cell)
            except ValueError:
                raise SamplesFileError(f"{path}:{n}: {names[i]} is not a number: {cell!r}") from None
            if not np.isfinite(v):
                raise SamplesFileError(f"{path}:{n}: {names[i]} is not finite: {cell!r}")
            if abs(v) > MAX_COORDINATE:
                raise SamplesFileError(
                    f"{path}:{n}: {names[i]} is {v:g} m; positions are in metres (millimetres? divide by 1e3)"
                )
            values.append(v)
        data.append(values)
        lines.append(n)
    if len(data) < min_samples:
        raise SamplesFileError(
            f"{path}: {len(data)} arm samples; fitting the second-order response surface needs at least "
            f"{min_samples}"
        )
    a = np.array(data).reshape(-1, 3, 3)
    p_BS, p_BE, p_BR = a[:, 0], a[:, 1], a[:, 2]
    for k, n in enumerate(lines):
        for name, (p, q) in (("upper arm", (p_BS[k], p_BE[k])), ("forearm", (p_BE[k], p_BR[k]))):
            d = float(np.linalg.norm(q - p))
            if d < MIN_SEGMENT:
                raise SamplesFileError(
                    f"{path}:{n}: the {name} is {d * 1000:.1f} mm long; a recorded arm's is at least "
                    f"{MIN_SEGMENT * 1000:.0f} mm"
                )
        try:
            elbow_elevation(p_BS[k], p_BE[k], p_BR[k], down=DOWN_B)
        except DegenerateArmError as exc:
            raise SamplesFileError(f"{path}:{n}: {exc}") from None
    return ArmSamples(p_BS, p_BE, p_BR, tuple(lines))


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
