"""Nothing lost: strict, portable metadata; a run folder is one run; output paths checked before
a run; damaged folders refused in one line; signals stop a run and never lose its folder."""

import errno
import json
import shutil

import pytest
from test_cli import ARM_URDF, SCENE_TOML

from coop_pin.cli import main
from coop_pin.exceptions import OutputWriteError


def strict_load(path):
    """JSON as RFC 8259 has it: NaN, Infinity and -Infinity are refused."""

    def refuse(name):
        raise AssertionError(f"{path} holds {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_a_run_shorter_than_the_settle_time_writes_null_not_nan(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "paper", "--duration", "1", "--out", str(out), "--no-plots", "--quiet"]
    assert main(args) == 0
    assert "max after 4 s n/a" in capsys.readouterr().out
    metrics = strict_load(out / "metrics.json")
    assert metrics["object_position_error_max_after_settle"] is None
    assert metrics["robots"]["robot1"]["force_error_max_after_settle"] is None
    assert metrics["object_position_error_final"] > 0.0  # the defined ones stay numbers
    assert strict_load(out / "metadata.json")["status"] == "completed"


def test_plot_and_play_work_from_another_directory(tmp_path, monkeypatch, capsys):
    """The scene file is given relative to the directory of the run; plot and play run elsewhere."""
    here, elsewhere = tmp_path / "here", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    (here / "lanky.urdf").write_text(ARM_URDF)
    (here / "lanky_pair.toml").write_text(SCENE_TOML)
    monkeypatch.chdir(here)
    args = ["run", "lanky_pair.toml", "--duration", "0.2", "--out", "run", "--no-plots"]
    assert main([*args, "--quiet"]) == 0
    meta = strict_load(here / "run" / "metadata.json")
    sources = [r["source"] for r in meta["scene_spec"]["robots"]]
    assert sources == [str(here / "lanky.urdf")] * 2
    assert meta["robots"][0]["urdf"] == str(here / "lanky.urdf")
    shutil.move(here / "run", elsewhere / "run")  # a run folder moves; its scene stays found
    monkeypatch.chdir(elsewhere)
    assert main(["plot", "run"]) == 0
    assert (elsewhere / "run" / "fig1_object.png").is_file()
    assert main(["play", "run", "--html", "run.html"]) == 0
    assert (elsewhere / "run.html").stat().st_size > 1e5
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_json_files_are_strict(tmp_path, value):
    import numpy as np

    from coop_pin.log import write_json

    path = tmp_path / "x.json"
    write_json(path, {"a": value, "b": [1.0, np.float64(value)], "c": np.array([value, 2.0])})
    assert strict_load(path) == {"a": None, "b": [1.0, None], "c": [None, 2.0]}


# --- A run folder is one run ----------------------------------------------------------------


def run_cli(folder, *extra, duration="0.05"):
    return main(["run", "paper", "--duration", duration, "--out", str(folder), "--quiet", *extra])


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A complete 0.05 s paper run (51 samples, with figures), copied by tests that damage it."""
    folder = tmp_path_factory.mktemp("short") / "run"
    assert run_cli(folder) == 0
    return folder


def test_every_file_of_a_run_carries_its_id_and_the_manifest_checks_them(short_run):
    import hashlib

    from coop_pin.log import read_run

    manifest = strict_load(short_run / "manifest.json")
    run_id = manifest["run_id"]
    assert len(run_id) == 32 and manifest["samples"] == 51
    assert strict_load(short_run / "metadata.json")["run_id"] == run_id
    assert strict_load(short_run / "metrics.json")["run_id"] == run_id
    for name, entry in manifest["files"].items():
        data = (short_run / name).read_bytes()
        assert entry == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    arrays, metadata, _ = read_run(short_run)
    assert arrays["t"].size == metadata["samples"] == 51


def test_a_new_run_replaces_the_folder_whole_and_leaves_nothing_beside_it(tmp_path):
    out = tmp_path / "run"
    assert run_cli(out) == 0
    first = strict_load(out / "manifest.json")["run_id"]
    (out / "notes.txt").write_text("inside a run folder, replaced with it")
    assert run_cli(out, "--no-plots") == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "manifest.json", "metadata.json", "metrics.json", "trajectory.npz",
    ]  # fmt: skip
    assert strict_load(out / "manifest.json")["run_id"] != first
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging or old folder left


def test_without_the_exchange_the_previous_folder_is_renamed_aside(tmp_path, monkeypatch):
    from coop_pin.log import folder as run_folder

    monkeypatch.setattr(run_folder, "_exchange", lambda a, b: False)
    out = tmp_path / "run"
    assert run_cli(out) == 0 and run_cli(out, "--no-plots") == 0
    assert not list(out.glob("*.png")) and [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_folder_that_mixes_two_runs_is_refused_in_one_line(short_run, tmp_path, capsys):
    other = tmp_path / "other"
    assert run_cli(other, "--no-plots", duration="0.04") == 0
    for name in ("trajectory.npz", "metadata.json", "metrics.json"):
        mixed = tmp_path / f"mixed_{name}"
        shutil.copytree(short_run, mixed)
        shutil.copy(other / name, mixed / name)
        capsys.readouterr()
        assert main(["plot", str(mixed)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{mixed / name} does not belong to this run" in err


def test_a_folder_without_a_manifest_is_refused(short_run, tmp_path, capsys):
    old = tmp_path / "old"
    shutil.copytree(short_run, old)
    (old / "manifest.json").unlink()
    assert main(["plot", str(old)]) == 2
    assert "has no manifest.json: it was written by an older coop-pin" in capsys.readouterr().err
    assert run_cli(old, "--no-plots") == 0  # such a folder may be replaced by a new run
    assert (old / "manifest.json").is_file() and not list(old.glob("*.png"))


def test_plot_writes_into_the_folder_it_read_even_if_it_is_replaced(short_run, tmp_path):
    from coop_pin.log import RunFolder
    from coop_pin.plots import write_figures

    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    for png in out.glob("*.png"):
        png.unlink()
    with RunFolder(out) as folder:
        run = folder.read()
        assert run_cli(out, "--no-plots") == 0  # another run takes the folder's place
        with pytest.raises(OutputWriteError) as error:  # the folder read is gone
            write_figures(run.arrays, run.robots, folder.path, dir_fd=folder.fd)
    assert error.value.errno == errno.ENOENT
    assert not list(out.glob("*.png"))  # the new run got none of the old run's figures
