"""Where things are: the repository and its models, the cache, paths in plan files."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent
MODELS_DIR = REPO_ROOT / "models"


def cache_dir() -> Path:
    """Where derived files are kept between runs: ``$DRAKE_GRASP_CACHE``, else the XDG cache
    folder's ``drake-grasp`` (convex decompositions, converted meshes, prepared models)."""
    if os.environ.get("DRAKE_GRASP_CACHE"):
        return Path(os.environ["DRAKE_GRASP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "drake-grasp"


def resolve_path(path: str | os.PathLike) -> Path:
    """A path from a plan: relative ones are relative to the repository root."""
    p = Path(path)
    return p if p.is_absolute() else REPO_ROOT / p


def relative_to_repo(path: str | os.PathLike) -> str:
    """The path relative to the repository root when it lies inside it, else absolute."""
    p = Path(path).resolve()
    try:
        return p.relative_to(REPO_ROOT).as_posix()
    except ValueError:
        return str(p)
