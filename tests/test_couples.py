import numpy as np
import pytest
import trimesh
from conftest import OBJECTS

import drake_grasp as dg
from drake_grasp import couples as C


def _search(mesh=None, path=None, **kw):
    shape = dg.analyze_object(path, mesh=mesh)
    return dg.find_couples(dg.sample_contacts(shape), **kw)


def test_box_couples_only_along_face_normals():
    size = np.array([0.05, 0.04, 0.10])
    search = _search(mesh=trimesh.creation.box(size), max_cone_deg=5.0)
    assert search.couples
    eps = np.radians(5.0) + 1e-9
    for c in search.couples:
        if c.status == C.OBLIQUE:
            continue
        axis = np.abs(c.axis_O)
        k = int(np.argmax(axis))
        assert np.arccos(min(1.0, axis[k])) <= eps
        # A couple along a face normal spans the box between those faces.
        assert size[k] - 1e-6 <= c.width <= size[k] / np.cos(eps) + 1e-6
    kept = [c for c in search.couples if c.status not in (C.DUPLICATE, C.OBLIQUE)]
    assert {int(np.argmax(np.abs(c.axis_O))) for c in kept} == {0, 1, 2}
    assert all(c.status == C.TOO_WIDE for c in kept if np.argmax(np.abs(c.axis_O)) == 2)


def test_bottle_horizontal_couples_span_the_body():
    search = _search(path=OBJECTS / "bottle.obj")
    horizontal = [c for c in search.fitting if abs(c.axis_O[2]) < 1e-3]
    assert len(horizontal) >= 10
    for c in horizontal:
        assert abs(c.width - 0.064) < 0.001  # the 64 mm body, between facets
        assert max(c.cone_angles_deg) < 5.0
    # Along the bottle's axis it is 170 mm: too wide for the 80 mm hand.
    vertical = [c for c in search.couples if abs(c.axis_O[2]) > 0.999]
    assert vertical and all(c.status in (C.TOO_WIDE, C.DUPLICATE) for c in vertical)


def test_hand_fit_filter_and_merge():
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    search = _search(mesh=ball, opening_max=0.05, clearance=0.005)
    kept = [c for c in search.couples if c.status != C.DUPLICATE]
    assert kept and all(c.status == C.TOO_WIDE for c in kept)
    narrow = _search(mesh=ball, opening_min=0.07, opening_max=0.09)
    assert all(c.status in (C.TOO_NARROW, C.DUPLICATE) for c in narrow.couples)
    # Duplicates point at a kept couple on (nearly) the same line.
    for c in search.couples:
        if c.status == C.DUPLICATE:
            kept_c = search.couples[c.duplicate_of]
            assert kept_c.status != C.DUPLICATE
            assert abs(kept_c.axis_O @ c.axis_O) >= np.cos(np.radians(5.0)) - 1e-12


def test_bad_opening():
    ball = trimesh.creation.icosphere(radius=0.03)
    with pytest.raises(dg.OptionsError, match="finger opening"):
        _search(mesh=ball, opening_min=0.08, opening_max=0.08)


def test_in_section_test_alone_passes_tilted_rays_on_a_flat_face():
    # The paper's test looks at neighbours within a section only: on the box's top face the
    # ray of section alpha = 10 deg, beta = 0 is 10 deg off the normal and still passes.
    search = _search(mesh=trimesh.creation.box((0.05, 0.04, 0.10)), max_cone_deg=None)
    tilted = [c for c in search.couples if c.section == 1 and c.ray == 0]
    assert tilted and tilted[0].cone_angles_deg[0] == pytest.approx(10.0, abs=1e-6)
    checked = _search(mesh=trimesh.creation.box((0.05, 0.04, 0.10)), max_cone_deg=5.0)
    assert [c.status for c in checked.couples if c.section == 1 and c.ray == 0] == [C.OBLIQUE]
