"""Nothing lost: strict, portable metadata; a run folder is one run; output paths checked before
a run; damaged folders refused in one line; signals stop a run and never lose its folder."""

import errno
import json
import shutil

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from terminal import ctrl_c_as_in_a_terminal
from test_cli import ARM_URDF, SCENE_TOML

from coop_pin.app.cli import main
from coop_pin.errors import OutputWriteError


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

    from coop_pin.app.runs import write_json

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

    from coop_pin.app.runs import read_run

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


def hashes(folder):
    """Every file under `folder` (hidden ones too): its kind and its bytes' SHA-256."""
    import hashlib
    import os

    found = {}
    for path in sorted(folder.rglob("*")):
        mode = os.lstat(path).st_mode
        data = path.read_bytes() if path.is_file() and not path.is_symlink() else b""
        found[str(path.relative_to(folder))] = (mode, hashlib.sha256(data).hexdigest())
    return found


def test_a_run_folder_is_replaced_whole_and_only_while_it_holds_only_its_runs_files(
    tmp_path, monkeypatch, capsys
):
    """A verified run folder (its figures and a figure's leftover temporary file included) is
    replaced whole: nothing of the previous run remains. Once it holds a file of the user's,
    the next run is refused before it starts and the folder is left as it is."""
    import coop_pin.app.cli

    out = tmp_path / "run"
    assert run_cli(out) == 0
    first = strict_load(out / "manifest.json")["run_id"]
    (out / ".fig1_object.png.0123456789ab.tmp").write_bytes(b"a figure cut short by a kill")
    assert run_cli(out, "--no-plots") == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "manifest.json", "metadata.json", "metrics.json", "trajectory.npz",
    ]  # fmt: skip
    assert strict_load(out / "manifest.json")["run_id"] != first
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging or previous folder left
    (out / "notes.txt").write_text("my notes, kept in the run folder")
    before = hashes(out)
    monkeypatch.setattr(coop_pin.app.cli, "_experiment_for", no_experiment)
    capsys.readouterr()
    assert run_cli(out, "--no-plots") == 2
    err = one_line_error(capsys)
    assert f"the run folder {out} also holds files that are not its run's (notes.txt)" in err
    assert "pass a new folder, or move your files" in err
    assert hashes(out) == before and [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_file_put_in_while_the_run_is_written_sends_the_previous_run_back(tmp_path, capsys):
    """The user's file lands in the folder after the last check by path: the previous run is
    renamed aside, found holding it, and renamed back; the new run stays whole beside it."""
    from coop_pin.app.runs import folder as run_folder
    from coop_pin.app.runs import read_run

    out = tmp_path / "run"
    assert run_cli(out, "--no-plots") == 0
    first = strict_load(out / "manifest.json")["run_id"]
    real_check = run_folder.check_run_target

    def check_then_a_file_arrives(target):
        real_check(target)
        (target / "notes.txt").write_text("just saved")

    run_folder.check_run_target = check_then_a_file_arrives
    try:
        assert run_cli(out, "--no-plots") == 2
    finally:
        run_folder.check_run_target = real_check
    err = one_line_error(capsys)
    assert "also holds files that are not its run's (notes.txt)" in err
    assert (out / "notes.txt").read_text() == "just saved"
    assert read_run(out)[1]["run_id"] == first
    staging = [p for p in tmp_path.iterdir() if p.name != "run"]
    assert len(staging) == 1 and f"the finished run is kept in {staging[0]}" in err
    assert read_run(staging[0])[1]["run_id"] != first


def test_a_reader_between_the_two_renames_reads_the_previous_run(short_run, tmp_path):
    """While a run replaces a folder, the target is absent for a moment and the previous run is
    complete under its aside name: a reader that comes then reads it there, whole."""
    import os

    from coop_pin.app.runs import RunFolder

    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    os.rename(out, tmp_path / ".run.coop-pin-old-0123456789abcdef0123456789abcdef")
    with RunFolder(out) as folder:
        run = folder.read()
    assert run.run_id == strict_load(short_run / "manifest.json")["run_id"]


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
    before = hashes(old)
    assert run_cli(old, "--no-plots") == 2  # not verified as a run's: a new run does not replace it
    err = one_line_error(capsys)
    assert (
        f"the folder {old} is neither empty nor a run folder" in err and "no manifest.json" in err
    )
    assert hashes(old) == before


def test_a_reader_whose_folder_is_replaced_under_it_reads_the_new_run_whole(short_run, tmp_path):
    from coop_pin.app.runs import RunFolder

    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    with RunFolder(out) as folder:  # opened, then another run takes the folder's place
        assert run_cli(out, "--no-plots", duration="0.02") == 0
        run = folder.read()
    assert run.samples == 21 and run.run_id == strict_load(out / "manifest.json")["run_id"]


def test_a_reader_whose_folder_is_replaced_twice_while_read_says_so_in_one_line(
    short_run, tmp_path
):
    """Read once more after a replacement, and replaced again meanwhile: one line, no mix."""
    import os

    from coop_pin.app.runs import RunFolder
    from coop_pin.errors import RunFolderError

    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    gone = iter(range(2))

    def replace():  # a new folder at the path, then the old one removed (as a run does)
        aside = tmp_path / f"gone{next(gone)}"
        os.rename(out, aside)
        shutil.copytree(short_run, out, ignore=shutil.ignore_patterns("*.png"))
        shutil.rmtree(aside)

    with RunFolder(out) as folder:
        replace()
        opened = folder._open_folder

        def open_then_replaced():
            fd = opened()
            replace()
            return fd

        folder._open_folder = open_then_replaced
        with pytest.raises(RunFolderError) as error:
            folder.read()
    assert str(error.value) == (
        f"{out} changed while it was read (other runs replaced it meanwhile): read it again "
        "once no run is writing it"
    )


def test_plot_writes_into_the_folder_it_read_even_if_it_is_replaced(short_run, tmp_path):
    from coop_pin.app.plots import write_figures
    from coop_pin.app.runs import RunFolder

    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    for png in out.glob("*.png"):
        png.unlink()
    with RunFolder(out) as folder:
        run = folder.read()
        assert run_cli(out, "--no-plots") == 0  # another run takes the folder's place
        with pytest.raises(OutputWriteError) as error:  # the folder read is gone
            write_figures(run.arrays, run.metadata, folder.path, dir_fd=folder.fd)
    assert error.value.errno == errno.ENOENT
    assert not list(out.glob("*.png"))  # the new run got none of the old run's figures


# --- Output paths -----------------------------------------------------------------------------


def no_experiment(args):
    raise AssertionError("the experiment was built despite a bad output path")


@pytest.fixture()
def no_run(monkeypatch):
    """Fail the test if the command builds the experiment (a bad path must cost no computation)."""
    import coop_pin.app.cli

    monkeypatch.setattr(coop_pin.app.cli, "_experiment_for", no_experiment)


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


def test_a_file_of_the_users_is_never_replaced_by_a_playback_or_a_table(
    short_run, tmp_path, capsys, no_run, no_sweep
):
    notes, table = tmp_path / "notes.txt", tmp_path / "data.csv"
    notes.write_text("my notes\n")
    table.write_text("a,b\n1,2\n")
    refused = [
        (["run", "paper", "--out", str(tmp_path / "run"), "--html", str(notes)], "playback"),
        (["play", str(short_run), "--html", str(notes)], "playback"),
        (["sweep", "paper", "--out", str(table), "--duration", "0.01"], "sweep table"),
        (["sweep", "paper", "--out", str(notes), "--duration", "0.01"], "sweep table"),
    ]
    for args, what in refused:
        assert main(args) == 2
        err = one_line_error(capsys)
        assert f"is not recognized as a {what}" in err and "coop-pin wrote" in err, err
        assert "new name" in err, err
    assert notes.read_text() == "my notes\n" and table.read_text() == "a,b\n1,2\n"
    assert not (tmp_path / "run").exists()


def test_a_playback_or_a_table_coop_pin_wrote_is_replaced(short_run, tmp_path, capsys):
    from coop_pin.app.sweep import RESULT_COLUMNS, _RowFile, check_output

    html = tmp_path / "run.html"
    for _ in range(2):  # the second replaces the first
        assert main(["play", str(short_run), "--html", str(html)]) == 0
    assert "wrote" in capsys.readouterr().out
    table = tmp_path / "sweep.csv"
    with _RowFile(table, ["point", "gains.ell", *RESULT_COLUMNS]) as rows:
        rows.append({"point": 0, "gains.ell": 60.0, "status": "completed"})
    assert check_output(table) == table  # a sweep's table: replaced by the next
    (tmp_path / "empty.csv").touch()
    assert check_output(tmp_path / "empty.csv") == tmp_path / "empty.csv"  # holds nothing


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
        "mine": "is neither empty nor a run folder (it holds thesis.tex; no manifest.json)",
    }  # fmt: skip
    for name, text in expected.items():
        before = fingerprint(tmp_path / name)
        assert main(["run", "paper", "--out", str(tmp_path / name)]) == 2
        assert text in one_line_error(capsys)
        assert fingerprint(tmp_path / name) == before
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "keep me too"
    assert main(["run", "paper", "--out", str(tmp_path / "file" / "run")]) == 2
    assert "is a regular file, not a folder; pass a path inside a folder" in one_line_error(capsys)


# A folder of the user's given as --out: never changed, whatever its files are named.
NAMED_LIKE_OURS = [
    "manifest.json", "trajectory.npz", "metadata.json", "metrics.json", "fig1_object.png",
    "lyapunov.png", "fig2_force_robot2.png",
]  # fmt: skip
VERIFIED_BY = {"manifest.json", "metadata.json", "metrics.json"}
USERS_RUN_ID, OTHER_RUN_ID = "1" * 32, "2" * 32


def not_a_paper_runs(name):
    from coop_pin.app.runs.contract import is_owned, owned_names

    return name not in (".", "..") and not is_owned(name, owned_names(["robot1", "robot2"]))


USERS_NAMES = st.from_regex(r"\.?[A-Za-z0-9_][A-Za-z0-9_.-]{0,11}", fullmatch=True).filter(
    not_a_paper_runs
)


def users_content(name):
    """Bytes of the user's; for the files a run is verified by, JSON much like a run's own."""
    if name == "manifest.json":
        listed = {n: {"bytes": 0, "sha256": "0" * 64} for n in DATA if n != "manifest.json"}
        manifest = {
            "format": "coop-pin run folder", "version": 1, "run_id": USERS_RUN_ID, "samples": 1,
            "files": listed,
        }  # fmt: skip
        return st.one_of(st.binary(max_size=64), st.just(json.dumps(manifest).encode()))
    if name in VERIFIED_BY:
        return st.one_of(
            st.binary(max_size=64), st.just(json.dumps({"run_id": OTHER_RUN_ID}).encode())
        )
    return st.binary(max_size=64)


@st.composite
def users_folders(draw):
    """(over a copy of a complete run?, {name: bytes}): files named like coop-pin's and files of
    the user's own names; never a run folder holding only its run's files, nor an empty one."""
    on_a_run = draw(st.booleans())
    like_ours = draw(st.lists(st.sampled_from(NAMED_LIKE_OURS), unique=True, max_size=4))
    own = draw(st.lists(USERS_NAMES, unique=True, max_size=3))
    still_a_run = on_a_run and not VERIFIED_BY & set(like_ours)
    if not own and (still_a_run or not like_ours):
        own = [draw(USERS_NAMES)]
    return on_a_run, {name: draw(users_content(name)) for name in [*like_ours, *own]}


@seed(20260517)
@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(folder=users_folders())
def test_a_folder_of_the_users_given_as_out_is_never_changed(short_run, no_run, folder):
    """Random folders of the user's files, some named as a run's (over a copy of a run, or not):
    `run --out` refuses them in one line before it simulates, and every file stays as it was."""
    import tempfile
    from pathlib import Path

    on_a_run, files = folder
    parent = Path(tempfile.mkdtemp(prefix="users-"))
    mine = parent / "mine"
    try:
        if on_a_run:
            shutil.copytree(short_run, mine)
        mine.mkdir(exist_ok=True)
        for name, data in files.items():
            (mine / name).write_bytes(data)
        before = hashes(mine)
        code, err = exit_code_and_error(
            ["run", "paper", "--duration", "0.01", "--no-plots", "--quiet", "--out", str(mine)]
        )
        assert code == 2 and err.count("\n") == 1, (files, err)
        assert "pass a new folder, or move your files" in err, err
        assert hashes(mine) == before and [p.name for p in parent.iterdir()] == ["mine"]
    finally:
        shutil.rmtree(parent)


def scene_with_its_urdf(folder):
    """The lanky pair's scene file and the URDF it names (relative to the working directory)."""
    folder.mkdir(exist_ok=True)
    (folder / "lanky.urdf").write_text(ARM_URDF)
    (folder / "lanky_pair.toml").write_text(SCENE_TOML)
    return folder / "lanky_pair.toml"


@pytest.fixture()
def no_sweep(monkeypatch):
    """Fail the test if a sweep starts (a bad table path must cost no computation)."""
    import coop_pin.app.sweep

    def refuse(*args, **kwargs):
        raise AssertionError("the sweep ran despite a bad output path")

    monkeypatch.setattr(coop_pin.app.sweep, "run_sweep", refuse)


def test_no_output_is_one_of_the_commands_inputs(tmp_path, monkeypatch, capsys, no_run, no_sweep):
    """`run S.toml --html S.toml` would replace the scene, `sweep S.toml --out S.toml` truncate it
    before the workers read it: refused, by resolved path (`..`, a linked folder), and the URDF
    the scene names too."""
    scenes = tmp_path / "scenes"
    scene = scene_with_its_urdf(scenes)
    (tmp_path / "alias").symlink_to(scenes)  # the same folder under another path
    monkeypatch.chdir(scenes)
    before = hashes(scenes)
    same = [str(scene), "./x/../lanky_pair.toml", str(tmp_path / "alias" / "lanky_pair.toml")]
    for html in [*same, "lanky.urdf"]:
        assert main(["run", str(scene), "--out", str(tmp_path / "run"), "--html", html]) == 2
        err = one_line_error(capsys)
        assert "is the input" in err and "pass another path for the output" in err, err
    for table in [*same, "lanky.urdf"]:
        assert main(["sweep", str(scene), "--out", table, "--duration", "0.01"]) == 2
        assert "is the input" in one_line_error(capsys)
    assert main(["run", str(scene), "--out", str(scenes)]) == 2
    assert f"the run folder {scenes} holds the input" in one_line_error(capsys)
    assert hashes(scenes) == before and not (tmp_path / "run").exists()


def test_a_run_folder_that_holds_the_scene_is_refused(
    short_run, tmp_path, monkeypatch, capsys, no_run
):
    """The scene file kept in the run folder it is run into: the new run would delete it."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    scene_with_its_urdf(tmp_path)
    scene = shutil.move(tmp_path / "lanky_pair.toml", out / "lanky_pair.toml")
    before = hashes(out)
    assert main(["run", str(scene), "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert f"the run folder {out} holds the input {scene}" in err and "move the input out" in err
    assert hashes(out) == before


def test_no_output_is_a_file_of_a_run_folder(short_run, tmp_path, capsys, no_sweep):
    """`sweep --out RUN/trajectory.npz`, `play A --html B/metadata.json`: another run's data
    file, refused before anything is computed or read; so is a new file in a run folder."""
    other = tmp_path / "other"
    shutil.copytree(short_run, other)
    before = hashes(other)
    assert main(["sweep", "paper", "--out", str(other / "trajectory.npz")]) == 2
    err = one_line_error(capsys)
    assert f"{other / 'trajectory.npz'} is in the run folder {other}" in err
    assert f"write it beside the folder, e.g. {tmp_path / 'other-trajectory.npz'}" in err
    for html in ("metadata.json", "playback.html"):
        assert main(["play", str(short_run), "--html", str(other / html)]) == 2
        assert f"is in the run folder {other}" in one_line_error(capsys)
    assert hashes(other) == before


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

    from coop_pin.app.runs import read_run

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


# --- Signals ----------------------------------------------------------------------------------

STOP_SIGNALS = ["SIGINT", "SIGTERM", "SIGHUP"]


@pytest.fixture()
def sentinels():
    """Handlers of the test's own for SIGTERM and SIGHUP (so that a stray signal cannot end the
    test process): they record what reaches them, and must be back after every run; SIGINT's is
    Python's."""
    import signal

    seen = []

    def sentinel(signum, frame):
        seen.append(signum)

    previous = {s: signal.signal(s, sentinel) for s in (signal.SIGTERM, signal.SIGHUP)}
    # Python's Ctrl-C handler, also when the suite was started in the background (which starts
    # it with SIGINT ignored, and an ignored signal stays ignored)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield seen
    for s, handler in previous.items():
        assert signal.getsignal(s) is sentinel, f"{s.name}'s handler was not restored"
        signal.signal(s, handler)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    signal.signal(signal.SIGINT, previous_int)


def paper(duration):
    from coop_pin.experiments import ExperimentConfig, paper_experiment

    return paper_experiment(ExperimentConfig(duration=duration))


def send_once(name, at, count=1):
    """A progress callback that sends the signal `name` to this process once t >= `at` [s]."""
    import os
    import signal

    sent = []

    def progress(t):
        if t >= at and not sent:
            sent.append(t)
            for _ in range(count):
                os.kill(os.getpid(), getattr(signal, name))

    return progress


@pytest.mark.parametrize("form", ["python", "compiled"])
@pytest.mark.parametrize("name", STOP_SIGNALS)
def test_a_signal_stops_run_experiment_at_the_next_sample(name, form, tmp_path, sentinels):
    """The Python loop stops after the sample, the compiled loop at the end of the block."""
    import contextlib
    import signal

    from coop_pin.app.run import run_experiment
    from coop_pin.app.runs import read_run
    from coop_pin.compiled_loop import BLOCK, python_loop
    from coop_pin.verdict import exit_code

    before = signal.getsignal(signal.SIGINT)
    with python_loop() if form == "python" else contextlib.nullcontext():
        summary = run_experiment(
            paper(0.5), tmp_path / "run", plots=False, progress=send_once(name, 0.1)
        )
    who = "the user" if name == "SIGINT" else name
    assert summary.status == "interrupted" and summary.signal == getattr(signal, name)
    assert exit_code(summary.status, summary.signal) == 128 + getattr(signal, name)  # `run`'s
    arrays, metadata, _ = read_run(tmp_path / "run")
    assert metadata["status"] == "interrupted" and arrays["t"].size == metadata["samples"]
    assert metadata["loop_form"] == form
    if form == "python":
        assert summary.message.startswith(f"interrupted by {who} at t = 0.10")
        assert 100 <= arrays["t"].size <= 103  # stopped at the sample after the signal
    else:  # sent after the block through 0.099 s, answered at the end of the next
        assert summary.message.startswith(f"interrupted by {who} at t = 0.1490")
        assert arrays["t"].size == 100 + BLOCK
    assert sentinels == [] and signal.getsignal(signal.SIGINT) is before


@pytest.mark.parametrize("name", STOP_SIGNALS)
def test_a_second_signal_stops_the_loop_at_once_and_keeps_the_log(name, tmp_path, sentinels):
    from coop_pin.app.run import run_experiment

    summary = run_experiment(
        paper(0.5), tmp_path / "run", plots=False, progress=send_once(name, 0.1, 2)
    )
    assert summary.status == "interrupted" and sentinels == []


def signal_while_writing(monkeypatch, name, check=None):
    """Send `name` to this process when the run folder's first JSON file is written."""
    import os
    import signal

    from coop_pin.app.runs import RunWriter

    real = RunWriter.add_json
    sent = []

    def add_json(self, file, content):
        if not sent:
            sent.append(file)
            os.kill(os.getpid(), getattr(signal, name))
        real(self, file, content)

    monkeypatch.setattr(RunWriter, "add_json", add_json)
    return sent


def test_ctrl_c_while_the_folder_is_written_waits_for_it(tmp_path, monkeypatch, sentinels):
    from coop_pin.app.run import run_experiment
    from coop_pin.app.runs import read_run
    from coop_pin.errors import SignalInterrupt

    sent = signal_while_writing(monkeypatch, "SIGINT")
    with pytest.raises(SignalInterrupt) as stopped:
        run_experiment(paper(0.2), tmp_path / "run", plots=False)
    assert sent and stopped.value.written == tmp_path / "run"
    assert isinstance(stopped.value, KeyboardInterrupt)
    arrays, metadata, _ = read_run(tmp_path / "run")
    assert metadata["status"] == "completed" and arrays["t"].size == 201


@pytest.mark.parametrize("name", ["SIGTERM", "SIGHUP"])
def test_sigterm_while_the_folder_is_written_reaches_the_previous_handler_after_it(
    name, tmp_path, monkeypatch, sentinels
):
    import signal

    from coop_pin.app.run import run_experiment
    from coop_pin.app.runs import read_run

    out = tmp_path / "run"
    complete_when_handled = []

    def handler(signum, frame):  # the caller's own handler, e.g. a supervisor's clean exit
        complete_when_handled.append((out / "manifest.json").is_file())
        sentinels.append(signum)

    previous = signal.signal(getattr(signal, name), handler)
    try:
        signal_while_writing(monkeypatch, name)
        summary = run_experiment(paper(0.2), out, plots=False)
    finally:
        signal.signal(getattr(signal, name), previous)
    assert summary.status == "completed" and read_run(out)[0]["t"].size == 201
    assert sentinels == [getattr(signal, name)] and complete_when_handled == [True]


def signal_while_drawing(monkeypatch, name, out):
    """Send `name` to this process as the run's third figure is drawn; whether `out` was then
    a complete run folder (its data files and manifest checked) is appended to the list returned.
    """
    import os
    import signal

    import coop_pin.app.plots.write as write
    from coop_pin.app.runs import read_run

    real, complete = write.run_jobs, []

    def jobs(arrays, setup):
        drawn = dict(real(arrays, setup))
        third = list(drawn)[2]
        job = drawn[third]

        def signalled():
            read_run(out)  # raises unless the folder is whole
            complete.append(True)
            os.kill(os.getpid(), getattr(signal, name))
            return job()

        drawn[third] = signalled
        return drawn

    monkeypatch.setattr(write, "run_jobs", jobs)
    return complete


@pytest.mark.plumbing
@pytest.mark.parametrize("name", STOP_SIGNALS)
def test_a_signal_while_the_figures_are_drawn_waits_for_them(
    name, tmp_path, monkeypatch, sentinels
):
    """The data files are in place before the first figure; the signal waits for the last one,
    then acts (Ctrl-C: `SignalInterrupt` with the run's summary; SIGTERM, SIGHUP: their handler)."""
    import signal

    from coop_pin.app.run import run_experiment
    from coop_pin.app.runs import read_run
    from coop_pin.errors import SignalInterrupt

    out = tmp_path / "run"
    complete = signal_while_drawing(monkeypatch, name, out)
    if name == "SIGINT":
        with pytest.raises(SignalInterrupt) as stopped:
            run_experiment(paper(0.2), out)
        assert stopped.value.written == out and stopped.value.summary.status == "completed"
    else:
        assert run_experiment(paper(0.2), out).status == "completed"
        assert sentinels == [getattr(signal, name)]
    assert complete == [True]
    arrays, metadata, _ = read_run(out)
    assert metadata["status"] == "completed" and arrays["t"].size == 201
    assert len(list(out.glob("*.png"))) == 10  # every figure, none half-written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_run_stopped_by_sigterm_keeps_its_folder_and_figures(tmp_path):
    """SIGTERM during the loop: the run ends "interrupted" and is written with every figure."""
    import subprocess
    import sys

    import numpy as np

    from coop_pin.app.runs import read_run

    code = (
        "import os, signal\n"
        "from coop_pin.experiments import ExperimentConfig, paper_experiment\n"
        "from coop_pin.app.run import run_experiment\n"
        "def stop(t):\n"
        "    if t > 0.3 and not getattr(stop, 'sent', False):\n"
        "        stop.sent = True; os.kill(os.getpid(), signal.SIGTERM)\n"
        f"s = run_experiment(paper_experiment(ExperimentConfig(duration=3.0)), {str(tmp_path)!r},"
        " progress=stop)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr  # the loop's signal: it stopped the run, and only that
    arrays, metadata, _ = read_run(tmp_path)
    assert metadata["status"] == "interrupted" and 0.3 < arrays["t"][-1] < 3.0
    assert len(list(tmp_path.glob("*.png"))) == 10
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "interrupted"
    assert np.all(np.isfinite(arrays["t"]))


def test_a_signal_before_the_loop_writes_nothing(tmp_path, monkeypatch, sentinels):
    import os
    import signal

    from coop_pin.app.run import run_experiment
    from coop_pin.errors import SignalInterrupt

    experiment = paper(0.2)
    monkeypatch.setattr(experiment, "plan", lambda: os.kill(os.getpid(), signal.SIGTERM))
    with pytest.raises(SignalInterrupt) as stopped:
        run_experiment(experiment, tmp_path / "run")
    assert stopped.value.signum == signal.SIGTERM and stopped.value.written is None
    assert experiment.plant.t == 0.0 and list(tmp_path.iterdir()) == []


def test_an_ignored_sighup_stays_ignored(tmp_path, sentinels):
    """`nohup coop-pin run ...`: the hangup of the terminal must not stop the run."""
    import signal

    from coop_pin.app.run import run_experiment

    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        summary = run_experiment(
            paper(0.2), tmp_path / "run", plots=False, progress=send_once("SIGHUP", 0.1)
        )
        assert summary.status == "completed" and signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, previous)


class Process:
    """`coop-pin run paper --duration 3` in a subprocess, its folder read while it runs."""

    def __init__(self, out, *extra):
        import subprocess
        import sys
        import time

        command = [sys.executable, "-m", "coop_pin", "run", "paper", "--duration", "3"]
        self.out, self.started = out, time.monotonic()
        self.process = subprocess.Popen(
            [*command, "--quiet", "--out", str(out), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=ctrl_c_as_in_a_terminal,
        )  # fmt: skip
        self.seen: set[str] = set()  # run ids a reader found at the target meanwhile

    def staging(self):
        return [p for p in self.out.parent.iterdir() if p.name.startswith(f".{self.out.name}.")]

    def read(self):
        """Read the target as any reader would: it must always be one complete run."""
        from coop_pin.app.runs import RunFolder

        with RunFolder(self.out) as folder:
            self.seen.add(folder.read().run_id)

    def wait_for(self, seconds):
        """Until `seconds` after the start; False if it ended before."""
        import time

        while self.process.poll() is None:
            if time.monotonic() - self.started >= seconds:
                return True
            self.read()
            time.sleep(0.005)
        return False

    def finish(self):
        stdout, stderr = self.process.communicate(timeout=120)
        self.read()
        return self.process.returncode, stdout, stderr


@pytest.mark.plumbing
def test_the_timeline_of_a_run_and_signals_at_random_instants_of_it(tmp_path):
    """SIGTERM, SIGHUP and SIGINT at random instants (fixed seed) from start-up to just after the
    end of a 3 s paper run: the folder is always one run, read between every 5 ms while the run
    goes on, and after it: the previous run (nothing computed yet), the new complete run (3001
    samples), or the new interrupted one with every sample so far; nothing is left beside it.
    (A signal as the folder is written is sent by the process itself at that instant, in the
    next test: seeing the staging folder from outside cannot tell that the rename is not done.)"""
    import signal
    import time

    import numpy as np

    from coop_pin.app.runs import read_run

    out = tmp_path / "run"
    first = Process(out)
    writing = []
    while first.process.poll() is None:  # the reference: when the writing starts, when it ends
        if first.staging() and not writing:
            writing.append(time.monotonic() - first.started)
        time.sleep(0.005)
    assert first.finish()[0] == 0 and writing
    end = time.monotonic() - first.started
    previous = read_run(out)[1]["run_id"]
    rng = np.random.default_rng(20260514)
    cases = [(name, delay) for name in STOP_SIGNALS for delay in rng.uniform(0.2, end + 0.2, 3)]
    for k, (name, delay) in enumerate(cases):
        plots = k % 2 == 0
        run = Process(out, *([] if plots else ["--no-plots"]))
        running = run.wait_for(delay)
        if running:
            run.process.send_signal(getattr(signal, name))
        code, stdout, stderr = run.finish()
        case = f"{name} at {delay} s: exit {code}, {stdout!r} {stderr!r}"
        arrays, meta, _ = read_run(out)
        assert run.seen <= {previous, meta["run_id"]}, case  # never a third state, never a mix
        assert run.staging() == [], case
        number = getattr(signal, name).value
        if meta["run_id"] == previous:  # stopped before its loop: nothing computed, nothing written
            assert code in (-number, 128 + number), case
            continue
        assert meta["samples"] == arrays["t"].size, case
        assert bool(list(out.glob("*.png"))) == (plots and meta["samples"] > 1), (
            case
        )  # no stale ones
        if meta["status"] == "completed":
            # 0: the signal came as the process ended; -N: after main returned, at shutdown
            assert meta["samples"] == 3001 and code in (0, 128 + number, -number), case
        else:
            who = "the user" if name == "SIGINT" else name
            assert meta["status"] == "interrupted" and code == 128 + number, case
            assert meta["message"].startswith(f"interrupted by {who} at t = "), case
            assert arrays["t"][-1] == pytest.approx((meta["samples"] - 1) * 1e-3), case
        previous = meta["run_id"]


SIGNAL_AS_WRITTEN = """
import os, signal, sys
from coop_pin.app.cli import main
from coop_pin.app.runs import RunWriter
real, sent = RunWriter.add_json, []
def add_json(self, file, content):
    if not sent:
        sent.append(file)
        os.kill(os.getpid(), signal.{name})
    real(self, file, content)
RunWriter.add_json = add_json
raise SystemExit(main(sys.argv[1:]))
"""


@pytest.mark.plumbing
@pytest.mark.parametrize("name", STOP_SIGNALS)
def test_a_signal_as_the_command_line_writes_the_folder_waits_for_it(name, tmp_path):
    """`coop-pin run` sent SIGINT, SIGTERM or SIGHUP by itself as it writes the folder's first
    JSON file: the folder is written completely (with its figures), the summary is printed, and
    the process then exits 128 + N saying the folder was written."""
    import signal
    import subprocess
    import sys

    from coop_pin.app.runs import read_run

    out = tmp_path / "run"
    command = [sys.executable, "-c", SIGNAL_AS_WRITTEN.format(name=name), "run", "paper"]
    done = subprocess.run(
        [*command, "--duration", "0.2", "--quiet", "--out", str(out)],
        capture_output=True, text=True, timeout=300, preexec_fn=ctrl_c_as_in_a_terminal,
    )  # fmt: skip
    case = f"exit {done.returncode}, {done.stdout!r} {done.stderr!r}"
    assert done.returncode == 128 + getattr(signal, name).value, case
    assert "was written completely" in done.stderr, case
    assert "run completed" in done.stdout and f"wrote {out}/" in done.stdout, case
    arrays, meta, _ = read_run(out)
    assert meta["status"] == "completed" and arrays["t"].size == meta["samples"] == 201
    assert list(out.glob("*.png")) and list(tmp_path.glob(".run.*")) == []


# --- Damaged run folders -----------------------------------------------------------------------


DATA = ["manifest.json", "metadata.json", "metrics.json", "trajectory.npz"]


JSON_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**6), 10**6), st.floats(allow_nan=False),
    st.text(max_size=4), st.just([]), st.just({}), st.just([1.0, "x"]),
)  # fmt: skip
ARRAY_EDITS = ["drop", "cut", "nan", "inf", "huge", "int", "axis", "empty", "text"]


@st.composite
def damages(draw):
    """A file of the run, cut short, with 1-3 bytes flipped, or (JSON and npz) one value or array
    edited; the manifest perhaps resealed over the damage (always after an edit), so that the
    reader's checks past the manifest, and plot and play past the reader, are reached too."""
    name = draw(st.sampled_from(DATA))
    fraction = st.floats(0.0, 1.0, exclude_max=True)
    kind = draw(st.sampled_from(["cut", "flip", "edit"]))
    if kind == "cut":
        change = ("cut", draw(fraction))
    elif kind == "flip":
        change = (
            "flip",
            draw(st.lists(st.tuples(fraction, st.integers(1, 255)), min_size=1, max_size=3)),
        )
    elif name == "trajectory.npz":
        change = ("edit", (draw(fraction), draw(st.sampled_from(ARRAY_EDITS)), draw(fraction)))
    else:
        change = ("edit", (draw(fraction), draw(JSON_VALUES)))
    reseal = name != "manifest.json" and (kind == "edit" or draw(st.booleans()))
    return name, change, reseal


def leaves(value, path=()):
    """Every (path, leaf) of a JSON value, in a fixed order."""
    if isinstance(value, dict):
        return [leaf for key in sorted(value) for leaf in leaves(value[key], (*path, key))]
    if isinstance(value, list) and value:
        return [leaf for i, v in enumerate(value) for leaf in leaves(v, (*path, i))]
    return [(path, value)]


def edited_json(data, where, value):
    content = json.loads(data)
    path = leaves(content)[int(where * len(leaves(content)))][0]
    if not path:
        return json.dumps(value).encode()
    parent = content
    for key in path[:-1]:
        parent = parent[key]
    parent[path[-1]] = value
    return json.dumps(content).encode()


def edited_npz(data, which, edit, where):
    import io

    import numpy as np

    with np.load(io.BytesIO(data)) as log:
        arrays = dict(log)
    name = sorted(arrays)[int(which * len(arrays))]
    a = arrays[name]
    flat = a.reshape(-1).copy() if a.size else a.reshape(-1)
    at = int(where * flat.size) if flat.size else 0
    if edit == "drop":
        del arrays[name]
    elif edit == "cut":
        arrays[name] = a[: int(where * len(a))]
    elif edit in ("nan", "inf", "huge") and flat.size:
        flat[at] = {"nan": np.nan, "inf": np.inf, "huge": 1e300}[edit]
        arrays[name] = flat.reshape(a.shape)
    elif edit == "int":
        arrays[name] = a.astype(np.int64)
    elif edit == "axis":
        arrays[name] = a[..., None]
    elif edit == "empty":
        arrays[name] = a[:0]
    elif edit == "text":
        arrays[name] = np.array(["x"] * len(a))
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def damaged_copy(source, damage):
    """A copy of the run folder `source` (figures left out) with `damage` done to it."""
    import hashlib
    import tempfile
    from pathlib import Path

    name, (kind, how), reseal = damage
    folder = Path(tempfile.mkdtemp(prefix="damaged-")) / "run"
    shutil.copytree(source, folder, ignore=shutil.ignore_patterns("*.png"))
    data = bytearray((folder / name).read_bytes())
    if kind == "cut":
        data = data[: int(how * len(data))]
    elif kind == "flip":
        for where, bits in how:
            data[int(where * len(data))] ^= bits
    elif name == "trajectory.npz":
        data = bytearray(edited_npz(bytes(data), *how))
    else:
        data = bytearray(edited_json(bytes(data), *how))
    (folder / name).write_bytes(bytes(data))
    if reseal:
        manifest = json.loads((folder / "manifest.json").read_text())
        manifest["files"][name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


def exit_code_and_error(argv):
    """`coop-pin ARGV` in this process: its exit code and its stderr; any exception escapes."""
    import contextlib
    import io

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv)
    return code, err.getvalue()


def assert_clean(code, err, damage):
    assert code in (0, 2), (damage, code, err)
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("coop-pin: error: "), (damage, err)


@seed(20260514)
@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@pytest.mark.plumbing
@given(damage=damages())
def test_a_damaged_run_folder_never_gives_plot_a_traceback(short_run, damage):
    folder = damaged_copy(short_run, damage)
    try:
        assert_clean(*exit_code_and_error(["plot", str(folder)]), damage)
    finally:
        shutil.rmtree(folder.parent)


@seed(20260515)
@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(damage=damages())
def test_a_damaged_run_folder_gives_the_viewer_one_line(short_run, damage):
    from coop_pin.app.viewer.playback import frames_of, scene_of_run
    from coop_pin.errors import RunFolderError

    folder = damaged_copy(short_run, damage)
    try:
        scene, arrays, _ = scene_of_run(folder)
        frames_of(scene, arrays)
    except RunFolderError as e:
        assert "\n" not in str(e)
    finally:
        shutil.rmtree(folder.parent)


@seed(20260516)
@settings(
    max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(damage=damages())
def test_a_damaged_run_folder_never_gives_play_html_a_traceback(short_run, damage):
    folder = damaged_copy(short_run, damage)
    try:
        assert_clean(
            *exit_code_and_error(["play", str(folder), "--html", str(folder.parent / "p.html")]),
            damage,
        )
    finally:
        shutil.rmtree(folder.parent)


def test_the_reader_names_what_is_wrong(short_run, tmp_path):
    """Each check of the reader, met by a folder resealed over one precise change."""
    import hashlib
    import io

    import numpy as np

    from coop_pin.app.runs import read_run
    from coop_pin.errors import RunFolderError

    def variant(name, change):
        folder = tmp_path / f"v{len(list(tmp_path.iterdir()))}"
        shutil.copytree(short_run, folder, ignore=shutil.ignore_patterns("*.png"))
        if name == "trajectory.npz":
            with np.load(folder / name) as log:
                arrays = dict(log)
            change(arrays)
            buffer = io.BytesIO()
            np.savez(buffer, **arrays)
            data = buffer.getvalue()
        else:
            content = json.loads((folder / name).read_text())
            change(content)
            data = json.dumps(content).encode()
        (folder / name).write_bytes(data)
        manifest = json.loads((folder / "manifest.json").read_text())
        if name != "manifest.json":
            manifest["files"][name] = {
                "bytes": len(data),
                "sha256": hashlib.sha256(data).hexdigest(),
            }
            (folder / "manifest.json").write_text(json.dumps(manifest))
        with pytest.raises(RunFolderError) as error:
            read_run(folder)
        return str(error.value)

    assert "trajectory.npz: no array robot2.wrench_d" in variant(
        "trajectory.npz", lambda a: a.pop("robot2.wrench_d")
    )
    assert "array robot1.tau has 50 rows where the run has 51 samples" in variant(
        "trajectory.npz", lambda a: a.update({"robot1.tau": a["robot1.tau"][:-1]})
    )
    assert "object.pose is not finite before its last sample" in variant(
        "trajectory.npz", lambda a: a["object.pose"].__setitem__((3, 0), np.nan)
    )
    assert "array robot1.wrench has shape (51, 3), not (samples, 6)" in variant(
        "trajectory.npz", lambda a: a.update({"robot1.wrench": a["robot1.wrench"][:, :3]})
    )
    assert "array t holds <U1, not numbers" in variant(
        "trajectory.npz", lambda a: a.update({"t": np.array(["x"] * 51)})
    )
    assert "metadata.json belongs to run 'f00', the manifest to" in variant(
        "metadata.json", lambda m: m.update(run_id="f00")
    )
    assert "samples is 50, the manifest says 51" in variant(
        "metadata.json", lambda m: m.update(samples=50)
    )
    assert "every robot needs a distinct name" in variant(
        "metadata.json", lambda m: m["robots"][1].update(name="robot1")
    )
    assert "metrics.json says status 'diverged'" in variant(
        "metrics.json", lambda m: m.update(status="diverged")
    )
    assert "metrics.json is not valid JSON (NaN is not JSON" in variant(
        "metrics.json", lambda m: m.update(settle_time=float("nan"))
    )
    assert "manifest.json is not a run manifest (samples is 0" in variant(
        "manifest.json", lambda m: m.update(samples=0)
    )


def test_a_stopped_runs_staging_folder_is_named_as_such_with_the_fix(short_run, tmp_path, capsys):
    """What a SIGKILL leaves (`.NAME.coop-pin-RUNID` without a manifest): delete it, not rerun."""
    staging = tmp_path / ".run.coop-pin-0123456789abcdef"
    shutil.copytree(short_run, staging)
    (staging / "manifest.json").unlink()
    assert main(["plot", str(staging)]) == 2
    err = capsys.readouterr().err
    assert "unfinished staging folder of a stopped run" in err and f"rm -r {staging}" in err
