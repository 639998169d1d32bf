"""The benchmarks' own logic on tiny runs: the work-precision table and its errors (no timings)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def load_benchmark(name: str):
    """The module of benchmarks/NAME.py (its `__main__` part does not run)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def work_precision():
    pytest.importorskip("mujoco")
    return load_benchmark("work_precision")


@pytest.fixture(scope="module")
def measured(work_precision):
    """Every plant setting at 0.5, 1 and 2 ms on 0.1 s of the paper run, one timed round."""
    configs = work_precision.configurations((5e-4, 1e-3, 2e-3))
    return work_precision.measure(configs, duration=0.1, repeats=1, warmup=0)


def test_the_table_has_a_row_per_setting_and_the_baseline_ratio_is_one(work_precision, measured):
    rows, references = measured
    lines = work_precision.table(rows, references).splitlines()
    assert lines[0] == work_precision.TABLE_HEADER
    body = [line for line in lines[2:] if line.startswith("| ")]
    assert len(body) == len(rows) == 8 * 3  # coop-pin 2 integrators, MuJoCo 3 x 2 settings
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in body]
    assert all(len(row) == 12 for row in cells)
    baseline = [row for row in cells if row[:4] == ["coop-pin", "RK4", "rigid", "1"]]
    assert len(baseline) == 1 and baseline[0][6] == "1.00"
    # the 2 ms step controls every 2 ms, the others at the paper's 1 ms
    assert {row[3]: row[4] for row in cells} == {"0.5": "1", "1": "1", "2": "2"}
    assert all(r.status == "completed" for r in rows)
    assert sorted(references) == [1e-3, 2e-3]


def test_rk4_error_falls_with_the_step_at_fourth_order_and_below_euler(measured):
    rows, references = measured
    errors = {
        (r.configuration.integrator, r.configuration.dt): r.object_error
        for r in rows
        if r.configuration.plant == "coop-pin"
    }
    rk4 = [errors["RK4", dt] for dt in (5e-4, 1e-3, 2e-3)]
    assert rk4[0] < rk4[1] < rk4[2]
    assert rk4[1] / rk4[0] > 8 and rk4[2] / rk4[1] > 8  # halving the step: 16x for order 4
    for dt in (5e-4, 1e-3, 2e-3):
        assert errors["Euler", dt] > 100 * errors["RK4", dt]
    for ref in references.values():  # the reference is far finer than what it measures
        assert ref.self_error < 0.1 * rk4[0]


def test_the_json_holds_every_row_and_run(work_precision, measured, tmp_path):
    rows, references = measured
    document = json.loads(json.dumps(work_precision.as_json(rows, references, 0.1)))
    assert len(document["rows"]) == len(rows)
    first = document["rows"][0]
    assert len(first["runs"]) == 1
    assert set(first["runs"][0]) == {"advance", "sensing", "loop", "plant_cpu"}
    again, floor, duration = work_precision.rows_from_json(document)
    assert duration == 0.1 and floor == max(r.self_error for r in references.values())
    assert [(r.configuration, r.object_error, r.timings) for r in again] == [
        (r.configuration, r.object_error, r.timings) for r in rows
    ]
    figure = tmp_path / "wp.png"
    work_precision.diagram(again, floor, duration, figure)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_whole_commands_real_time_factor_is_simulated_over_median_wall_time():
    commands = load_benchmark("commands")
    run = commands.Command("coop-pin run paper", ("-c", "pass"), simulated=6.0)
    row = commands._command_row(run, [2.0, 3.0, 4.0, 2.5, 10.0], floor=0.02)
    assert row["median_s"] == 3.0 and (row["min_s"], row["max_s"]) == (2.0, 10.0)
    assert row["real_time_factor"] == 2.0 and row["real_time_factor_range"] == (0.6, 3.0)
    start = commands._command_row(commands.Command("--help", ()), [0.3, 0.5, 0.4], floor=0.1)
    assert start["above_interpreter_s"] == pytest.approx(0.3)
    lines = commands.command_table([row, start]).splitlines()
    assert lines[2] == "| coop-pin run paper | 3.00 | 2.00-10.00 (5 runs) | 2.00x (0.60-3.00) |  |"
    assert "0.30 s above the interpreter" in lines[3]


def test_a_failing_command_is_reported_with_its_error():
    commands = load_benchmark("commands")
    with pytest.raises(RuntimeError, match="ZeroDivisionError"):
        commands.wall_time(["-c", "1 / 0"])


def test_the_docs_page_holds_the_printed_tables_under_the_machine_and_the_date(capsys):
    run = load_benchmark("run")
    report = run.Report()
    table = "| a | b |\n|---|---|\n| 1 | 2 |\n"
    report.table("a table (benchmarks/x.py)", table + "\nnote one\nnote two")
    host = {
        "date_utc": "2026-12-23 12:00", "platform": "Linux-x86_64", "cpu": "AMD EPYC",
        "cores": 2, "python": "3.11.7", "pinocchio": "4.1.0", "numpy": "2.4.6",
    }  # fmt: skip
    page = report.markdown(host, ["--quick"])
    assert page.startswith("<!-- Written by `make bench`")
    assert "Measured by `python benchmarks/run.py --quick` on 2026-12-23 12:00 UTC" in page
    assert "Machine: Linux-x86_64, AMD EPYC, 2 cores; Python 3.11.7, Pinocchio 4.1.0" in page
    # the table under its title, each note under it a paragraph of its own
    assert f"\n### A table (benchmarks/x.py)\n\n{table}\nnote one\n\nnote two\n" in page
    assert "a table (benchmarks/x.py):\n| a | b |" in capsys.readouterr().out
