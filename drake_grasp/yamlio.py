"""Reading YAML files into typed objects with errors that name the file, line and key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from .errors import InputError

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser where it is built in
_SCALARS = yaml.constructor.SafeConstructor()


class Reader:
    error: type = InputError  # what fail() raises; subclasses set their own

    def __init__(self, path: Path):
        self.path = Path(path)

    def fail(self, node, msg):
        line = f":{node.start_mark.line + 1}" if node is not None else ""
        raise self.error(f"{self.path}{line}: {msg}")

    def compose(self, what: str):
        """The file's YAML node tree (with line marks); errors name the file and line."""
        if not self.path.is_file():
            raise self.error(f"{what} not found: {self.path}")
        try:
            root = yaml.compose(self.path.read_text(encoding="utf-8"), Loader=_LOADER)
        except UnicodeDecodeError as exc:
            where = f"{exc.reason} at byte {exc.start}"
            raise self.error(f"{self.path}: {what} is not UTF-8 text: {where}") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = f":{mark.line + 1}" if mark is not None else ""
            raise self.error(f"{self.path}{line}: not valid YAML: {getattr(exc, 'problem', exc)}") from exc
        if root is None:
            raise self.error(f"{self.path}: {what} is empty")
        return root

    def mapping(self, node, where, allowed, required=()):
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, f"{where} must be a mapping of keys to values")
        out = {}
        for k, v in node.value:
            key = k.value
            if key not in allowed:
                self.fail(k, f"unknown key '{key}' in {where}; allowed: {', '.join(allowed)}")
            if key in out:
                self.fail(k, f"key '{key}' given twice in {where}")
            out[key] = v
        for r in required:
            if r not in out:
                self.fail(node, f"{where} needs the key '{r}'")
        return out

    def number(self, node, where, *, positive=False):
        if not isinstance(node, yaml.ScalarNode):
            self.fail(node, f"{where} must be a number")
        try:
            value = _SCALARS.construct_object(node)
            if isinstance(value, bool):  # YAML's true and false are not 1 and 0
                raise TypeError
            v = float(value)
        except (TypeError, ValueError, yaml.YAMLError):
            self.fail(node, f"{where} must be a number, got '{node.value}'")
        if not np.isfinite(v) or (positive and v <= 0):
            self.fail(
                node, f"{where} must be a {'positive ' if positive else ''}finite number, got {node.value}"
            )
        return v

    def whole(self, node, where, *, minimum=0):
        """A whole number at least ``minimum``."""
        v = self.number(node, where)
        if v != int(v) or v < minimum:
            self.fail(node, f"{where} must be a whole number >= {minimum}, got {node.value}")
        return int(v)

    def vector(self, node, where, n, *, positive=False):
        if not isinstance(node, yaml.SequenceNode) or len(node.value) != n:
            self.fail(node, f"{where} must be a list of {n} numbers")
        return tuple(self.number(v, f"{where}[{i}]", positive=positive) for i, v in enumerate(node.value))

    def pose(self, m: dict, where: str):
        """X from the keys ``xyz`` [m] and ``rpy_deg`` [deg] of a mapping (each 0 if absent)."""
        from pydrake.math import RigidTransform, RollPitchYaw

        xyz = self.vector(m["xyz"], f"{where}.xyz", 3) if "xyz" in m else (0.0, 0.0, 0.0)
        rpy = self.vector(m["rpy_deg"], f"{where}.rpy_deg", 3) if "rpy_deg" in m else (0.0, 0.0, 0.0)
        return RigidTransform(RollPitchYaw(np.radians(rpy)), np.array(xyz))

    def text(self, node, where):
        if not isinstance(node, yaml.ScalarNode) or not node.value:
            self.fail(node, f"{where} must be a non-empty string")
        return node.value

    def file(self, node, where):
        p = Path(self.text(node, where))
        if not p.is_absolute():
            p = self.path.parent / p
        if not p.is_file():
            self.fail(node, f"{where}: file not found: {p}")
        return p.resolve()
