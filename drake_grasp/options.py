"""Every setting of a plan (docs/method.md gives the defaults' reasons)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from .errors import OptionsError
from .humans import check_name
from .ik import IKOptions
from .motion import MotionOptions
from .ranking import RankingOptions
from .settings import check_types

# The three margins, by their names in IKOptions and the plan's options (docs/method.md).
MARGINS = ("collision_margin", "table_margin", "object_margin")


@dataclass(frozen=True)
class PlanOptions:
    """Every setting of a plan. Lengths in metres, angles in degrees where the name says so."""

    voxel_pitch: float | None = None  # [m]; None: 1/40 of the largest extent in [1, 5] mm
    alpha_step_deg: float = 10.0
    beta_step_deg: float = 5.0
    perpendicular_tol_deg: float = 5.0
    refine_contacts: bool = True  # mesh-refined contacts; False: the paper's voxel exits
    hand_clearance: float = 0.005  # [m] kept free in the finger gap
    merge_angle_deg: float = 5.0
    strict: bool = False  # the paper's rule: perpendicular COM rays, and its two ranking criteria
    max_cone_deg: float | None = 5.0  # strict rule: reject couples this far off the mesh normals; None: off
    friction_coefficient: float = 0.5  # Coulomb mu of the antipodal rule (cone half-angle atan mu)
    line_offsets: int = 2  # antipodal rule: lines beside each COM line, on each side
    line_offset_step: float | None = None  # [m] between those lines; None: two voxel pitches
    alternates: int = 4  # lines of one axis group tried when the hand cannot be placed
    extra_axes: int | None = 16  # antipodal rule: axis groups beyond the near-perpendicular ones; None: all
    # The search (docs/method.md, "The search"): a best-first branch and bound over the
    # couples, stopped when nothing left open could beat the best score by more than gap
    # (relative and absolute; 0: the best on the fine grid). budget: fine-grid searches at
    # most (about 0.1 s each), None: no limit. certify: every couple the fast grid declares
    # infeasible is searched on the fine grid too, whatever the budget.
    gap: float = 0.01
    budget: int | None = 32
    certify: bool = False
    density: float = 500.0  # [kg/m^3] of the object, for its weight (gravity torque)
    human: str = "soechting-dark"  # a registered human model, or a fitted model's file
    human_upper_arm: float = 0.30  # [m]
    human_forearm: float = 0.30  # [m]
    ik: IKOptions = field(default_factory=IKOptions)
    ranking: RankingOptions = field(default_factory=RankingOptions)
    max_candidates: int | None = None  # plan only N axis groups, evenly spread over them
    plan_motion: bool = True  # also plan the reaching motion to the best grasp
    motion: MotionOptions = field(default_factory=MotionOptions)
    motion_attempts: int = 8  # candidates tried, best first, before giving up on a motion
    elevation_range: bool = True  # report the elbow elevations the arm reaches at the chosen grasp
    progress: bool = False  # tqdm bar over candidates
    block_size: int = 8  # candidates per block: warm starts stay within a block

    def __post_init__(self):
        check_types(self)
        positive = ("alpha_step_deg", "beta_step_deg", "hand_clearance", "friction_coefficient", "density",
                    "human_upper_arm", "human_forearm")  # fmt: skip
        if not 0 <= self.gap < 1:
            raise OptionsError(f"gap must be in [0, 1), got {self.gap!r}")
        for name in positive:
            if not getattr(self, name) > 0:
                raise OptionsError(f"{name} must be positive, got {getattr(self, name)!r}")
        at_least = {"alternates": 1, "line_offsets": 0, "extra_axes": 0, "max_candidates": 1,
                    "block_size": 1, "motion_attempts": 1, "budget": 0}  # fmt: skip
        for name, low in at_least.items():
            v = getattr(self, name)
            if v is not None and v < low:
                raise OptionsError(f"{name} must be at least {low}, got {v}")
        if not 0 <= self.perpendicular_tol_deg < 90:
            raise OptionsError(f"perpendicular_tol_deg must be in [0, 90), got {self.perpendicular_tol_deg}")
        check_name(self.human)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("progress")
        return d

    def with_margins(self, margins: dict) -> PlanOptions:
        """These options with the margins given by name (``collision_margin``,
        ``table_margin``, ``object_margin`` [m]; docs/method.md, "Margins") replaced; the
        reaching motion keeps the collision margin the IK keeps."""
        unknown = set(margins) - set(MARGINS)
        if unknown:
            raise OptionsError(f"unknown margins {sorted(unknown)}; margins are {', '.join(MARGINS)}")
        if not margins:
            return self
        motion = self.motion
        if "collision_margin" in margins:
            motion = dataclasses.replace(motion, margin=margins["collision_margin"])
        return dataclasses.replace(self, ik=dataclasses.replace(self.ik, **margins), motion=motion)

    @classmethod
    def from_dict(cls, d: dict) -> PlanOptions:
        d = dict(d)
        ik = IKOptions(**d.pop("ik", {}))
        ranking = RankingOptions(**d.pop("ranking", {}))
        motion = MotionOptions(**d.pop("motion", {}))
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(ik=ik, ranking=ranking, motion=motion, **{k: v for k, v in d.items() if k in known})
