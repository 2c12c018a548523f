import warnings

import numpy as np
import pytest
from conftest import REPO, SHIPPED
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

import drake_grasp as dg

URDFS = sorted((REPO / "models").rglob("*.urdf"))


def test_package_xml_is_shipped():
    assert (REPO / "models" / "package.xml").is_file()
    assert URDFS


@pytest.mark.parametrize("path", URDFS, ids=lambda p: p.name)
def test_every_model_loads_cleanly(path, capfd):
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(REPO / "models" / "package.xml"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parser.AddModels(str(path))
    plant.Finalize()
    assert plant.num_positions() in (6, 7)
    assert "warning" not in capfd.readouterr().err.lower()


@pytest.mark.parametrize("side", ["right", "left"])
def test_humanoid_frames_and_proportions(side):
    from drake_grasp.station import StationSetup, build_station

    st = build_station(StationSetup(dg.humanoid_arm(side)))
    l1, l2 = st.arm_length()
    assert l1 == pytest.approx(0.30) and l2 == pytest.approx(0.28)
    p_S = st.pose("shoulder_center").translation()
    np.testing.assert_allclose(p_S, [0, 0, 0.40], atol=1e-12)
    # The home posture is clear of the table and of itself.
    d, _ = st.min_distance(st.q_full(st.home_q))
    assert d > 0.01


def test_unknown_robot_lists_the_shipped_ones():
    expected = (
        "unknown robot 'r2d2'; shipped robots are: humanoid7_right, humanoid_left, humanoid_right, panda, "
        "ur5_pinch, ur5e "
        r"\(or give a robot file, ROBOT.yaml\)"
    )
    with pytest.raises(dg.ModelError, match=expected):
        dg.get_robot("r2d2")


def test_unknown_frame_lists_the_frames():
    import dataclasses

    spec = dataclasses.replace(dg.humanoid_arm(), hand_frame="palm_frame")
    from drake_grasp.station import StationSetup, build_station

    with pytest.raises(dg.UnknownFrameError, match=r"unknown frame 'palm_frame'; frames are: .*hand_frame"):
        build_station(StationSetup(spec))


@pytest.mark.parametrize("name", SHIPPED)
def test_objects_fit_the_hand(name):
    mesh = dg.load_mesh(REPO / "models" / "objects" / f"{name}.obj")
    assert mesh.is_watertight
    assert sorted(mesh.extents)[0] < 0.075
