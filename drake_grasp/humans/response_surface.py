"""Kim, Kim and Park's form (IROS 2006): the elbow elevation as a second-order polynomial
of the hand's position in B (and, optionally, orientation features), fitted by least
squares to recorded arms, and saved to and read from a JSON file."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..elbow import elbow_elevation
from ..errors import OptionsError
from ..outputs import HUMAN_FORMAT as FORMAT
from ..outputs import write_text
from . import DOWN_B, register_loader


def _quadratic_features(u: np.ndarray) -> np.ndarray:
    """[1, u, upper triangle of u u^T] for each row of u (n, k)."""
    u = np.atleast_2d(u)
    iu = np.triu_indices(u.shape[1])
    quad = (u[:, :, None] * u[:, None, :])[:, iu[0], iu[1]]
    return np.hstack([np.ones((len(u), 1)), u, quad])


@dataclass(frozen=True)
class ResponseSurface:
    """``elevation = features(p_BR) . coef`` with quadratic features of the wrist position.

    ``lo``/``hi`` bound the fitted wrist positions relative to the shoulder (the fitted
    range); ``side`` is the arm the samples came from (a model used on the other side is
    mirrored); ``arm_length`` the recorded person's upper arm plus forearm [m] (the median of
    the samples), to which a robot's wrist is scaled."""

    coef: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    side: str = "right"
    uses_orientation: bool = False
    rms_deg: float = 0.0  # residual of the fit
    arm_length: float | None = None  # [m] upper arm + forearm of the recorded person
    samples: int = 0  # how many arms it was fitted on

    @classmethod
    def fit(cls, p_BS, p_BE, p_BR, orientation=None, *, side: str = "right") -> ResponseSurface:
        """Fit from samples (n, 3) of shoulder, elbow and wrist in B; ``orientation`` (n, k)."""
        p_BS, p_BE, p_BR = (np.atleast_2d(np.asarray(a, float)) for a in (p_BS, p_BE, p_BR))
        if not (p_BS.shape == p_BE.shape == p_BR.shape and p_BS.shape[1:] == (3,)):
            raise OptionsError("shoulder, elbow and wrist samples must be (n, 3) arrays of one length")
        gamma = np.array(
            [elbow_elevation(s, e, w, down=DOWN_B).signed for s, e, w in zip(p_BS, p_BE, p_BR, strict=True)]
        )
        u = p_BR - p_BS
        if orientation is not None:
            u = np.hstack([u, np.atleast_2d(np.asarray(orientation, float))])
        x = _quadratic_features(u)
        if len(x) < x.shape[1]:
            raise OptionsError(f"need at least {x.shape[1]} samples to fit, got {len(x)}")
        coef, *_ = np.linalg.lstsq(x, gamma, rcond=None)
        rms = float(np.degrees(np.sqrt(np.mean((x @ coef - gamma) ** 2))))
        w = p_BR - p_BS
        length = float(
            np.median(np.linalg.norm(p_BE - p_BS, axis=1)) + np.median(np.linalg.norm(p_BR - p_BE, axis=1))
        )
        return cls(coef, w.min(axis=0), w.max(axis=0), side, orientation is not None, rms, length, len(x))

    def elevation(self, p_BR, orientation=None) -> float:
        u = np.asarray(p_BR, float)
        if self.uses_orientation:
            if orientation is None:
                raise OptionsError("this response surface was fitted with orientation features")
            u = np.concatenate([u, np.asarray(orientation, float)])
        return float((_quadratic_features(u) @ self.coef)[0])

    def extrapolating(self, p_BR) -> bool:
        p = np.asarray(p_BR, float)
        return bool(np.any(p < self.lo) or np.any(p > self.hi))

    def mirrored(self) -> ResponseSurface:
        """The same model for the other arm: x mirrored in, the elevation negated out."""
        if self.uses_orientation:
            raise OptionsError("a response surface with orientation features cannot be mirrored")
        return _Mirrored(self)

    def save(self, path) -> Path:
        path = Path(path)
        data = {
            "format": FORMAT,
            "model": "response_surface",
            "side": self.side,
            "uses_orientation": self.uses_orientation,
            "coef": self.coef.tolist(),
            "lo": self.lo.tolist(),
            "hi": self.hi.tolist(),
            "rms_deg": self.rms_deg,
            "arm_length": self.arm_length,
            "samples": self.samples,
        }
        return write_text(path, json.dumps(data, indent=1))

    @classmethod
    def load(cls, path) -> ResponseSurface:
        path = Path(path)
        try:
            d = json.loads(path.read_text())
            if d.get("format") != FORMAT or d.get("model") != "response_surface":
                raise ValueError("not a drake-grasp response surface")
            return cls(
                np.asarray(d["coef"], float),
                np.asarray(d["lo"], float),
                np.asarray(d["hi"], float),
                d.get("side", "right"),
                bool(d.get("uses_orientation", False)),
                float(d.get("rms_deg", 0.0)),
                None if d.get("arm_length") is None else float(d["arm_length"]),
                int(d.get("samples", 0)),
            )
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise OptionsError(f"cannot read a human model from {path}: {exc}") from exc


@dataclass(frozen=True)
class _Mirrored:
    model: ResponseSurface

    @property
    def arm_length(self):
        return self.model.arm_length

    def elevation(self, p_BR) -> float:
        return -self.model.elevation(np.asarray(p_BR, float) * [-1.0, 1.0, 1.0])

    def extrapolating(self, p_BR) -> bool:
        return self.model.extrapolating(np.asarray(p_BR, float) * [-1.0, 1.0, 1.0])


@register_loader(".json")
def _load(path, *, side):
    model = ResponseSurface.load(path)
    return model if model.side == side else model.mirrored()
