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


# --- Output paths -----------------------------------------------------------------------------


@pytest.fixture()
def no_run(monkeypatch):
    """Fail the test if the command builds the experiment (a bad path must cost no computation)."""
    import coop_pin.cli

    def refuse(args):
        raise AssertionError("the experiment was built despite a bad output path")

    monkeypatch.setattr(coop_pin.cli, "_experiment_for", refuse)


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coop-pin: error: ") and "Traceback" not in err
    return err


def char_device(path):
    """A null character device node in the test's own folder (needs root; else skip)."""
    import os
    import stat

    try:
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("making a device node needs root")
    return path


def special_files(tmp_path):
    """A FIFO, a character device node, a symbolic link to a file, and a directory."""
    import os

    os.mkfifo(tmp_path / "fifo")
    char_device(tmp_path / "device")
    (tmp_path / "real.html").write_text("the link's target")
    (tmp_path / "link").symlink_to(tmp_path / "real.html")
    (tmp_path / "folder").mkdir()
    return {
        "fifo": "FIFO (named pipe)", "device": "character device", "link": "symbolic link",
        "folder": "directory",
    }  # fmt: skip


def fingerprint(path):
    import os

    info = os.lstat(path)
    return info.st_ino, info.st_mode, info.st_rdev, info.st_size, info.st_mtime_ns


def test_html_onto_a_fifo_a_device_a_link_or_a_folder_is_refused_before_the_run(
    tmp_path, capsys, no_run
):
    for name, kind in special_files(tmp_path).items():
        before = fingerprint(tmp_path / name)
        html = str(tmp_path / name)
        assert main(["run", "paper", "--out", str(tmp_path / "run"), "--html", html]) == 2
        assert f"{tmp_path / name} is a {kind}" in one_line_error(capsys)
        assert fingerprint(tmp_path / name) == before
    assert (tmp_path / "real.html").read_text() == "the link's target"
    assert not (tmp_path / "run").exists()


def test_play_html_onto_a_special_file_is_refused_and_leaves_it(short_run, tmp_path, capsys):
    for name, kind in special_files(tmp_path).items():
        before = fingerprint(tmp_path / name)
        assert main(["play", str(short_run), "--html", str(tmp_path / name)]) == 2
        assert f"is a {kind}" in one_line_error(capsys)
        assert fingerprint(tmp_path / name) == before


def test_out_that_is_not_a_run_folder_is_refused_before_the_run(tmp_path, capsys, no_run):
    import os

    (tmp_path / "file").write_text("keep me")
    os.mkfifo(tmp_path / "fifo")
    char_device(tmp_path / "device")
    (tmp_path / "target").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "target")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("keep me too")
    expected = {
        "file": "is a regular file, not a folder", "fifo": "is a FIFO (named pipe), not a folder",
        "device": "is a character device, not a folder", "link": "is a symbolic link (to ",
        "mine": "is neither empty nor a run folder (it holds thesis.tex)",
    }  # fmt: skip
    for name, text in expected.items():
        before = fingerprint(tmp_path / name)
        assert main(["run", "paper", "--out", str(tmp_path / name)]) == 2
        assert text in one_line_error(capsys)
        assert fingerprint(tmp_path / name) == before
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "keep me too"
    assert main(["run", "paper", "--out", str(tmp_path / "file" / "run")]) == 2
    assert "is a regular file, not a folder; pass a path inside a folder" in one_line_error(capsys)


@pytest.fixture()
def tmpfs(tmp_path):
    """mount(options) -> a tiny tmpfs at a folder of the test's own (needs root; else skip)."""
    import subprocess

    mounted = []

    def mount(options):
        point = tmp_path / f"mnt{len(mounted)}"
        point.mkdir()
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)],
            capture_output=True, text=True,
        )  # fmt: skip
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
        mounted.append(point)
        return point

    yield mount
    for point in mounted:
        subprocess.run(["umount", str(point)], check=True)


def test_a_read_only_file_system_is_reported_before_the_run(tmpfs, capsys, no_run):
    read_only = tmpfs("ro,size=64k")
    assert main(["run", "paper", "--out", str(read_only / "run")]) == 2
    assert "read-only file system (EROFS)" in one_line_error(capsys)
    assert (
        main(
            [
                "run",
                "paper",
                "--out",
                str(read_only.parent / "r"),
                "--html",
                str(read_only / "p.html"),
            ]
        )
        == 2
    )
    assert "read-only file system (EROFS)" in one_line_error(capsys)


def test_no_permission_is_reported_before_the_run(tmp_path, monkeypatch, capsys, no_run):
    """Root writes anywhere: the refusal of a folder without write permission is simulated."""
    import os

    real_open = os.open

    def refusing_open(path, *args, **kwargs):
        if ".coop-pin-probe-" in str(path):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", refusing_open)
    assert main(["run", "paper", "--out", str(tmp_path / "run")]) == 2
    err = one_line_error(capsys)
    assert "permission denied (EACCES)" in err and "nothing was computed" in err


def test_a_full_disk_after_the_run_saves_it_in_the_temp_directory(
    tmpfs, tmp_path, monkeypatch, capsys
):
    import tempfile

    from coop_pin.log import read_run

    full = tmpfs("size=64k")  # the 0.3 s log is about 230 kB
    spare = tmp_path / "spare"
    spare.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(spare))
    assert run_cli(full / "run", duration="0.3") == 2
    err = one_line_error(capsys)
    assert f"cannot write {full / 'run'}: no space left on device (ENOSPC)" in err
    rescued = next(spare.iterdir())
    assert f"the run was saved in {rescued}/ instead" in err
    arrays, metadata, _ = read_run(rescued)
    assert metadata["status"] == "completed" and arrays["t"].size == 301
    assert list(full.iterdir()) == []  # the staging folder was removed, nothing half-written


def test_when_the_rescue_fails_too_the_metrics_are_printed(tmpfs, monkeypatch, capsys):
    import tempfile

    full = tmpfs("size=64k")
    (full / "spare").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(full / "spare"))
    assert run_cli(full / "run", duration="0.3") == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1
    assert (
        "failed too" in captured.err
        and "the trajectory is lost, its metrics follow" in captured.err
    )
    assert "run completed, not written to" in captured.out
    assert "object position error: final " in captured.out and "robot1: force error" in captured.out
    assert sorted(p.name for p in full.iterdir()) == ["spare"] and not list(
        (full / "spare").iterdir()
    )
