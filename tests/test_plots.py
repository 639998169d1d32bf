"""The figures show what the log holds: z, the moments and every robot in space, the paper's in the
plane; and no NaN in the printed metrics of a run shorter than the settle time."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin
import pytest

from coop_pin.app.compare import markdown_table, sensor_table
from coop_pin.app.plots import (
    figure_object_spatial,
    figure_setup,
    orientation_error_in_world,
    planar_pose,
    run_jobs,
)
from coop_pin.app.plots.setup import drawable_limit
from coop_pin.app.run import run_experiment
from coop_pin.app.runs import file_labels, read_run
from coop_pin.experiments import ExperimentConfig, paper_experiment, scene_experiment
from coop_pin.metrics import object_errors

PAPER_FIGURES = {
    "fig1_object.png", "fig2_force.png", "fig3_residual_s.png", "fig4_torque.png",
    "lyapunov.png", "parameters.png", "constraint_residual.png",
}  # fmt: skip


@pytest.fixture(scope="module")
def panda_run(panda_pair, tmp_path_factory):
    """A 0.2 s panda_pair run (a box in space, weld grasps), written with its figures."""
    folder = tmp_path_factory.mktemp("panda") / "run"
    run_experiment(scene_experiment(panda_pair, ExperimentConfig(duration=0.2)), folder)
    arrays, metadata, _ = read_run(folder)
    return folder, arrays, metadata


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """A 0.2 s run of the paper's planar scene, written with its figures."""
    folder = tmp_path_factory.mktemp("paper") / "run"
    run_experiment(paper_experiment(ExperimentConfig(duration=0.2)), folder)
    arrays, metadata, _ = read_run(folder)
    return folder, arrays, metadata


def draw(arrays, metadata, name):
    """The figure `name` of the run, drawn (close it after use)."""
    return run_jobs(arrays, figure_setup(metadata))[name]()


def lines_by_label(ax):
    return {line.get_label(): np.asarray(line.get_ydata(), dtype=float) for line in ax.lines}


def axis_by_ylabel(fig, ylabel):
    (ax,) = [ax for ax in fig.axes if ax.get_ylabel() == ylabel]
    return ax


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def test_the_orientation_error_is_log3_of_r_times_rd_transpose(rng):
    """Against Pinocchio's log3(R R_d^T), for random pairs, a quaternion's sign and equal ones."""
    quaternions = rng.normal(size=(40, 4))
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    pose = np.column_stack([np.zeros((40, 3)), quaternions[:20].repeat(2, axis=0)])
    pose_d = np.column_stack([np.zeros((40, 3)), quaternions[20:].repeat(2, axis=0)])
    pose_d[1::2, 3:] *= -1  # q and -q: the same rotation
    pose_d[-1] = pose[-1]  # no error
    error = orientation_error_in_world(pose, pose_d)
    for a, b, e in zip(pose, pose_d, error, strict=True):
        R, R_d = (pin.Quaternion(p[6], *p[3:6]).matrix() for p in (a, b))
        np.testing.assert_allclose(e, pin.log3(R @ R_d.T), atol=1e-9)
    assert np.all(error[-1] == 0.0)


def test_a_spatial_run_draws_figures_for_every_robot(panda_run):
    folder, arrays, metadata = panda_run
    per_robot = {"fig2_force", "fig3_residual_s", "fig4_torque"}
    expected = PAPER_FIGURES | {f"{f}_right.png" for f in per_robot}
    assert {p.name for p in folder.glob("*.png")} == expected
    for robot, suffix in (("left", ""), ("right", "_right")):
        for figure in per_robot:
            fig = draw(arrays, metadata, f"{figure}{suffix}.png")
            assert f" {robot} " in f"{fig.axes[0].get_title()} "


def test_fig1_in_space_shows_the_logged_z_and_the_orientation_error(panda_run):
    _, arrays, _ = panda_run
    fig = figure_object_spatial(arrays)
    z = lines_by_label(axis_by_ylabel(fig, "z [m]"))
    np.testing.assert_array_equal(z["actual"], arrays["object.pose"][:, 2])
    np.testing.assert_array_equal(z["desired"], arrays["object.pose_d"][:, 2])
    assert np.ptp(z["actual"]) > 1e-3  # the box is lifted: the series is not flat
    error = np.column_stack(
        [lines_by_label(axis_by_ylabel(fig, f"e_{a} [rad]"))["actual"] for a in "xyz"]
    )
    _, orientation = object_errors(arrays)  # the metric is the norm of the drawn vector
    np.testing.assert_allclose(np.linalg.norm(error, axis=1), orientation, atol=1e-9)


def test_a_weld_shows_its_moments_and_a_point_grasp_its_three_forces(panda_run):
    _, arrays, metadata = panda_run
    weld = draw(arrays, metadata, "fig2_force_right.png")
    labels = ["f_x [N]", "f_y [N]", "f_z [N]", "m_x [N m]", "m_y [N m]", "m_z [N m]"]
    assert [ax.get_ylabel() for ax in weld.axes] == labels
    for k, ax in enumerate(weld.axes):
        lines = lines_by_label(ax)
        np.testing.assert_array_equal(lines["measured"], arrays["right.wrench"][:, k])
        np.testing.assert_array_equal(lines["desired"], arrays["right.wrench_d"][:, k])
    point = dict(metadata, robots=[r | {"task_axes": [0, 1, 2]} for r in metadata["robots"]])
    for name in ("fig2_force.png", "fig2_force_right.png"):
        assert [ax.get_ylabel() for ax in draw(arrays, point, name).axes] == labels[:3]


def test_the_torque_figure_draws_the_effort_limits(panda_run, panda_pair):
    _, arrays, metadata = panda_run
    for k, (robot, suffix) in enumerate((("left", ""), ("right", "_right"))):
        limits = panda_pair.robots[k].model.effortLimit
        assert metadata["robots"][k]["effort_limit"] == limits.tolist()
        lines = lines_by_label(draw(arrays, metadata, f"fig4_torque{suffix}.png").axes[0])
        for j, limit in enumerate(limits):
            np.testing.assert_array_equal(lines[f"{j + 1}"], arrays[f"{robot}.tau"][:, j])
            np.testing.assert_array_equal(lines[f"_limit {j + 1} +"], [limit, limit])
            np.testing.assert_array_equal(lines[f"_limit {j + 1} -"], [-limit, -limit])
        assert len(lines) == 3 * limits.size


def test_a_limit_of_zero_or_infinity_or_none_is_not_drawn(panda_run):
    _, arrays, metadata = panda_run
    limits = [87.0, 0.0, math.inf, None, -1.0, True, 12.0]
    assert [drawable_limit(v) for v in limits] == [87.0, None, None, None, None, None, 12.0]
    odd = dict(metadata, robots=[metadata["robots"][0] | {"effort_limit": limits}])
    lines = lines_by_label(draw(arrays, odd, "fig4_torque.png").axes[0])
    assert sorted(k for k in lines if k.startswith("_limit")) == [
        "_limit 1 +", "_limit 1 -", "_limit 7 +", "_limit 7 -"
    ]  # fmt: skip
    older = dict(metadata, robots=[{"name": r["name"]} for r in metadata["robots"]])
    lines = lines_by_label(draw(arrays, older, "fig4_torque.png").axes[0])  # no limits recorded
    assert not [k for k in lines if k.startswith("_limit")]


def test_a_planar_run_keeps_the_papers_figures_1_to_4(paper_run):
    folder, arrays, metadata = paper_run
    per_robot = {"fig2_force", "fig3_residual_s", "fig4_torque"}
    assert {p.name for p in folder.glob("*.png")} == PAPER_FIGURES | {
        f"{f}_robot2.png" for f in per_robot
    }
    fig1 = draw(arrays, metadata, "fig1_object.png")
    assert [ax.get_ylabel() for ax in fig1.axes] == ["x [m]", "y [m]", "theta (yaw) [rad]"]
    for k, ax in enumerate(fig1.axes):
        lines = lines_by_label(ax)
        np.testing.assert_array_equal(lines["actual"], planar_pose(arrays["object.pose"])[:, k])
        np.testing.assert_array_equal(lines["desired"], planar_pose(arrays["object.pose_d"])[:, k])
    fig2 = draw(arrays, metadata, "fig2_force.png")
    assert fig2.axes[0].get_title() == "Fig. 2: force on robot1 by the object"
    assert [ax.get_ylabel() for ax in fig2.axes] == ["f_x [N]", "f_y [N]"]
    for k, ax in enumerate(fig2.axes):
        np.testing.assert_array_equal(lines_by_label(ax)["measured"], arrays["robot1.wrench"][:, k])
    for name, key in (("fig3_residual_s.png", "robot1.s"), ("fig4_torque.png", "robot1.tau")):
        lines = lines_by_label(draw(arrays, metadata, name).axes[0])
        assert list(lines) == ["1", "2", "3"]  # one line per joint, no limit lines
        for j in range(3):
            np.testing.assert_array_equal(lines[f"{j + 1}"], arrays[key][:, j])


def test_robot_names_become_safe_distinct_file_name_parts():
    assert file_labels(["left", "arm 2/b"]) == ["left", "arm_2_b"]
    assert file_labels(["a/b", "a b"]) == ["1_a_b", "2_a_b"]


def test_the_comparison_tables_of_a_run_shorter_than_the_settle_time_say_so():
    row = {
        "label": "a 1 s run", "duration": 1.0, "object_error_final": 1e-3,
        "object_error_max_after_settle": math.nan, "force_error_final": 0.5,
        "torque_rms": 60.0, "torque_chatter_rms": 0.2,
    }  # fmt: skip
    failed = row | {"label": "diverged", "duration": 5.0, "object_error_final": math.nan}
    for table in (markdown_table([row, failed]), sensor_table([row, failed])):
        assert "nan" not in table.lower()
        assert "| a 1 s run |" in table and "n/a (run shorter than 4 s)" in table
    assert "| diverged | n/a | n/a |" in markdown_table([failed])
    longer = row | {"label": "a 5 s run", "duration": 5.0, "object_error_max_after_settle": 2e-3}
    assert "| a 5 s run | 1.00e-03 | 2.00e-03 |" in markdown_table([longer])


def test_a_run_draws_the_same_files_as_plot_draws_from_its_log(paper_run, tmp_path):
    """The run's figures, drawn once its data files are written: the PNG bytes that
    `write_figures` (`coop-pin plot`) draws from the folder's log, and no temporary file."""
    from coop_pin.app.plots import write_figures

    folder, arrays, metadata = paper_run
    paths = write_figures(arrays, metadata, tmp_path)
    assert [p.name for p in paths] == list(run_jobs(arrays, figure_setup(metadata)))
    assert len(paths) == 10
    drawn = {p.name: p.read_bytes() for p in folder.glob("*.png")}
    assert drawn == {p.name: p.read_bytes() for p in paths}
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_run_without_figures_never_imports_matplotlib(tmp_path):
    """`--no-plots`: the run's process leaves matplotlib (about a second to import) alone."""
    import subprocess
    import sys

    code = (
        "import sys; from coop_pin.experiments import ExperimentConfig, paper_experiment; "
        "from coop_pin.app.run import run_experiment; "
        f"run_experiment(paper_experiment(ExperimentConfig(duration=0.05)), {str(tmp_path)!r}, "
        "plots=False); print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
    assert not list(tmp_path.glob("*.png"))
    read_run(tmp_path)  # whole: the manifest checks every file


def _failing_second_figure(error):
    """run_jobs with its second figure raising `error`."""

    def jobs(arrays, setup):
        out = dict(run_jobs(arrays, setup))
        second = list(out)[1]

        def fail():
            raise error

        out[second] = fail
        return out

    return jobs


def test_a_figure_that_fails_is_left_out_and_named(paper_run, tmp_path, monkeypatch):
    """The others are written, then FiguresNotDrawn names it; an output error is raised."""
    import errno

    import coop_pin.app.plots.write as write
    from coop_pin.errors import FiguresNotDrawn, OutputWriteError

    _, arrays, metadata = paper_run
    names = list(run_jobs(arrays, figure_setup(metadata)))
    monkeypatch.setattr(write, "run_jobs", _failing_second_figure(ValueError("a bad figure")))
    with pytest.raises(FiguresNotDrawn, match="ValueError: a bad figure") as raised:
        write.write_figures(arrays, metadata, tmp_path)
    assert raised.value.failed == {names[1]: "ValueError: a bad figure"}
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(set(names) - {names[1]})
    assert sorted(raised.value.paths) == sorted(tmp_path.glob("*.png"))
    full = OutputWriteError("disk full", tmp_path / "x.png", errno.ENOSPC)
    full.__cause__ = OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "x.png"))
    monkeypatch.setattr(write, "run_jobs", _failing_second_figure(full))
    with pytest.raises(OutputWriteError, match="disk full") as stopped:  # the file system: raised
        write.write_figures(arrays, metadata, tmp_path)
    assert stopped.value.errno == errno.ENOSPC and stopped.value.path == tmp_path / "x.png"
    cause = stopped.value.__cause__  # kept for the caller, with the errno
    assert isinstance(cause, OSError) and cause.errno == errno.ENOSPC


def test_a_run_whose_figure_fails_keeps_its_folder_and_says_which(tmp_path, monkeypatch):
    import coop_pin.app.plots.write as write

    monkeypatch.setattr(write, "run_jobs", _failing_second_figure(OverflowError("too big")))
    folder = tmp_path / "run"
    summary = run_experiment(paper_experiment(ExperimentConfig(duration=0.05)), folder)
    assert summary.status == "completed"
    assert list(summary.figures_not_drawn.values()) == ["OverflowError: too big"]
    arrays, _, manifest = read_run(folder)  # the folder is whole: the manifest checks it
    assert arrays["t"].size == 51 and len(list(folder.glob("*.png"))) == len(PAPER_FIGURES) + 2


def test_a_full_disk_while_a_run_draws_keeps_the_run_and_names_the_figures_left(
    tmp_path, monkeypatch
):
    """The data files are in place before the first figure: no rescue, the rest is named."""
    import errno
    import tempfile

    import coop_pin.app.plots.write as write
    from coop_pin.app.runs import write_error

    spare = tmp_path / "spare"
    spare.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(spare))
    real, written = write.atomic_write, []

    def full_after_one(path, fill, dir_fd=None):
        if written:
            raise write_error(OSError(errno.ENOSPC, "No space left on device"), path)
        written.append(path.name)
        real(path, fill, dir_fd=dir_fd)

    monkeypatch.setattr(write, "atomic_write", full_after_one)
    folder = tmp_path / "run"
    summary = run_experiment(paper_experiment(ExperimentConfig(duration=0.05)), folder)
    arrays, metadata, _ = read_run(folder)  # whole: the manifest checks it
    names = list(run_jobs(arrays, figure_setup(metadata)))
    assert summary.status == "completed" and summary.folder == folder
    assert written == names[:1] and sorted(summary.figures_not_drawn) == sorted(names[1:])
    assert set(summary.figures_not_drawn.values()) == {
        "OutputWriteError: no space left on device (ENOSPC)"
    }
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["manifest.json", "metadata.json", "metrics.json", "trajectory.npz", *written]
    )
    assert list(spare.iterdir()) == []  # nothing rescued: the run is where it was asked to be


def test_a_diverged_runs_lyapunov_function_is_drawn_capped(tmp_path):
    """V up to 1e274 (a diverged Panda pair) overflows matplotlib's log ticks: drawn at 1e200."""
    from coop_pin.app.plots.series import LOG_TOP, figure_lyapunov, log_drawable

    t = np.linspace(0.0, 1.0, 200)
    V = np.exp(np.linspace(0.0, 632.0, 200))  # 2.7 ... 1e274
    V[-1] = np.inf
    fig = figure_lyapunov({"t": t, "a.V": V, "b.V": V[::-1]}, ["a", "b"])
    fig.savefig(tmp_path / "v.png")  # raised OverflowError before the cap
    assert fig.axes[0].get_title().endswith("capped at 1e+200")
    drawn, above = log_drawable(V)
    assert above and np.nanmax(drawn) == LOG_TOP and np.isnan(drawn[-1])
    np.testing.assert_array_equal(drawn[:50], V[:50])


@pytest.mark.parametrize("run", ["paper_run", "panda_run"])
def test_no_figure_of_a_run_is_written_with_a_label_cut_off(run, request):
    """No label leaves the figure and no two plots' labels overlap, in every figure written.

    (The Panda's 0.2 s run has a log axis over less than a decade, whose minor tick labels,
    "1.9 x 10^0", are too wide for the margins: that figure is laid out tight.)
    """
    from coop_pin.app.plots.layout import fits, png

    _, arrays, metadata = request.getfixturevalue(run)
    for name, job in run_jobs(arrays, figure_setup(metadata)).items():
        fig = job()
        png(fig)
        assert fits(fig), name
        plt.close(fig)


def _wide_labels(columns=1):
    """A grid whose y tick labels are eight characters wide ("-0.00125") and its y labels long."""
    from coop_pin.app.plots.layout import fixed_margins

    fig, axes = plt.subplots(2, columns, figsize=(7, 4), squeeze=False, sharex=True)
    for ax in axes.flat:
        ax.plot([0.0, 1.0], [-0.00125, 0.00125])
        ax.set_ylabel("a rather long label [N m]")
    fixed_margins(fig)
    return fig


@pytest.mark.parametrize("columns", [1, 2])
def test_labels_that_do_not_fit_the_margins_get_a_tight_layout(columns):
    """Cut off at the left (one column), or reaching the next plot (two): drawn again, tight."""
    from coop_pin.app.plots.layout import DPI, _draw, fits, png

    fig = _wide_labels(columns)
    fig.set_dpi(DPI)
    _draw(fig)
    assert not fits(fig)
    before = [ax.get_position().bounds for ax in fig.axes]
    drawn = png(fig)
    assert drawn.startswith(b"\x89PNG") and fits(fig)
    assert [ax.get_position().bounds for ax in fig.axes] != before  # laid out again


def test_a_figure_that_fits_is_drawn_once_as_laid_out(paper_run, monkeypatch):
    import coop_pin.app.plots.layout as layout

    _, arrays, metadata = paper_run
    fig = run_jobs(arrays, figure_setup(metadata))["fig1_object.png"]()
    before = [ax.get_position().bounds for ax in fig.axes]
    drawn = []
    monkeypatch.setattr(layout, "_draw", lambda f: drawn.append(f) or b"\x89PNG")
    monkeypatch.setattr(layout, "fits", lambda f: True)
    layout.png(fig)
    assert len(drawn) == 1 and [ax.get_position().bounds for ax in fig.axes] == before


def test_figures_of_a_library_run_leave_the_sessions_backend_and_pyplot_alone(tmp_path):
    """A notebook's inline plots keep working after cp.draw_figures (no matplotlib.use, no
    pyplot state): the figures are drawn on their own Agg canvas."""
    import subprocess
    import sys

    probe = (
        "import sys, matplotlib\n"
        "matplotlib.use('svg')\n"
        "import coop_pin as cp\n"
        "e = cp.experiment('paper', duration=0.05)\n"
        f"paths = cp.draw_figures(e, e.run(), {str(tmp_path)!r})\n"
        "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules, len(paths))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    backend, pyplot, count = out.stdout.split()
    assert backend == "svg" and pyplot == "False" and int(count) >= 4
    assert (tmp_path / "fig1_object.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
