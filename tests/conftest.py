from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
OBJECTS = REPO / "models" / "objects"
SHIPPED = ("bottle", "box", "ball", "mug")


@pytest.fixture(autouse=True)
def _work_in_tmp(tmp_path, monkeypatch):
    """Tests run in a scratch folder: a CLI run without --out writes its plan there."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def bottle_plan():
    import drake_grasp as dg

    return dg.plan_grasp(OBJECTS / "bottle.obj")
