"""The objects-in-the-wild corpus (each defect is really there, superquadrics are sound,
draws are seeded) and a slice of the benchmark planned and checked end to end."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.math import RollPitchYaw, RotationMatrix
from scipy.spatial.transform import Rotation

from benchmarks import corpus, wild
from drake_grasp.batch import verifier

PARENT = "milk"


@pytest.fixture(scope="module")
def meshes():
    return corpus.robosuite_meshes()


@pytest.fixture(scope="module")
def copies(meshes):
    return {it.kind: it for it in corpus.defective_copies(PARENT, meshes[PARENT])}


@pytest.fixture(scope="module")
def parent(meshes):
    """The sound mesh at its drawn size [m], loaded as the planner loads meshes."""
    mesh = trimesh.load(meshes[PARENT], force="mesh")
    mesh.apply_scale(corpus.extent_for(PARENT) / mesh.extents.max())
    return mesh


def _load(item):
    mesh = trimesh.load(item.path, force="mesh")  # process=True, as drake_grasp.shape does
    mesh.apply_scale(item.scale)
    return mesh


def _flipped(mesh, parent) -> int:
    """How many faces of ``mesh`` face the other way from the parent's face in the same place
    (faces of no area, which robosuite's milk has, face no way)."""
    from scipy.spatial import cKDTree

    d, k = cKDTree(parent.triangles_center).query(mesh.triangles_center)
    assert d.max() < 1e-7  # every face is one of the parent's
    return int((np.einsum("ij,ij->i", mesh.face_normals, parent.face_normals[k]) < 0).sum())


def test_robosuite_meshes_one_file_per_object(meshes):
    assert set(meshes) == {
        "bottle", "bread", "can", "cereal", "cube", "cylinder", "handles", "lemon", "milk", "sphere8",
    }  # fmt: skip
    assert {n for n, p in meshes.items() if p.suffix == ".obj"} == {"cube", "cylinder", "sphere8"}
    assert trimesh.load(meshes[PARENT], force="mesh").is_watertight


def test_inverted_copy_is_inside_out(copies, parent):
    mesh = _load(copies["inverted"])
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(-parent.volume, rel=1e-5)
    flat = int((parent.area_faces == 0).sum())
    assert parent.volume > 0 and _flipped(mesh, parent) == len(parent.faces) - flat


def test_inconsistent_copy_flips_a_quarter_of_the_faces(copies, parent):
    mesh = _load(copies["inconsistent"])
    assert mesh.is_watertight and not mesh.is_winding_consistent
    assert len(mesh.faces) == len(parent.faces)
    flat = int((parent.area_faces == 0).sum())
    assert len(parent.faces) // 4 - flat <= _flipped(mesh, parent) <= len(parent.faces) // 4


def test_holed_copy_has_holes(copies, parent):
    mesh = _load(copies["holes"])
    assert not mesh.is_watertight
    assert 3 * 2 <= len(parent.faces) - len(mesh.faces) <= 3 * 4  # three faces and their neighbours
    assert len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)) > 0  # open edges


def test_unmerged_copy_is_a_soup_to_the_loader(copies, parent):
    mesh = _load(copies["unmerged"])
    assert len(mesh.faces) == len(parent.faces)
    assert len(mesh.vertices) == 3 * len(mesh.faces)
    assert not mesh.is_watertight
    merged = mesh.copy()
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    assert len(merged.vertices) == len(parent.vertices) and merged.is_watertight


def test_duplicate_faces_copy_repeats_faces(copies, parent):
    mesh = _load(copies["duplicates"])
    unique = np.unique(np.sort(mesh.faces, axis=1), axis=0)
    assert len(unique) == len(parent.faces)
    assert len(mesh.faces) == len(parent.faces) + len(parent.faces) // 5


def test_millimetre_copy_is_1000_times_larger(copies, parent):
    item = copies["millimetres"]
    raw = trimesh.load(item.path, force="mesh")
    assert item.scale == 0.001
    assert np.allclose(raw.extents, 1000 * parent.extents, rtol=1e-6)
    assert _load(item).volume == pytest.approx(parent.volume, rel=1e-5)


def test_copies_keep_their_parents_size_and_are_cached(copies, meshes):
    for item in copies.values():
        assert _load(item).extents.max() == pytest.approx(corpus.extent_for(PARENT), rel=1e-5)
        assert item.family == PARENT
    stamps = {k: it.path.stat().st_mtime_ns for k, it in copies.items()}
    again = {it.kind: it for it in corpus.defective_copies(PARENT, meshes[PARENT])}
    assert {k: it.path.stat().st_mtime_ns for k, it in again.items()} == stamps


@pytest.mark.parametrize("convex", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_superquadrics_are_watertight_of_the_requested_extent(convex, seed):
    extent = 0.04 + 0.03 * seed  # [m]
    mesh = corpus.superquadric(np.random.default_rng(seed), convex=convex, extent=extent, subdivisions=3)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert mesh.extents.max() == pytest.approx(extent, rel=1e-9)
    assert np.allclose(mesh.bounding_box.centroid, 0.0, atol=1e-12)
    ratio = mesh.volume / mesh.convex_hull.volume
    assert ratio > 0.995 if convex else ratio < 0.95


def test_superquadric_items_are_written_sound():
    items = corpus.superquadrics(1, 1)
    assert [it.kind for it in items] == ["convex", "star"]
    for it in items:
        mesh = _load(it)
        assert mesh.is_watertight and mesh.volume > 0
        assert mesh.extents.max() == pytest.approx(it.extent_m, rel=1e-6)


def test_orientations_are_seeded_and_drake_roll_pitch_yaw():
    rpy = corpus.orientations(PARENT)
    assert len(rpy) == corpus.ORIENTATIONS == 8
    assert rpy == corpus.orientations(PARENT)
    assert corpus.orientations(PARENT, 2) == rpy[:2]
    assert rpy != corpus.orientations("bread")
    R = Rotation.random(8, corpus._rng(PARENT, 2)).as_matrix()
    for angles, R_expected in zip(rpy, R, strict=True):
        R_drake = RotationMatrix(RollPitchYaw(np.radians(angles))).matrix()
        assert np.allclose(R_drake, R_expected, atol=1e-3)  # angles rounded to 0.01 deg


def test_extents_drawn_in_range():
    draws = [corpus.extent_for(f"object-{k}") for k in range(200)]
    assert min(draws) >= 0.040 and max(draws) <= 0.120
    assert max(draws) - min(draws) > 0.07  # spread over the range, not one value
    assert corpus.extent_for(PARENT) == corpus.extent_for(PARENT)


def test_reason_classes():
    assert wild.reason_class("too wide: 81.2 mm > 75.0 mm") == "too wide"
    assert (
        wild.reason_class("IK found no posture from 4 seeds (out of reach or joint limits)")
        == "IK found no posture from N seeds (out of reach or joint limits)"
    )
    assert wild.reason_class("") == "(empty)"
    met = "the hand meets can-2_piece3 and can-2_piece10 and table at every rotation about the closing axis"
    assert (
        wild.reason_class(met, "can-2")
        == "the hand meets OBJECT_pieceN and table at every rotation about the closing axis"
    )


def _row(exit, fitting, verified, plan_s=0.5, kind="original"):
    return {
        "object": "o", "kind": kind, "index": 0, "rpy_deg": [0, 0, 0], "extent_mm": 50.0,
        "exit": exit, "error": "", "candidates": fitting + 1, "fitting": fitting,
        "feasible": int(exit == 0), "reasons": {"oblique": 1}, "plan_s": plan_s, "wall_s": plan_s,
        "verified": verified, "check": "", "command": "drake-grasp plan o.obj",
    }  # fmt: skip


def test_goals_judge_success_claims_time_and_the_reference():
    # 19 of 20 that a pinch might hold, a placement with a pad under the table aside.
    held = [_row(0, 3, True, plan_s=0.2) for _ in range(19)] + [_row(3, 3, None), _row(3, 0, None)]
    res = {
        "rows": [*held, {**_row(3, 2, None), "pad_under_table": True}],
        "verifier": "checker.py",
        "seed": 1,
    }
    goals = wild.goal_rows(res)
    assert [g["met"] for g in goals[:4]] == ["yes", "yes", "yes", "not run"]
    assert goals[0]["measured"] == "95.0 % (19 of 20)"
    for r in res["rows"]:
        if (r["fitting"] or 0) > 0 and not r["verified"]:
            r["reference"] = {"exit": 3, "verified": None, "feasible": 0}
    assert wild.goal_rows(res)[3]["met"] == "yes"
    res["rows"][19]["reference"] = {"exit": 0, "verified": True, "feasible": 1}
    assert wild.goal_rows(res)[3]["met"] == "no" and "(o#0)" in wild.goal_rows(res)[3]["measured"]
    res["rows"] = [*held[1:], _row(0, 3, False, plan_s=2.0), _row(0, 3, False, plan_s=2.0)]
    res["rows"] += [_row(3, 1, None, plan_s=2.0) for _ in range(19)]
    assert [g["met"] for g in wild.goal_rows(res)[:3]] == ["no", "no", "no"]
    assert wild.goal_rows(res)[1]["measured"] == "2 of 20"
    res["verifier"] = None
    assert [g["met"] for g in wild.goal_rows(res)[:4]] == ["not checked", "not checked", "no", "not run"]
    text = wild.report(res)
    assert "Checker: absent (not checked)" in text and "| original | 41 |" in text


def test_fetch_without_registry_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("PIP_NO_INDEX", "1")  # no index and no local wheels: pip finds nothing
    monkeypatch.setenv("PIP_FIND_LINKS", str(tmp_path))
    with pytest.raises(corpus.CorpusError, match=r"cannot download robosuite==1\.5\.2 with pip"):
        corpus.fetch_wheel()
    assert not list((tmp_path / "cache" / "corpus" / "wheels").iterdir())  # nothing half-written


def test_slice_planned_and_checked(tmp_path, meshes):
    """A few placements through the command line and the checker: every plan is written
    with exit 0 or 3, and every exit-0 plan verifies."""
    items = {it.name: it for it in corpus.robosuite_items(("cylinder", "milk"))}
    items.update({it.name: it for it in corpus.defective_copies(PARENT, meshes[PARENT], ["inverted"])})
    todo = [p for p in corpus.placements(items.values(), 2) if p.label in ("cylinder#1", "milk-inverted#0")]
    rows = [wild.plan_one(p, tmp_path) for p in todo]
    assert [r["exit"] in (0, 3) for r in rows] == [True, True], [r["error"] for r in rows]
    assert all(r["plan"] and r["candidates"] == sum(r["reasons"].values()) + r["feasible"] for r in rows)
    assert any(r["exit"] == 0 for r in rows)
    checker = verifier()
    if checker is None:
        pytest.skip("no plan checker (shared/tools/verify_plan.py or $DRAKE_GRASP_VERIFIER)")
    wild.check_all(rows, checker)
    for r in rows:
        assert r["verified"] is (True if r["exit"] == 0 else None), r["check"]


def test_a_star_held_on_the_rounded_flanks_of_its_spikes(tmp_path):
    """A seeded star-shaped superquadric (the wild benchmark's star-5) lying as its second
    draw: every couple the hand can reach meets faces far outside the 26.6 deg cone, but near
    a spike's rounded flank, tessellated finer than a pitch, a flat pad meets the faces within
    a pitch of the contact too, whose normals reach the line. Counting only the faces across
    the contact's own face's edges, no couple is feasible; counting the flank, the command
    line's grasp passes the independent checker."""
    item = next(it for it in corpus.superquadrics() if it.name == "star-5")
    row = wild.plan_one(corpus.placements([item])[1], tmp_path)
    assert row["exit"] == 0 and row["feasible"] > 0, row["error"]
    plan = json.loads(Path(row["plan"]).read_text())
    best = plan["candidates"][plan["best_index"]]
    assert max(best["friction_cone_deg"]) > np.degrees(np.arctan(0.5))  # the faces alone: outside
    checker = verifier()
    if checker is None:
        pytest.skip("no plan checker (shared/tools/verify_plan.py or $DRAKE_GRASP_VERIFIER)")
    wild.check_all([row], checker)
    assert row["verified"], row["check"]


def test_a_carton_balanced_on_its_edge_is_held_across_its_diagonal(meshes, tmp_path):
    """robosuite's milk carton, 14.6 mm square and 53 mm long at its drawn size, lying
    balanced on a long edge (placement #3): each pair of faces is 37 deg or more from
    horizontal, so a couple between faces tips the lower finger into the table. The couple
    across the diagonal, between two long edges, is near horizontal and met inside the edges'
    normal cones: the grasp holds it, checked by an independent plant."""
    from conftest import assert_holds_the_couple, independent_plant

    import drake_grasp as dg

    item = corpus.robosuite_items((PARENT,))[0]
    p = corpus.placements([item])[3]
    plan = dg.plan_grasp(
        item.path, scale=item.scale, rpy_deg=p.rpy_deg, options=dg.PlanOptions(plan_motion=False)
    )
    best = plan.best
    assert best is not None, [c.reason for c in plan.candidates if c.code != "not_planned"][:3]
    assert best.width == pytest.approx(0.0146 * np.sqrt(2), abs=0.002)  # the diagonal
    assert max(best.friction_cone_deg) > np.degrees(np.arctan(0.5))  # the faces alone: outside
    assert abs(best.closing_axis[2]) < np.sin(np.radians(15.0))
    plant, ctx = independent_plant(plan)
    assert_holds_the_couple(plan, plant, ctx, best)
    feasible = [c for c in plan.candidates if c.feasible]
    assert all(max(c.friction_cone_deg) > np.degrees(np.arctan(0.5)) for c in feasible)
    checker = verifier()
    if checker is not None:  # the command line's plan of it passes the independent checker
        rows = [wild.plan_one(p, tmp_path)]
        wild.check_all(rows, checker)
        assert rows[0]["exit"] == 0 and rows[0]["verified"], rows[0]["check"]


def _plan_of(couples):
    """A plan's fields that pad_under_table reads: couples as (code, grasp centre z, closing axis)."""
    cands = [{"code": code, "grasp_center": [0.4, 0.0, z], "closing_axis": axis} for code, z, axis in couples]
    return {
        "robot": {"name": "humanoid_right"},
        "scene": {"table": {"size": [1, 1, 0.04]}},
        "candidates": cands,
    }


def test_a_pad_under_the_table_is_told_from_a_pinch_that_might_hold():
    assert wild.pad_reach("humanoid_right") == pytest.approx(0.040 + 0.008)  # half the gap, the pad
    up, level = [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]
    tilted = [np.cos(np.radians(30)), 0.0, np.sin(np.radians(30))]  # the line 24 mm down at 48 mm
    assert wild.pad_under_table(_plan_of([("hand_blocked", 0.047, up)]))
    assert not wild.pad_under_table(_plan_of([("hand_blocked", 0.047, up), ("feasible", 0.03, level)]))
    assert wild.pad_under_table(_plan_of([("hand_blocked", 0.023, tilted)]))
    assert not wild.pad_under_table(_plan_of([("hand_blocked", 0.025, tilted)]))
    assert not wild.pad_under_table(_plan_of([("outside_cone", 0.03, up)]))  # nothing fits: not this class
    assert wild.pad_under_table(_plan_of([("outside_cone", 0.03, level), ("no_posture", 0.03, up)]))


def test_a_disk_lying_flat_has_only_couples_with_a_pad_under_the_table(tmp_path):
    """convex-8, a disk 74 mm thick and 119 mm across, fits the hand only across its
    thickness; lying flat (placement #5) every such couple is near vertical: a pad under the
    table. The report counts and names such placements apart; the first goal leaves them out."""
    item = next(it for it in corpus.superquadrics() if it.name == "convex-8")
    row = wild.plan_one(corpus.placements([item])[5], tmp_path)
    assert row["exit"] == 3 and row["fitting"] > 0 and row["pad_under_table"] is True
    rows = [
        row,
        {**_row(0, 3, True), "pad_under_table": False},
        {**_row(3, 3, None), "pad_under_table": False},
    ]
    text = wild.pad_under_class({"rows": rows})
    assert "1 of the 3 placements" in text and text.endswith(": convex-8#5.")
    res = {"rows": rows, "verifier": "checker.py", "seed": 1}
    assert wild.goal_rows(res)[0]["measured"] == "50.0 % (1 of 2)"


def test_reference_share_splits_the_failures_into_limits_and_misses():
    def failed(ref_exit, ref_verified):
        row = _row(3, 4, None)
        row["reference"] = {"exit": ref_exit, "verified": ref_verified, "feasible": int(ref_exit == 0)}
        return row

    rows = [_row(0, 3, True) for _ in range(6)] + [_row(3, 0, None)]
    rows += [failed(3, None), failed(3, None), failed(0, True), failed(0, False), failed(1, None)]
    res = {"rows": rows, "verifier": "checker.py", "seed": 1}
    line = wild.reference_share(res)
    assert "each of the 5 placements" in line
    assert "no posture for 2 of them either" in line and "a verified grasp for 1 (o#0)" in line
    assert "1 of its grasps fail the checker" in line and "1 of its runs ended otherwise" in line
    assert line.endswith("85.7 % (6 of 7) get a verified grasp.")  # verified by one planner or the other
    assert line in wild.report(res)
    rows[-1]["reference"] = None  # not run for every failure: no line
    assert wild.reference_share(res) is None
    res["verifier"] = None
    assert wild.reference_share(res) is None
