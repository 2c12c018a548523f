"""Fitting a human model to recorded arms: the CSV file, its errors, the fit, the plot."""

import json

import numpy as np
import pytest
from conftest import OBJECTS

import drake_grasp as dg
from drake_grasp.cli import main
from drake_grasp.elbow import elbow_elevation, elbow_on_circle
from drake_grasp.humans.samples import COLUMNS, SamplesFileError, read_samples

HEADER = ",".join(COLUMNS)
# A known second-order response surface [rad]: constant, x, y, z, xx, xy, xz, yy, yz, zz.
TRUE = np.array([0.1, 0.5, -0.3, 0.2, 0.4, -0.2, 0.1, 0.3, 0.0, -0.5])


def true_elevation(p_BR) -> float:
    x, y, z = p_BR
    return float(TRUE @ [1, x, y, z, x * x, x * y, x * z, y * y, y * z, z * z])


def arms(n=40, seed=1, shoulder=(0.0, 0.0, 0.0)):
    """Arms whose elbow sits at the known model's elevation: shoulder, elbow, wrist rows."""
    rng = np.random.default_rng(seed)
    S = np.asarray(shoulder, float)
    out = []
    for _ in range(n):
        w = rng.uniform([-0.2, 0.2, -0.35], [0.25, 0.5, 0.05])
        e = elbow_on_circle(S, S + w, true_elevation(w), 0.30, 0.28, down=[0, 0, -1])
        out.append(np.r_[S, e, S + w])
    return np.array(out)


def write(path, rows, header=HEADER):
    lines = ([header] if header is not None else []) + [",".join(f"{v:.9f}" for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_fit_recovers_a_known_model(tmp_path, capsys):
    # The shoulder anywhere in B: the model is of the wrist relative to it.
    csv = write(tmp_path / "arms.csv", arms(shoulder=(0.05, -0.02, 1.3)))
    out = tmp_path / "me.json"
    assert main(["fit-human", str(csv), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "40 right arms" in text and "residual RMS 0.00 deg" in text and str(out) in text
    saved = json.loads(out.read_text())
    np.testing.assert_allclose(saved["coef"], TRUE, atol=1e-6)
    assert saved["arm_length"] == pytest.approx(0.58, abs=1e-6)
    assert saved["samples"] == 40
    # Read back by name, it predicts the known model's elevation, also between the samples.
    model = dg.human_model(str(out))
    for w in np.random.default_rng(7).uniform([-0.15, 0.25, -0.3], [0.2, 0.45, 0.0], size=(5, 3)):
        assert model.elevation(w) == pytest.approx(true_elevation(w), abs=1e-6)
        e = elbow_on_circle(np.zeros(3), w, true_elevation(w), 0.30, 0.28, down=[0, 0, -1])
        got = elbow_elevation(np.zeros(3), e, w, down=[0, 0, -1]).signed
        assert got == pytest.approx(model.elevation(w), abs=1e-6)
    # A left arm uses the mirror image.
    left = dg.human_model(str(out), side="left")
    assert left.elevation([-0.1, 0.3, -0.2]) == pytest.approx(-true_elevation([0.1, 0.3, -0.2]), abs=1e-6)


def test_the_fitted_model_plans_with_its_own_arm_length(tmp_path):
    out = dg.ResponseSurface.fit(*np.split(arms(), 3, axis=1)).save(tmp_path / "me.json")
    plan = dg.plan_grasp(
        OBJECTS / "box.obj", options=dg.PlanOptions(plan_motion=False, human=str(out), max_candidates=4)
    )
    assert plan.options["human"] == str(out) and plan.best is not None
    # The robot's wrist is scaled to the recorded person's 0.58 m arm, not the default 0.60 m.
    from drake_grasp.station import StationSetup, build_station

    station = build_station(StationSetup(dg.get_robot("humanoid_right")))
    _, _, p_R = station.arm_points(station.q_full(plan.best.q))
    p_BR = station.pose(station.robot.body_frame).inverse().multiply(p_R)
    expected = true_elevation(p_BR * 0.58 / sum(station.arm_length()))
    assert plan.best.human_elbow_elevation_signed_deg == pytest.approx(np.degrees(expected), abs=1e-6)


def test_columns_in_any_order(tmp_path):
    rows = arms(12)
    order = list(reversed(COLUMNS))
    csv = tmp_path / "r.csv"
    csv.write_text(
        ",".join(order)
        + "\n"
        + "\n".join(",".join(f"{r[COLUMNS.index(c)]:.9f}" for c in order) for r in rows)
    )
    got = read_samples(csv)
    np.testing.assert_allclose(got.p_BE, rows[:, 3:6], atol=1e-9)
    assert got.lines == tuple(range(2, 14))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: "", r"no header line; the first line names the columns shoulder_x,"),
        (
            lambda t: t.split("\n", 1)[1],
            r"r\.csv:1: unknown column '0\.000000000'.*\(the first line is the header",
        ),
        (lambda t: t.replace("wrist_z", "wrist_w", 1), r"r\.csv:1: unknown column 'wrist_w'"),
        (lambda t: t.replace(",wrist_z", "", 1), r"r\.csv:1: missing column 'wrist_z'"),
        (lambda t: _line(t, 3, lambda s: s + ",1.0"), r"r\.csv:3: 10 fields, the header names 9"),
        (lambda t: _line(t, 4, lambda s: "x" + s), r"r\.csv:4: shoulder_x is not a number: 'x0\.000000000'"),
        (
            lambda t: _line(t, 5, lambda s: s.rsplit(",", 1)[0] + ",nan"),
            r"r\.csv:5: wrist_z is not finite: 'nan'",
        ),
        (
            lambda t: _line(t, 2, lambda s: s.rsplit(",", 1)[0] + ",-250"),
            r"r\.csv:2: wrist_z is -250 m; .*millimetres",
        ),
        (lambda t: "\n".join(t.split("\n")[:6]), r"5 arm samples; .* needs at least 10"),
    ],
)
def test_samples_file_errors(tmp_path, capsys, edit, message):
    good = write(tmp_path / "good.csv", arms(12)).read_text()
    bad = tmp_path / "r.csv"
    bad.write_text(edit(good))
    with pytest.raises(SamplesFileError, match=message):
        read_samples(bad)
    # The command line says the same in one line, exit 2.
    assert main(["fit-human", str(bad), "--out", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("drake-grasp: error: ") and "\n" not in err


def _line(text, n, change):
    lines = text.split("\n")
    lines[n - 1] = change(lines[n - 1])
    return "\n".join(lines)


def test_degenerate_arms_name_their_line(tmp_path):
    rows = arms(12)
    straight = rows.copy()
    straight[3, 3:6] = 0.5 * (straight[3, :3] + straight[3, 6:])  # the elbow on the shoulder-wrist line
    with pytest.raises(SamplesFileError, match=r"r\.csv:5: the elbow lies on the shoulder-wrist line"):
        read_samples(write(tmp_path / "r.csv", straight))
    vertical = rows.copy()
    vertical[2, 6:] = vertical[2, :3] + [0.0, 0.0, -0.5]
    with pytest.raises(SamplesFileError, match=r"r\.csv:4: the shoulder-wrist line is vertical"):
        read_samples(write(tmp_path / "r.csv", vertical))
    short = rows.copy()
    short[0, 3:6] = short[0, :3] + [0.0, 0.01, 0.0]
    with pytest.raises(SamplesFileError, match=r"r\.csv:2: the upper arm is 10\.0 mm long"):
        read_samples(write(tmp_path / "r.csv", short))
    with pytest.raises(SamplesFileError, match="samples file not found"):
        read_samples(tmp_path / "none.csv")
    assert issubclass(SamplesFileError, dg.InputError)


def test_comments_and_blank_lines_are_skipped(tmp_path):
    text = write(tmp_path / "a.csv", arms(10)).read_text()
    lines = text.split("\n")
    (tmp_path / "b.csv").write_text("# recorded 2024\n" + lines[0] + "\n\n" + "\n".join(lines[1:]))
    assert read_samples(tmp_path / "b.csv").count == 10


def test_fit_human_output_checks(tmp_path, capsys):
    csv = write(tmp_path / "arms.csv", arms(12))
    assert main(["fit-human", str(csv), "--out", str(tmp_path / "m.txt")]) == 2
    assert "must end in .json" in capsys.readouterr().err
    other = tmp_path / "other.json"
    other.write_text('{"not": "a model"}')
    assert main(["fit-human", str(csv), "--out", str(other)]) == 2
    assert "exists and is not a drake-grasp human model" in capsys.readouterr().err
    assert main(["fit-human", str(csv)]) == 0  # beside the samples, named after them
    assert (tmp_path / "arms.human.json").is_file()
    assert main(["fit-human", str(csv)]) == 0  # our own model is replaced


def test_plot_human_compares_the_models(tmp_path, capsys):
    model = dg.ResponseSurface.fit(*np.split(arms(), 3, axis=1)).save(tmp_path / "me.json")
    png = tmp_path / "humans.png"
    assert main(["plot-human", "--out", str(png), "--human", "soechting-dark", "--human", str(model)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot-human", "--out", str(tmp_path / "all.png")]) == 0
    assert main(["plot-human", "--out", str(png), "--human", "nobody"]) == 2
    assert "unknown human model 'nobody'" in capsys.readouterr().err


def test_a_scene_names_a_fitted_model_beside_it(tmp_path):
    dg.ResponseSurface.fit(*np.split(arms(), 3, axis=1)).save(tmp_path / "me.json")
    scene = tmp_path / "s.yaml"
    scene.write_text(f"human: me.json\ntarget: {{mesh: {OBJECTS / 'box.obj'}}}\n")
    plan = dg.plan_scene(scene, options=dg.PlanOptions(plan_motion=False, max_candidates=4))
    from drake_grasp.station import StationSetup, build_station

    station = build_station(StationSetup(dg.get_robot("humanoid_right")))
    _, _, p_R = station.arm_points(station.q_full(plan.best.q))
    p_BR = station.pose(station.robot.body_frame).inverse().multiply(p_R)
    expected = true_elevation(p_BR * 0.58 / sum(station.arm_length()))
    assert plan.best.human_elbow_elevation_signed_deg == pytest.approx(np.degrees(expected), abs=1e-6)
