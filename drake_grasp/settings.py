"""The one check every settings dataclass makes of its fields' kinds (PlanOptions, IKOptions,
MotionOptions): a wrong kind is an OptionsError naming the field, before any range check."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np

from .errors import OptionsError

MARGIN_MAX = 0.2  # [m] every margin (collision, table, object) lies in [0, MARGIN_MAX)


def check_types(options) -> None:
    """Raise OptionsError for a field of a settings dataclass whose value is not of its
    annotated kind: numbers are int or float (never bool or str) and finite, flags are bool,
    whole numbers are int, text is str; ``| None`` admits None. Nested settings are checked
    by their own classes."""
    hints = typing.get_type_hints(type(options))
    for f in dataclasses.fields(options):
        v = getattr(options, f.name)
        kind = hints[f.name]
        allows_none = type(None) in typing.get_args(kind)
        base = [a for a in typing.get_args(kind) if a is not type(None)] or [kind]
        base = base[0]
        where = f"{type(options).__name__}.{f.name}"
        if v is None and allows_none:
            continue
        if base is float:
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float | np.integer | np.floating)
                or not np.isfinite(v)
            ):
                raise OptionsError(f"{where} must be a finite number, got {v!r}")
        elif base is int:
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise OptionsError(f"{where} must be a whole number, got {v!r}")
        elif base is bool:
            if not isinstance(v, bool | np.bool_):
                raise OptionsError(f"{where} must be True or False, got {v!r}")
        elif base is str:
            if not isinstance(v, str):
                raise OptionsError(f"{where} must be a string, got {v!r}")
        elif dataclasses.is_dataclass(base) and not isinstance(v, base):
            raise OptionsError(f"{where} must be a {base.__name__}, got {type(v).__name__}")
