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
    second_look: bool = True  # when no planned couple is feasible, plan every axis group and line
    # In a scene with obstacles, when the best score exceeds this, the couples left out are
    # planned too (as the second look): obstacles often leave only poor postures to the
    # couples planned first. With full_looks, an arm without a closed form (whose SNOPT
    # program tries few rotations per couple) does so on an open table too. None: off.
    wider_look_score: float | None = 1.0
    # After the looks, what could still beat the best score by more than this (absolute and
    # relative): the couples left out are planned and planned couples are searched again on
    # the reference's fine grid, the best couple among them (docs/method.md, "What could still
    # beat the best"). None: off.
    closer_look: float | None = 0.01
    # False: on an open table, the best couple alone is searched again (faster for the UR
    # family, whose best posture the fast grid often misses there: docs/method.md).
    full_looks: bool = True
    # Couples the fast grid found no posture for, searched on the fine grid (when they could
    # beat the best): this many, then more while their searches' closed-form solves are
    # fewer than closer_look_work times those the plan made before (docs/method.md; both 0:
    # none). A search that finds nothing is the costly kind; the work budget lets a plan
    # whose couples mostly fail on the fast grid search further, in proportion to its size.
    closer_look_couples: int = 8
    closer_look_work: float = 4.0
    # When no couple is feasible after the looks: this many of the planned couples, the most
    # promising first, searched again on the reference's fine grid (docs/method.md, "The last
    # look"). 0: none.
    last_look_couples: int = 16
    # After the looks: every planned couple the fast search declared infeasible searched again
    # as the exhaustive reference searches it, so that no infeasible couple rests on the fast
    # grid alone (docs/method.md, "Proving infeasible"). Needs a closed form.
    prove_infeasible: bool = False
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
    # The reference: every fitting couple planned, each on a fine grid (drake_grasp.grasp_exhaustive).
    exhaustive: bool = False

    def __post_init__(self):
        check_types(self)
        if self.exhaustive != self.ik.exhaustive:  # one switch: the couples and the IK follow it
            both = self.exhaustive or self.ik.exhaustive
            object.__setattr__(self, "exhaustive", both)
            object.__setattr__(self, "ik", dataclasses.replace(self.ik, exhaustive=both))
        positive = ("alpha_step_deg", "beta_step_deg", "hand_clearance", "friction_coefficient", "density",
                    "human_upper_arm", "human_forearm")  # fmt: skip
        if self.closer_look is not None and not self.closer_look > 0:
            raise OptionsError(f"closer_look must be positive or None, got {self.closer_look!r}")
        if self.wider_look_score is not None and not self.wider_look_score >= 0:
            raise OptionsError(f"wider_look_score must be at least 0 or None, got {self.wider_look_score!r}")
        for name in positive:
            if not getattr(self, name) > 0:
                raise OptionsError(f"{name} must be positive, got {getattr(self, name)!r}")
        at_least = {"alternates": 1, "line_offsets": 0, "extra_axes": 0, "max_candidates": 1,
                    "block_size": 1, "motion_attempts": 1, "closer_look_couples": 0,
                    "closer_look_work": 0, "last_look_couples": 0}  # fmt: skip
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
