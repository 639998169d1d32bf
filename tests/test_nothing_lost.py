"""Nothing lost: strict, portable metadata; a run folder is one run; output paths checked before
a run; damaged folders refused in one line; signals stop a run and never lose its folder."""

import json
import shutil

import pytest
from test_cli import ARM_URDF, SCENE_TOML

from coop_pin.cli import main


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
