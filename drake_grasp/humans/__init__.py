"""Human elbow elevation models: the elbow a person would show for a wrist target
(docs/method.md, "Human model").

A model maps a wrist target ``p_BR`` in the body frame B (at the shoulder: x lateral, to
the right for a right arm, y forward, z up), at human size, to a signed elbow elevation
[rad] as :func:`drake_grasp.elbow.elbow_elevation` defines it. Each model lives in a module
of this package and registers itself by name with :func:`register`; a fitted model is read
from its file by the loader registered for the file's suffix. :func:`human_model` makes one
by name or from a file; :class:`HumanReference` scales the robot's wrist to human size.

Adding a model is one module here (found and imported by this package) and its test.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from ..errors import OptionsError

DOWN_B = np.array([0.0, 0.0, -1.0])


class HumanModel(Protocol):
    """Anything that predicts a person's elbow elevation for a wrist target in B."""

    def elevation(self, p_BR: np.ndarray) -> float:
        """Signed elbow elevation [rad] for the wrist target p_BR [m] (human size)."""

    def extrapolating(self, p_BR: np.ndarray) -> bool:
        """Whether p_BR lies outside the range the model was fitted on."""


def elevations(model, p_BR: np.ndarray) -> np.ndarray:
    """The model's signed elevations (M,) [rad] for targets (M, 3): its own batched
    ``elevations`` when it has one, else point by point; NaN where undefined."""
    P = np.atleast_2d(np.asarray(p_BR, float))
    batch = getattr(model, "elevations", None)
    if batch is not None:
        return np.asarray(batch(P), float)
    out = np.full(len(P), np.nan)
    for i, p in enumerate(P):
        try:
            out[i] = model.elevation(p)
        except ArithmeticError:
            pass
    return out


_FACTORIES: dict = {}  # name -> factory(side=, upper_arm=, forearm=) -> HumanModel
_LOADERS: dict = {}  # file suffix -> loader(path, side=) -> HumanModel


def register(name: str):
    """Decorator: register a factory ``f(*, side, upper_arm, forearm)`` under ``name``."""

    def wrap(factory):
        _FACTORIES[name] = factory
        return factory

    return wrap


def register_loader(suffix: str):
    """Decorator: register ``f(path, *, side)`` to read fitted models from files ending so."""

    def wrap(loader):
        _LOADERS[suffix] = loader
        return loader

    return wrap


def names() -> tuple:
    """The registered model names."""
    return tuple(sorted(_FACTORIES))


def human_model(name: str, *, side: str = "right", upper_arm: float = 0.30, forearm: float = 0.30):
    """The model registered as ``name``, or read from a fitted file (by its suffix).

    Raises:
        OptionsError: unknown name, missing or unreadable file.
    """
    if not isinstance(name, str):
        raise OptionsError(f"a human model is named by a string, got {name!r}")
    if side not in ("right", "left"):
        raise OptionsError(f"side must be 'right' or 'left', got {side!r}")
    if name in _FACTORIES:
        return _FACTORIES[name](side=side, upper_arm=upper_arm, forearm=forearm)
    suffix = Path(name).suffix.lower()
    if suffix in _LOADERS:
        if not Path(name).is_file():
            raise OptionsError(f"human model file not found: {name}")
        return _LOADERS[suffix](Path(name), side=side)
    raise OptionsError(
        f"unknown human model {name!r}; choose from {', '.join(names())}, or a fitted model file "
        f"({', '.join(sorted(_LOADERS))}) written by 'drake-grasp fit-human'"
    )


def check_name(name: str) -> None:
    """Raise OptionsError unless ``name`` is a registered model or a loadable file's path."""
    if isinstance(name, str) and (name in _FACTORIES or Path(name).suffix.lower() in _LOADERS):
        return
    human_model(name)


@dataclass(frozen=True)
class HumanReference:
    """A human model applied to a robot: the robot's wrist target scaled to human size.

    ``robot_arm_length`` and ``human_arm_length`` are shoulder-to-wrist lengths (upper arm +
    forearm) [m].
    """

    model: object
    robot_arm_length: float
    human_arm_length: float = 0.60

    @property
    def scale(self) -> float:
        return self.human_arm_length / self.robot_arm_length

    def elevation(self, p_BR_robot) -> float:
        """Predicted signed elevation [rad] for the robot's wrist at p_BR_robot [m]."""
        return float(self.model.elevation(self.scale * np.asarray(p_BR_robot, float)))

    def elevations(self, p_BR_robot: np.ndarray) -> np.ndarray:
        """Predicted signed elevations (M,) [rad] for robot wrists (M, 3); NaN where undefined."""
        return elevations(self.model, self.scale * np.asarray(p_BR_robot, float))

    def extrapolating(self, p_BR_robot) -> bool:
        check = getattr(self.model, "extrapolating", None)
        return bool(check(self.scale * np.asarray(p_BR_robot, float))) if check else False


for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")
