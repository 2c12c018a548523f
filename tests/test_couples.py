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


def _prism(polygon, height):
    """A right prism (z from -height/2 to height/2) over a polygon in x, y [m] that is
    star-shaped about (-2 mm, 0), wound outward."""
    poly = np.asarray(polygon, float)
    n = len(poly)
    ring = np.vstack([poly, [[-0.002, 0.0]]])
    v = np.vstack([np.c_[ring, np.full(n + 1, -height / 2)], np.c_[ring, np.full(n + 1, height / 2)]])
    f = []
    for i in range(n):
        j = (i + 1) % n
        f += [[n, j, i], [2 * n + 1, n + 1 + i, n + 1 + j], [i, j, n + 1 + j], [i, n + 1 + j, n + 1 + i]]
    mesh = trimesh.Trimesh(v, f, process=True)
    trimesh.repair.fix_normals(mesh)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def _line_couple(mesh, beta_deg, **kw):
    """The couple of the line of section alpha 90 deg (the x-y plane), ray ``beta_deg``,
    0.5 mm beside the COM, by the antipodal rule with mu 0.5."""
    shape = dg.analyze_object(None, mesh=mesh)
    lines = dg.contacts.sample_lines(shape, alpha_step_deg=90, beta_step_deg=45, offsets=(0.0005,), **kw)
    search = C.find_antipodal_couples(lines, opening_max=0.08)
    return next(c for c in search.couples if c.alpha_deg == 90 and c.beta_deg == beta_deg)


def test_a_couple_across_two_convex_edges_is_in_the_cone():
    """A square bar held across its diagonal: each contact lies 0.7 mm from an edge whose
    faces' normals are 45 deg either side of the axis. A flat pad meets the edge, whose
    normals span both faces', so the couple is antipodal; the recorded angles stay the faces'
    (45 deg) and without the edge (radius 0) it is outside the 26.6 deg cone."""
    box = trimesh.creation.box((0.02, 0.02, 0.06))
    c = _line_couple(box, 45.0)
    assert c.status == C.OK
    np.testing.assert_allclose(c.cone_angles_deg, (45.0, 45.0), atol=1e-6)
    np.testing.assert_allclose(np.abs(c.axis_O), [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-9)
    assert c.width == pytest.approx(0.02 * np.sqrt(2) - 2 * 0.0005, abs=1e-6)  # beside the corners
    assert _line_couple(box, 45.0, edge_radius=0.0).status == C.OUTSIDE_CONE


def test_a_ridge_widens_the_cone_and_a_groove_does_not():
    """Two prisms with a 90 deg vertex on the +x side, one pointing out (a ridge, convex) and
    one cut in (a groove, concave); a line along x 0.5 mm beside the vertex meets its faces
    45 deg off. A pad can press on the ridge, not into the groove."""
    side = [(0.01, -0.01), (0.01, -0.005), None, (0.01, 0.005), (0.01, 0.01), (-0.01, 0.01), (-0.01, -0.01)]
    ridge = _prism([p or (0.015, 0.0) for p in side], 0.06)
    groove = _prism([p or (0.005, 0.0) for p in side], 0.06)
    for mesh, status in ((ridge, C.OK), (groove, C.OUTSIDE_CONE)):
        c = _line_couple(mesh, 0.0)
        assert sorted(np.round(c.cone_angles_deg, 6)) == [0.0, 45.0]
        assert c.status == status
    assert _line_couple(ridge, 0.0, edge_radius=0.0).status == C.OUTSIDE_CONE


def test_edge_normals_are_the_neighbours_across_near_convex_edges():
    box = trimesh.creation.box((0.02, 0.02, 0.02))
    p = np.array([[0.01, 0.0095, 0.0], [0.01, 0.0, 0.0]])  # 0.5 mm from the edge x = y = 10 mm; mid-face
    tri = box.nearest.on_surface(p)[2]
    n = box.face_normals[tri]
    edges = dg.contacts.edge_normals(box, p, n, tri, radius=0.001)
    near = edges[0][np.all(np.isfinite(edges[0]), axis=1)]
    np.testing.assert_allclose(near, [[0.0, 1.0, 0.0]], atol=1e-12)  # the face y = +10 mm
    assert not np.isfinite(dg.contacts.edge_normals(box, p, n, tri, radius=0.0004)[0]).any()
    # Mid-face, the only edges within 1 mm are the face's own diagonal (coplanar: none).
    assert not np.isfinite(edges[1]).any()


def _rounded_prism(corner: float, strips: int, half: float = 0.01, height: float = 0.02):
    """A square prism 2 ``half`` across whose vertical edges are rounded with radius
    ``corner``, each rounding tessellated into ``strips`` flat strips (the convex hull)."""
    c = half - corner
    xy = [
        (sx * c + corner * np.cos(a), sy * c + corner * np.sin(a))
        for sx, sy, a0 in ((1, 1, 0.0), (-1, 1, np.pi / 2), (-1, -1, np.pi), (1, -1, 1.5 * np.pi))
        for a in a0 + np.linspace(0.0, np.pi / 2, strips + 1)
    ]
    pts = [(x, y, z) for x, y in xy for z in (-height / 2, height / 2)]
    return trimesh.convex.convex_hull(np.array(pts))


def _patch(mesh, point, normal, radius):
    """The outward normal (1, 3) of the face nearest ``point`` (asserted to be ``normal``)
    and the normals :func:`edge_normals` keeps for a contact there (K, 3)."""
    p = np.array([point])
    tri = mesh.nearest.on_surface(p)[2]
    n = mesh.face_normals[tri]
    np.testing.assert_allclose(n[0], normal, atol=1e-9)
    edges = dg.contacts.edge_normals(mesh, p, n, tri, radius=radius)[0]
    return n, edges[np.all(np.isfinite(edges), axis=1)]


def test_edge_normals_span_a_rounded_edge_finer_than_the_radius():
    # Corner radius 2 mm in six 15-degree strips, centred at (8, 8) mm; a contact on the flat
    # face x = 10 mm, 0.5 mm short of the rounding. The edges between strips, at 0, 15, 30
    # and 45 degrees, pass 0.50, 1.02, 1.52 and 2.00 mm from it: within 1.8 mm the first three
    # strips (normals at 7.5, 22.5 and 37.5 degrees) are what a flat pad there may meet.
    n, edges = _patch(_rounded_prism(0.002, 6), [0.01, 0.0075, 0.0], [1.0, 0.0, 0.0], 0.0018)
    angles = np.degrees(np.arctan2(edges[:, 1], edges[:, 0]))
    np.testing.assert_allclose(np.abs(edges[:, 2]), 0.0, atol=1e-9)
    assert sorted(set(np.round(angles, 6))) == [7.5, 22.5, 37.5]
    # Pushing 30 degrees off the face's normal is 30 degrees outside it on the face alone and
    # on the arc to the 37.5-degree strip with the rounding; 45 degrees is 7.5 degrees past it.
    for deg, alone, rounded in ((30.0, 30.0, 0.0), (45.0, 45.0, 7.5)):
        push = -np.array([[np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0]])
        assert dg.couples._cone_angles(push, n)[0] == pytest.approx(alone)
        assert dg.couples._cone_angles(push, n, edges[None])[0] == pytest.approx(rounded, abs=1e-6)


def test_edge_normals_never_go_round_a_concave_corner():
    """An L-shaped prism 10 mm tall: its inner walls x = 10 mm and y = 10 mm meet at a
    concave edge. A contact on the wall y = 10 mm, 1 mm from that edge and 0.5 mm below the
    top, reaches the other wall's faces across the top (two convex edges) but lies in front
    of their plane: a pad pressed there cannot meet them, only the top."""
    poly = np.array([(0, 0), (0.03, 0), (0.03, 0.01), (0.01, 0.01), (0.01, 0.03), (0, 0.03)])
    n, h = len(poly), 0.01
    v = np.vstack([np.c_[poly, np.zeros(n)], np.c_[poly, np.full(n, h)]])
    f = [(a, c, b) for a, b, c in ((0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5))]
    f += [(a + n, b + n, c + n) for a, b, c in ((0, 1, 2), (0, 2, 3), (0, 3, 5), (3, 4, 5))]
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, j + n), (i, j + n, i + n)]
    ell = trimesh.Trimesh(v, np.array(f), process=True)
    assert ell.is_watertight and ell.volume > 0
    _, edges = _patch(ell, [0.011, 0.01, 0.0095], [0.0, 1.0, 0.0], 0.002)
    np.testing.assert_allclose(edges, [[0.0, 0.0, 1.0]], atol=1e-9)  # the top's alone


def test_edge_normals_keep_each_normal_once():
    """A 64-sided cylinder: every contact near its rim records each strip's normal once."""
    cyl = trimesh.creation.cylinder(radius=0.02, height=0.04, sections=64)
    angle = np.linspace(0.0, 2 * np.pi, 50, endpoint=False)
    p = np.c_[0.0195 * np.cos(angle), 0.0195 * np.sin(angle), np.full(50, 0.02)]
    tri = cyl.nearest.on_surface(p)[2]
    edges = dg.contacts.edge_normals(cyl, p, cyl.face_normals[tri], tri, radius=0.005)
    for row in edges:
        kept = row[np.all(np.isfinite(row), axis=1)]
        assert len(kept) >= 2
        cos = kept @ kept.T - np.eye(len(kept))
        assert cos.max() < np.cos(np.radians(0.5))


def test_a_coarse_search_with_no_edge_near_any_contact():
    """Few lines on a box (no offsets, 30 deg steps): no contact asked for its edge faces
    has one within the radius, and the search still sorts every couple."""
    box = dg.analyze_object(None, mesh=trimesh.creation.box((0.05, 0.05, 0.05)))
    lines = dg.contacts.sample_lines(box, alpha_step_deg=10, beta_step_deg=30, offsets=(0.0,))
    search = C.find_antipodal_couples(lines, opening_max=0.08)
    assert any(c.status == C.OK for c in search.couples)
