"""The reaching motion as a result: timed samples, their checks, the elevations along it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .human import Likeness


def _likeness(d):
    return None if d is None else Likeness.from_dict(d)


@dataclass(frozen=True)
class Motion:
    """A timed, densely sampled joint trajectory with its elbow elevation response."""

    t: np.ndarray  # (n,) [s]
    q: np.ndarray  # (n, dof) [rad], robot joint order
    elbow_elevation_deg: np.ndarray  # (n,) robot, unsigned (NaN where undefined)
    elbow_elevation_signed_deg: np.ndarray
    human_elbow_elevation_deg: np.ndarray  # (n,) human model for the current wrist
    pregrasp_index: int  # sample at the pre-grasp
    q_pregrasp: np.ndarray
    max_joint_step_deg: float
    max_point_step: float  # [m] bound on any arm point's motion between samples
    min_clearance: float  # [m] over every sample
    closest_pair: tuple | None
    approach_deviation: float  # [m] largest distance of the pinch point from the straight line
    velocity_limit: np.ndarray  # [rad/s] used
    acceleration_limit: np.ndarray  # [rad/s^2] used
    pregrasp_distance: float = 0.10  # [m] the back-off used (shorter than asked when blocked)
    shortened_because: str | None = None  # why the back-off is shorter than asked
    human_elbow_elevation_signed_deg: np.ndarray | None = None  # (n,) human model, signed
    human_likeness: Likeness | None = None  # RMS and worst difference along the samples
    start: str = "home"  # "home", or "human home": the home with its elbow turned to the human's
    start_why: str | None = None  # why the human home was not used, when it was asked for

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def to_dict(self) -> dict:
        def clean(a):
            return [None if not np.isfinite(v) else float(v) for v in a]

        return {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "elbow_elevation_deg": clean(self.elbow_elevation_deg),
            "elbow_elevation_signed_deg": clean(self.elbow_elevation_signed_deg),
            "human_elbow_elevation_deg": clean(self.human_elbow_elevation_deg),
            "pregrasp_index": self.pregrasp_index,
            "q_pregrasp": self.q_pregrasp.tolist(),
            "duration_s": self.duration,
            "checks": {
                "max_joint_step_deg": self.max_joint_step_deg,
                "max_point_step": self.max_point_step,
                "min_clearance": self.min_clearance,
                "closest_pair": list(self.closest_pair) if self.closest_pair else None,
                "approach_deviation": self.approach_deviation,
            },
            "velocity_limit": self.velocity_limit.tolist(),
            "acceleration_limit": self.acceleration_limit.tolist(),
            "pregrasp_distance": self.pregrasp_distance,
            "shortened_because": self.shortened_because,
            "human_elbow_elevation_signed_deg": None
            if self.human_elbow_elevation_signed_deg is None
            else clean(self.human_elbow_elevation_signed_deg),
            "human_likeness": None if self.human_likeness is None else self.human_likeness.to_dict(),
            "start": self.start,
            "start_why": self.start_why,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Motion:
        def arr(v):
            return np.array([np.nan if x is None else x for x in v], float)

        c = d["checks"]
        return cls(
            t=np.asarray(d["t"], float),
            q=np.asarray(d["q"], float),
            elbow_elevation_deg=arr(d["elbow_elevation_deg"]),
            elbow_elevation_signed_deg=arr(d["elbow_elevation_signed_deg"]),
            human_elbow_elevation_deg=arr(d["human_elbow_elevation_deg"]),
            pregrasp_index=int(d["pregrasp_index"]),
            q_pregrasp=np.asarray(d["q_pregrasp"], float),
            max_joint_step_deg=c["max_joint_step_deg"],
            max_point_step=c["max_point_step"],
            min_clearance=c["min_clearance"],
            closest_pair=tuple(c["closest_pair"]) if c["closest_pair"] else None,
            approach_deviation=c["approach_deviation"],
            velocity_limit=np.asarray(d["velocity_limit"], float),
            acceleration_limit=np.asarray(d["acceleration_limit"], float),
            pregrasp_distance=float(d.get("pregrasp_distance", 0.10)),
            shortened_because=d.get("shortened_because"),
            human_elbow_elevation_signed_deg=None
            if d.get("human_elbow_elevation_signed_deg") is None
            else arr(d["human_elbow_elevation_signed_deg"]),
            human_likeness=_likeness(d.get("human_likeness")),
            start=d.get("start", "home"),
            start_why=d.get("start_why"),
        )
