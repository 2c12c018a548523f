"""Nothing a user gives takes the machine down: native steps in bounded child processes, the
plan-wide memory ceiling, a union of convex bodies as one object, meshes with no volume, and
no semaphore left behind by a batch's workers (drake_grasp.bounds, docs/method.md "Bounds")."""

import subprocess
import sys

import numpy as np
import pytest
import trimesh
from conftest import OBJECTS, REPO, assert_checker_passes
from hypothesis import given, settings
from hypothesis import strategies as st

import drake_grasp as dg
from drake_grasp import bounds, collision
from drake_grasp.errors import MeshLoadError, ResourceLimitError

# -- isolated steps ----------------------------------------------------------------------------
MISBEHAVING = """
import os, signal, sys, time
sys.path.insert(0, {folder!r})
import native_worker as w

def hog(arrays, params):  # allocates until it cannot
    chunks = []
    while True:
        chunks.append(bytearray(64 * 2**20))

w.JOBS.update(hog=hog, sleep=lambda a, p: time.sleep(60), double=lambda a, p: {{"x": 2 * a["x"]}},
              crash=lambda a, p: os.kill(os.getpid(), signal.SIGSEGV))
sys.exit(w.main(sys.argv[1:]))
"""


@pytest.fixture
def worker(tmp_path, monkeypatch):
    """The child process of the isolated steps, with jobs that misbehave as native code can."""
    script = tmp_path / "worker.py"
    script.write_text(MISBEHAVING.format(folder=str(bounds.WORKER.parent)))
    monkeypatch.setattr(bounds, "WORKER", script)
    return script


@pytest.mark.parametrize(
    "job, memory, seconds, kind",
    [("hog", 512 * 2**20, 60.0, "memory"), ("sleep", 2**30, 0.5, "time"), ("crash", 2**30, 60.0, "crashed")],
)
def test_a_child_past_its_bounds_raises_a_typed_error_naming_the_step(worker, job, memory, seconds, kind):
    with pytest.raises(ResourceLimitError) as exc:
        bounds.run_isolated("the test step", job, {}, {}, memory=memory, seconds=seconds)
    assert exc.value.kind == kind and exc.value.step == "the test step"
    assert str(exc.value).startswith("the test step ")


def test_a_child_within_its_bounds_returns_its_arrays(worker):
    bounds.reset_child_peak()
    out = bounds.run_isolated("doubling", "double", {"x": np.arange(5.0)}, {}, memory=2**30, seconds=60.0)
    np.testing.assert_array_equal(out["x"], 2 * np.arange(5.0))
    assert 0 < bounds.child_peak() < 2**30


def test_an_error_through_a_batch_worker_keeps_its_step_and_kind():
    import pickle

    exc = pickle.loads(pickle.dumps(ResourceLimitError("x ran out", step="x", kind="time", limit=5)))
    assert (type(exc), exc.step, exc.kind, exc.limit, str(exc)) == (
        ResourceLimitError,
        "x",
        "time",
        5,
        "x ran out",
    )


def test_a_decomposition_past_its_bound_leaves_the_hull_and_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(collision, "DECOMPOSITION_SECONDS", 0.01)
    mug = dg.load_mesh(OBJECTS / "mug.obj")  # not convex: CoACD's pieces within the bounds
    found = collision.convex_pieces(mug)
    assert len(found.pieces) == 1 and found.decomposed == 0
    assert found.pieces[0].volume == pytest.approx(mug.convex_hull.volume, rel=1e-9)
    assert found.note.startswith("the convex decomposition ran past its 0.01 s bound")

    def no_second_run(*args, **kwargs):
        raise AssertionError("decomposed again")

    monkeypatch.setattr(collision, "run_isolated", no_second_run)  # the outcome is cached by content
    assert collision.convex_pieces(mug).note == found.note


def test_a_plan_whose_decomposition_falls_back_records_it(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(collision, "DECOMPOSITION_SECONDS", 0.01)
    plan = dg.plan_grasp(OBJECTS / "mug.obj", options=dg.PlanOptions(plan_motion=False))
    assert plan.object["collision"]["pieces"] == 1 and plan.object["collision"]["method"] == "convex hull"
    assert any(
        n.startswith("collision geometry of the object: the convex decomposition ran past")
        for n in plan.notes
    )
    assert plan.best is not None  # the hull is a cover of the mug: its grasps keep the margins to it
    assert_checker_passes(plan, tmp_path)


# -- the plan-wide ceiling ---------------------------------------------------------------------
def test_an_allocation_past_the_ceiling_is_an_error_naming_its_step():
    with (
        bounds.memory_ceiling(bounds.held() + bounds.HEADROOM + 2**28),
        pytest.raises(ResourceLimitError) as exc,
    ):
        with bounds.step("allocating a lot"):
            np.ones(2**31)  # 16 GB
    assert exc.value.kind == "memory" and exc.value.step == "allocating a lot"
    np.ones(2**27)  # the ceiling is lifted on the way out


def test_a_ceiling_below_what_the_process_holds_is_refused():
    with pytest.raises(dg.OptionsError), bounds.memory_ceiling(bounds.held()):
        pass


HOG_IN_VOXELS = """
import sys
import numpy as np
from drake_grasp import shape
real = shape.voxelize.__wrapped__

def voxelize(*args, **kwargs):  # the voxelization, made to need 16 GB
    np.ones(2**31)
    return real(*args, **kwargs)

shape.voxelize = shape.step("voxelizing the mesh")(voxelize)
from drake_grasp.cli import main
sys.exit(main())
"""


def test_a_plan_past_max_memory_exits_2_with_one_line_naming_the_step(tmp_path):
    args = [
        "plan",
        str(OBJECTS / "box.obj"),
        "--no-motion",
        "--quiet",
        "--max-memory",
        "2",
        "--out",
        "b.json",
    ]
    out = subprocess.run(
        [sys.executable, "-c", HOG_IN_VOXELS, *args], capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-grasp: error: voxelizing the mesh ")
    assert not (tmp_path / "b.json").exists()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "0.01"])
def test_a_max_memory_that_cannot_hold_a_plan_is_exit_2(value):
    from drake_grasp.cli import main

    assert main(["plan", str(OBJECTS / "box.obj"), "--no-motion", "--quiet", "--max-memory", value]) == 2


# -- a union of convex bodies ------------------------------------------------------------------
def _boxes():
    """Two boxes that overlap (one file, two closed shells) and their union in closed form."""
    a = trimesh.creation.box((0.060, 0.030, 0.030))  # x [-30, 30], z [-15, 15] mm
    b = trimesh.creation.box(
        (0.030, 0.030, 0.060), transform=trimesh.transformations.translation_matrix([0.015, 0, 0.02])
    )
    va = vb = 0.06 * 0.03 * 0.03
    vi = 0.03 * 0.03 * 0.025  # x [0, 30], z [-10, 15] mm
    com = (va * np.zeros(3) + vb * np.array([0.015, 0, 0.02]) - vi * np.array([0.015, 0, 0.0025])) / (
        va + vb - vi
    )
    return a, b, va + vb - vi, com


def test_overlapping_bodies_are_one_solid_whose_com_is_the_unions():
    a, b, volume, com = _boxes()
    shape = dg.analyze_object(mesh=trimesh.util.concatenate([a, b]), pitch=0.001)
    assert shape.repairs.bodies == 1 and shape.repairs.inverted_faces == 0  # both stay wound outward
    assert shape.volume == pytest.approx(volume, rel=0.01)
    np.testing.assert_allclose(shape.p_OC, com, atol=shape.pitch / 2)
    assert shape.voxels.contains(np.array([0.015, 0.0, 0.0]))  # in both boxes: parity would empty it


def test_the_bodies_of_a_union_are_its_collision_pieces(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))

    def no_decomposition(*args, **kwargs):
        raise AssertionError("a convex body was decomposed")

    monkeypatch.setattr(collision, "run_isolated", no_decomposition)
    a, b, _, _ = _boxes()
    found = collision.convex_pieces(trimesh.util.concatenate([a, b]))
    assert (found.shells, found.decomposed, found.method, found.note) == (2, 0, "convex shells", None)
    assert sorted(p.volume for p in found.pieces) == pytest.approx(sorted([a.volume, b.volume]), rel=1e-9)


def test_bodies_that_do_not_touch_are_still_an_error_and_body_picks_one():
    a, b, volume, _ = _boxes()
    far = trimesh.creation.box(
        (0.02, 0.02, 0.02), transform=trimesh.transformations.translation_matrix([0.2, 0, 0])
    )
    mesh = trimesh.util.concatenate([a, b, far])
    with pytest.raises(MeshLoadError, match="2 separate bodies"):
        dg.analyze_object(mesh=mesh)
    shape = dg.analyze_object(mesh=mesh, body=0, pitch=0.001)  # the union: the larger body
    assert shape.volume == pytest.approx(volume, rel=0.01)


def test_pybullets_teddy_a_decomposition_as_one_file_plans_a_verified_grasp(tmp_path):
    """The file that grew past 20 GB in the decomposition: 15 convex bodies, used as they are."""
    from benchmarks import corpus

    path = corpus.decomposition_meshes()["teddy"]
    raw = trimesh.load(path, force="mesh")
    scale = 0.064 / float(raw.extents.max())
    plan = dg.plan_grasp(path, scale=scale, options=dg.PlanOptions(plan_motion=False))
    assert plan.object["collision"] == {"pieces": 15, "method": "convex shells", "shells": 15, "note": None}
    raw.apply_scale(scale)
    union = trimesh.boolean.union(raw.split(only_watertight=False), engine="manifold")
    assert plan.object["volume"] == pytest.approx(union.volume, rel=0.02)
    shape = dg.shape.shape_of_file(path, scale=scale)
    np.testing.assert_allclose(shape.p_OC, union.center_mass, atol=shape.pitch / 2)
    assert plan.best is not None
    assert_checker_passes(plan, tmp_path)


# -- meshes with no volume ---------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(
    faces=st.integers(1, 40),
    seed=st.integers(0, 2**31 - 1),
    size=st.floats(0.01, 0.5),
)
def test_a_mesh_in_one_plane_is_refused_whatever_its_turn(faces, seed, size):
    rng = np.random.default_rng(seed)
    v = np.column_stack([rng.uniform(-size, size, (3 * faces, 2)), np.zeros(3 * faces)])
    R = trimesh.transformations.random_rotation_matrix(rng.random(3))
    v = v @ R[:3, :3].T + rng.uniform(-1, 1, 3)
    with pytest.raises(MeshLoadError, match="no volume"):
        dg.analyze_object(mesh=trimesh.Trimesh(v, np.arange(3 * faces).reshape(-1, 3), process=False))


def test_a_closed_mesh_folded_flat_is_refused():
    fold = trimesh.creation.box((0.05, 0.05, 0.02)).subdivide().subdivide()
    v = fold.vertices.copy()
    v[:, 2] = 0.02 * np.sin(v[:, 0] * 60)  # top and bottom onto one curved sheet
    with pytest.raises(MeshLoadError, match="no volume"):
        dg.analyze_object(mesh=trimesh.Trimesh(v, fold.faces, process=False))


def test_a_square_of_two_triangles_is_exit_2_with_one_line(tmp_path, capsys):
    from drake_grasp.cli import main

    (tmp_path / "square.obj").write_text("v 0 0 0\nv 0.05 0 0\nv 0.05 0.05 0\nv 0 0.05 0\nf 1 2 3\nf 1 3 4\n")
    assert main(["plan", str(tmp_path / "square.obj"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drake-grasp: error: ") and "internal" not in err[0]


# -- no semaphore left behind ------------------------------------------------------------------
def test_a_plan_without_progress_bars_makes_no_cross_process_lock():
    """tqdm's lock is a named semaphore of the resource tracker in a batch's worker processes:
    a hidden bar must not make it (a worker ended with its batch would leave it behind)."""
    script = (
        "import multiprocessing as mp, sys\n"
        "mp.set_start_method('spawn')\n"  # as in a Dask worker: its locks are named semaphores
        "import tqdm.std\n"
        "import drake_grasp as dg\n"
        f"dg.plan_grasp({str(OBJECTS / 'ball.obj')!r}, options=dg.PlanOptions(plan_motion=False))\n"
        "sys.exit(3 if hasattr(tqdm.std.tqdm, '_lock') else 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
