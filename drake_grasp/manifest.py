"""Batch manifests: rows of objects, poses or seeded orientations, robots, scenes and options,
read from CSV or YAML into typed rows, one per plan.

A YAML manifest (paths relative to the file; a list of rows, or ``defaults`` and ``rows``)::

    defaults: {robot: humanoid_right, motion: false}
    rows:
      - {id: box, object: ../objects/box.obj, orientations: 50, seed: 0}
      - {object: ../objects/bottle.obj, rpy_deg: [0, 90, 0], robot: panda, margin: 0.005}
      - {scene: ../scenes/shelf.yaml, orientations: 8}

A CSV manifest has the same keys as its header; empty cells are unset, and ``xyz`` and
``rpy_deg`` are three numbers separated by spaces::

    id,object,scale,rpy_deg,orientations,robot
    part,parts/part.stl,0.001,,20,ur5e
    box-up,../objects/box.obj,,0 90 0,,

A row with ``orientations: N`` stands for N rows, ``ID-000`` to ``ID-(N-1)``, at rotations
uniform on SO(3) drawn from ``seed`` (default 0): rows with the same seed and N get the same
orientations, so that robots or options are compared on the same poses. A row's id defaults
to the object's (or scene's) file name, with the robot's name when one is given.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .errors import InputError
from .settings import MARGIN_MAX
from .yamlio import Reader

KEYS = ("id", "object", "scene", "scale", "xyz", "rpy_deg", "orientations", "seed", "robot", "motion",
        "margin", "table_margin", "object_margin", "pitch", "mu", "density", "rule", "strict",
        "body")  # fmt: skip
NUMBERS = {"scale": True, "margin": True, "table_margin": False, "object_margin": False, "pitch": True,
           "mu": True, "density": True}  # fmt: skip
RULES = ("score", "lexicographic")
ID_CHARS = re.compile(r"[A-Za-z0-9._-]+")
MAX_ORIENTATIONS = 100_000


class ManifestError(InputError):
    """A manifest that cannot be used: the message names the file, the line and the key."""


@dataclass(frozen=True)
class Row:
    """One plan of a batch: what to plan, where, with which robot and options."""

    id: str
    object: Path | None = None  # a mesh; or
    scene: Path | None = None  # a scene file (its target, obstacles, table and robot)
    scale: float = 1.0
    xyz: tuple | None = None  # [m]; None: resting on the table at the workspace spot
    rpy_deg: tuple | None = None  # [deg]; None: (0, 0, 0), or a scene's own target rotation
    orientation: int | None = None  # which of its manifest row's seeded orientations
    robot: str | None = None  # a shipped robot's name or a robot file; None: the default
    motion: bool = True  # also plan the reaching motion
    margin: float | None = None  # [m] collision margin
    table_margin: float | None = None  # [m]
    object_margin: float | None = None  # [m] from the grasped object (all but the pads)
    pitch: float | None = None  # [m] voxel pitch
    mu: float | None = None  # friction coefficient
    density: float | None = None  # [kg/m^3]
    rule: str = "score"
    strict: bool = False
    body: int | None = None
    line: int | None = dataclasses.field(default=None, compare=False)  # where the manifest defines it

    @property
    def source(self) -> Path:
        return self.object if self.object is not None else self.scene

    @property
    def robot_name(self) -> str:
        """The robot as the results table names it."""
        if self.robot is None:
            return "humanoid_right" if self.object is not None else "(scene)"
        return Path(self.robot).stem if str(self.robot).endswith((".yaml", ".yml")) else self.robot

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("line")
        for k in ("object", "scene"):
            d[k] = None if d[k] is None else str(d[k])
        for k in ("xyz", "rpy_deg"):
            d[k] = None if d[k] is None else list(d[k])
        return d

    def key(self) -> str:
        """What the row's plan depends on: every field and the content of its input file (a
        finished row whose key is unchanged is not planned again)."""
        text = repr(sorted(self.to_dict().items())) + _digest(self.source)
        if self.robot and str(self.robot).endswith((".yaml", ".yml")):
            text += _digest(Path(self.robot))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


_DIGESTS: dict = {}


def _digest(path: Path) -> str:
    """The SHA-256 of a file's bytes (once per path, size and time); missing: ''."""
    try:
        st = path.stat()
    except OSError:
        return ""
    stamp = (str(path), st.st_size, st.st_mtime_ns)
    if stamp not in _DIGESTS:
        _DIGESTS[stamp] = hashlib.sha256(path.read_bytes()).hexdigest()
    return _DIGESTS[stamp]


def orientations(n: int, seed: int = 0) -> list:
    """``n`` rotations uniform on SO(3) from ``seed``, as roll-pitch-yaw [deg] (R = Rz(yaw)
    Ry(pitch) Rx(roll), Drake's RollPitchYaw) rounded to 0.01 deg."""
    from scipy.spatial.transform import Rotation

    rpy = Rotation.random(n, np.random.default_rng(seed)).as_euler("xyz", degrees=True)
    return [tuple(round(float(a), 2) + 0.0 for a in r) for r in rpy]


# -- reading ---------------------------------------------------------------------------------
class _Fields:
    """Checks one manifest row's values, whatever the file format: ``fail(key, message)``
    raises the error naming the file, the line and the key."""

    def __init__(self, path: Path, line: int | None, name: str | None = None):
        self.path, self.line, self.name = path, line, name or str(path)

    def fail(self, key, msg):
        where = f"{self.name}:{self.line}" if self.line else self.name
        raise ManifestError(f"{where}: {key}: {msg}" if key else f"{where}: {msg}")

    def number(self, key, v, *, positive=False):
        try:
            if isinstance(v, bool):  # YAML's true and false are not 1 and 0
                raise TypeError
            x = float(v)
        except (TypeError, ValueError):
            self.fail(key, f"must be a number, got {v!r}")
        if not np.isfinite(x) or (positive and x <= 0) or x < 0:
            self.fail(key, f"must be a {'positive' if positive else 'non-negative'} finite number, got {v!r}")
        return x

    def integer(self, key, v, *, least=0):
        try:
            x = int(v) if float(v) == int(float(v)) else None
        except (TypeError, ValueError, OverflowError):
            x = None
        if x is None or x < least:
            self.fail(key, f"must be a whole number of at least {least}, got {v!r}")
        return x

    def vector(self, key, v):
        items = v.replace(",", " ").split() if isinstance(v, str) else v
        if not isinstance(items, list | tuple) or len(items) != 3:
            self.fail(key, f"must be 3 numbers, got {v!r}")
        out = []
        for x in items:
            try:
                out.append(float(x))
            except (TypeError, ValueError):
                self.fail(key, f"must be 3 numbers, got {v!r}")
        if not np.all(np.isfinite(out)):
            self.fail(key, f"has NaN or infinite values: {v!r}")
        return tuple(out)

    def flag(self, key, v):
        if isinstance(v, bool):
            return v
        word = str(v).strip().lower()
        if word in ("true", "yes", "1", "on"):
            return True
        if word in ("false", "no", "0", "off"):
            return False
        self.fail(key, f"must be true or false, got {v!r}")

    def file(self, key, v):
        p = Path(str(v)).expanduser()
        p = p if p.is_absolute() else self.path.parent / p
        if not p.is_file():
            self.fail(key, f"file not found: {p}")
        return p.resolve()


def _rows(values: dict, f: _Fields) -> list:
    """The rows one manifest entry stands for (several with ``orientations``)."""
    unknown = [k for k in values if k not in KEYS]
    if unknown:
        f.fail(unknown[0], f"unknown key; allowed: {', '.join(KEYS)}")
    v = {k: x for k, x in values.items() if x is not None and x != ""}
    if ("object" in v) == ("scene" in v):
        f.fail(None, "give exactly one of 'object' (a mesh) and 'scene' (a scene file)")
    kw = {}
    if "object" in v:
        kw["object"] = f.file("object", v["object"])
    else:
        kw["scene"] = f.file("scene", v["scene"])
        for k in ("xyz", "scale", "body"):
            if k in v:
                f.fail(k, f"does not apply to a scene row; set the scene's target.{k} instead")
    for k, positive in NUMBERS.items():
        if k in v:
            kw[k] = f.number(k, v[k], positive=positive)
    for k in ("margin", "table_margin", "object_margin"):
        if k in kw and not kw[k] < MARGIN_MAX:
            f.fail(k, f"must be below {MARGIN_MAX:g} m, got {v[k]!r}")
    for k in ("xyz", "rpy_deg"):
        if k in v:
            kw[k] = f.vector(k, v[k])
    for k in ("motion", "strict"):
        if k in v:
            kw[k] = f.flag(k, v[k])
    if "body" in v:
        kw["body"] = f.integer("body", v["body"])
    if "rule" in v:
        if v["rule"] not in RULES:
            f.fail("rule", f"must be one of {', '.join(RULES)}, got {v['rule']!r}")
        kw["rule"] = v["rule"]
    if "robot" in v:
        robot = str(v["robot"])
        kw["robot"] = str(f.file("robot", robot)) if robot.endswith((".yaml", ".yml")) else robot
    if "id" in v:
        rid = str(v["id"])
        if not ID_CHARS.fullmatch(rid):
            f.fail("id", f"may hold only letters, digits, '.', '_' and '-', got {rid!r}")
    else:
        rid = Path(str(v.get("object") or v.get("scene"))).stem
        if "robot" in kw:
            rid += "-" + Path(kw["robot"]).stem
        rid = re.sub(r"[^A-Za-z0-9._-]", "_", rid)
    row = Row(id=rid, line=f.line, **kw)
    if "orientations" not in v:
        if "seed" in v:
            f.fail("seed", "applies only with 'orientations'")
        return [row]
    if "rpy_deg" in v:
        f.fail("orientations", "give either rpy_deg or orientations, not both")
    n = f.integer("orientations", v["orientations"], least=1)
    if n > MAX_ORIENTATIONS:
        f.fail("orientations", f"at most {MAX_ORIENTATIONS}, got {n}")
    seed = f.integer("seed", v.get("seed", 0))
    width = max(3, len(str(n - 1)))
    return [
        dataclasses.replace(row, id=f"{rid}-{k:0{width}d}", rpy_deg=rpy, orientation=k)
        for k, rpy in enumerate(orientations(n, seed))
    ]


def _from_yaml(path: Path, base: dict) -> list:
    r = Reader(path)
    r.error = ManifestError
    root = r.compose("the manifest")
    defaults = dict(base)
    if isinstance(root, yaml.MappingNode):
        top = r.mapping(root, "the manifest", ("defaults", "rows"), ("rows",))
        if "defaults" in top:
            node = top["defaults"]
            defaults.update(_plain(r, node, "defaults"))
            if "id" in defaults:
                r.fail(node, "defaults may not hold 'id': every row has its own")
        root = top["rows"]
    if not isinstance(root, yaml.SequenceNode) or not root.value:
        r.fail(root, "the manifest must be a non-empty list of rows (mappings)")
    out = []
    for i, node in enumerate(root.value):
        values = {**defaults, **_plain(r, node, f"rows[{i}]")}
        out += _rows(values, _Fields(path, node.start_mark.line + 1))
    return out


def _plain(r: Reader, node, where: str) -> dict:
    """A mapping node's keys and plain Python values."""
    if not isinstance(node, yaml.MappingNode):
        r.fail(node, f"{where} must be a mapping of keys to values")
    out = {}
    for k, v in node.value:
        if k.value in out:
            r.fail(k, f"key '{k.value}' given twice in {where}")
        out[k.value] = yaml.safe_load(yaml.serialize(v))
    return out


def _from_csv(path: Path, base: dict) -> list:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ManifestError(f"{path}: not a UTF-8 text file") from exc
    reader = csv.DictReader(text.splitlines(keepends=True))
    header = [h.strip() for h in (reader.fieldnames or [])]
    if not header:
        raise ManifestError(f"{path}: the manifest is empty")
    unknown = [h for h in header if h not in KEYS]
    if unknown:
        raise ManifestError(f"{path}:1: unknown column '{unknown[0]}'; allowed: {', '.join(KEYS)}")
    out = []
    for values in reader:
        if None in values:
            raise ManifestError(f"{path}:{reader.line_num}: more cells than the header's {len(header)}")
        cells = {h.strip(): (c or "").strip() for h, c in values.items()}
        if any(cells.values()):
            given = {k: c for k, c in cells.items() if c}
            out += _rows({**base, **given}, _Fields(path, reader.line_num))
    if not out:
        raise ManifestError(f"{path}: the manifest holds no rows")
    return out


def load_manifest(path, *, defaults: dict | None = None) -> tuple:
    """The rows of a CSV (``.csv``) or YAML (``.yaml``, ``.yml``) manifest, orientations
    expanded, ids checked unique. ``defaults``: values (manifest keys) for the rows that set
    none, under the manifest's own ``defaults``.

    Raises:
        ManifestError: a missing file, unknown keys, bad values, missing input files, or two
            rows with one id; the message names the file and the line.
    """
    path = Path(path)
    if not path.is_file():
        raise ManifestError(f"manifest not found: {path}")
    suffix = path.suffix.lower()
    base = dict(defaults or {})
    if suffix == ".csv":
        rows = _from_csv(path, base)
    elif suffix in (".yaml", ".yml"):
        rows = _from_yaml(path, base)
    else:
        raise ManifestError(f"{path}: a manifest is a .csv or .yaml file, got '{path.suffix}'")
    return check_unique(rows, path)


def check_unique(rows: list, path) -> tuple:
    seen = {}
    for row in rows:
        if row.id in seen:
            raise ManifestError(
                f"{path}:{row.line}: row id '{row.id}' is also the id of the row on line "
                f"{seen[row.id]}; give one of them an 'id'"
            )
        seen[row.id] = row.line
    return tuple(rows)


def make_rows(values: dict, *, name: str = "the command line") -> tuple:
    """The rows of one manifest entry given as a mapping of manifest keys (relative paths
    from the current folder), orientations expanded; errors name ``name``."""
    return check_unique(_rows(dict(values), _Fields(Path.cwd() / "-", None, name)), name)
