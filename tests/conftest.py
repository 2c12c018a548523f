from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
OBJECTS = REPO / "models" / "objects"
SHIPPED = ("bottle", "box", "ball", "mug")


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def bottle_plan():
    import drake_grasp as dg

    return dg.plan_grasp(OBJECTS / "bottle.obj")
