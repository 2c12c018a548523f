import numpy as np
import pytest
from conftest import OBJECTS
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

import drake_grasp as dg
from drake_grasp.hand import HandSweep
from drake_grasp.hand_shape import half_turn_symmetric
from drake_grasp.station import ObjectPlacement, StationSetup, build_station

P = np.array([0.0, 0.0, 0.135])  # pinch point
C = np.array([0.0, 0.0, 1.0])  # approach axis


def _fingers(offset=0.0, pads=(True, True)):
    return [
        (Box(0.12, 0.03, 0.01), RigidTransform([0.0, 0.0, 0.06]), False),  # palm, on the axis
        (Box(0.01, 0.02, 0.065), RigidTransform([0.045 + offset, 0.0, 0.1]), pads[0]),
        (Box(0.01, 0.02, 0.065), RigidTransform([-0.045, 0.0, 0.1]), pads[1]),
        (Cylinder(0.02, 0.05), RigidTransform([0.0, 0.0, 0.02]), False),
        (Sphere(0.01), RigidTransform([0.0, 0.03, 0.06]), False),
        (Sphere(0.01), RigidTransform([0.0, -0.03, 0.06]), False),
    ]


def test_half_turn_symmetry_of_a_two_finger_hand():
    assert half_turn_symmetric(_fingers(), P, C)
    # One finger 1 mm off, or one of a symmetric pair missing: not symmetric.
    assert not half_turn_symmetric(_fingers(offset=0.001), P, C)
    assert not half_turn_symmetric(_fingers()[:-1], P, C)
    # The same shapes, but only one finger a pad: the two signs touch the object differently.
    assert not half_turn_symmetric(_fingers(pads=(True, False)), P, C)
    # A box turned a quarter about the axis maps onto itself only if square.
    square = [(Box(0.02, 0.02, 0.01), RigidTransform(RollPitchYaw(0, 0, 0.3), [0, 0, 0.05]), False)]
    assert half_turn_symmetric(square, P, C)
    # Off the axis through the pinch point, alone: not symmetric.
    assert not half_turn_symmetric([(Sphere(0.01), RigidTransform([0.0, 0.03, 0.06]), False)], P, C)
    # Shapes it does not compare are taken as not symmetric.
    mesh = str(OBJECTS / "box.obj")
    assert not half_turn_symmetric([(Convex(mesh), RigidTransform(), False)], P, C)


@pytest.fixture(scope="module")
def sweep():
    mesh = dg.load_mesh(OBJECTS / "bottle.obj")
    bottle = ObjectPlacement("bottle", mesh, RigidTransform([0.36, 0.0, 0.0]))
    station = build_station(StationSetup(dg.get_robot("humanoid_right"), object=bottle))
    return HandSweep(station, margin=0.01, psi_step_deg=15)


def test_shipped_hand_sweeps_one_sign_for_both(sweep):
    assert sweep.symmetric
    rng = np.random.default_rng(0)
    g = np.array([0.36, 0.0, 0.07])
    for _ in range(6):
        y = rng.normal(size=3)
        y /= np.linalg.norm(y)
        both = sweep.sweep(g, y)
        sweep.symmetric = False
        try:
            full = sweep.sweep(g, y)
        finally:
            sweep.symmetric = True
        # The shortcut gives each sign the arcs that the full sweep finds for it, up to one
        # bisection step at an edge: where the hand sits at the margin itself (within 0.1 mm),
        # the distance queries of the two mirror-image poses can fall either side of it.
        for sign in (1, -1):
            mine = sorted((a.psi_center, a.half_width) for a in both.arcs if a.sign == sign)
            theirs = sorted((a.psi_center, a.half_width) for a in full.arcs if a.sign == sign)
            assert len(mine) == len(theirs)
            np.testing.assert_allclose(mine, theirs, atol=sweep.step / 8 + 1e-9)
            if sign == -1:
                slides = sorted(a.slide for a in full.arcs if a.sign == -1)
                mirrored = sorted((a.slide[0], -a.slide[1]) for a in both.arcs if a.sign == 1)
                assert len(slides) == len(mirrored)


def test_sweep_arcs_are_free_and_their_edges_blocked(sweep):
    # A horizontal closing axis at the bottle's middle: the hand cannot come from below the
    # table top, nor through the bottle.
    g, y = np.array([0.36, 0.0, 0.07]), np.array([0.0, 1.0, 0.0])
    result = sweep.sweep(g, y)
    assert result.arcs and not result.blocked_by
    slides = sweep.pad_face.samples()

    def free(psi, slide):
        return not sweep.blocking(sweep.X_WH(g, y, 1, psi, slide=slide))

    for arc in (a for a in result.arcs if a.sign == 1):
        assert free(arc.psi_center, arc.slide)
        for psi in (arc.psi_center - arc.half_width, arc.psi_center + arc.half_width):
            assert any(free(psi, s) for s in slides)
        assert arc.approach_W[2] < 0.5  # not from underneath
        outside = arc.psi_center + arc.half_width + np.radians(15 / 4)
        if arc.half_width < np.pi:
            assert not any(free(outside, s) for s in slides)
    # Straight down into the table: every rotation is blocked, and the table is named.
    low = sweep.sweep(np.array([0.36, 0.0, 0.005]), np.array([0.0, 1.0, 0.0]))
    assert not low.arcs
    assert "table" in " ".join(low.blocked_by)


@pytest.mark.parametrize(
    "shape",
    [Sphere(0.03), Box(0.02, 0.04, 0.06), Cylinder(0.02, 0.1), Capsule(0.02, 0.1)],
    ids=["sphere", "box", "cylinder", "capsule"],
)
def test_hull_points_hold_the_shape(shape):
    # The hand's reach and the arm's depth bound take the farthest of these points: their
    # hull must hold the shape (a cylinder's ring of 16 misses its rim by r (1 - cos(pi/16))).
    import trimesh

    from drake_grasp.hand_shape import hull_points

    hull = trimesh.convex.convex_hull(hull_points(shape))
    c = trimesh.creation
    if isinstance(shape, Sphere):
        surface = c.icosphere(subdivisions=4, radius=shape.radius()).vertices
    elif isinstance(shape, Box):
        surface = c.box(extents=(shape.width(), shape.depth(), shape.height())).vertices
    elif isinstance(shape, Capsule):
        surface = c.capsule(height=shape.length(), radius=shape.radius(), count=[64, 64]).vertices
    else:
        surface = c.cylinder(radius=shape.radius(), height=shape.length(), sections=256).vertices
    ring = isinstance(shape, Cylinder | Capsule)
    slack = shape.radius() * (1 - np.cos(np.pi / 16)) if ring else 0.0
    outside = -trimesh.proximity.signed_distance(hull, surface)  # positive outside
    assert outside.max() <= slack + 1e-9
