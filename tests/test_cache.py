"""Results kept by content (`coop_pin.cache`): the plan's knots, designed gains, checks passed.

A kept result must be the result computed, bit for bit; any changed input must be another key;
an entry that does not read, a folder that cannot be written, an input of the user's own must
cost the computation only.
"""

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import cache
from coop_pin.desired.knots import knot_plan
from coop_pin.desired.plan_cache import KIND, kept_knot_plan
from coop_pin.desired.signals import DesiredSignals
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.scene import build_scene, load_scene_spec

TIMES = 1e-3 * np.arange(1501)  # 1.5 s at the control period


@pytest.fixture()
def kept(tmp_path, monkeypatch):
    """The cache on, in a folder of the test's own."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("COOP_PIN_CACHE", str(folder))
    return folder


def _fresh(scene_name: str) -> DesiredSignals:
    return scene_experiment(build_scene(load_scene_spec(scene_name)), ExperimentConfig()).desired


def _equal_plans(a, b) -> bool:
    same = np.array_equal(a.table.object_reference, b.table.object_reference)
    same &= np.array_equal(a.knots, b.knots)
    for ra, rb in zip(a.table.robots, b.table.robots, strict=True):
        same &= all(np.array_equal(ra[f], rb[f]) for f in ra)
    return same and all(np.array_equal(a.error_estimate[n], e) for n, e in b.error_estimate.items())


@pytest.mark.parametrize("whole", [True, False])  # kept whole, or at its knots (a long run's)
@pytest.mark.parametrize("scene_name", ["paper", "panda_pair", "three_arms"])
def test_a_kept_plan_is_the_solved_plan_bit_for_bit(kept, scene_name, whole, monkeypatch):
    import coop_pin.desired.plan_cache as plan_cache

    if not whole:
        monkeypatch.setattr(plan_cache, "WHOLE_BYTES", 0)
    first = kept_knot_plan(_fresh(scene_name), TIMES)
    (entry,) = (kept / KIND).glob("*.npz")
    with np.load(entry) as stored:
        assert len(stored["reference"]) == (TIMES.size if whole else first.knots.size)
    desired = _fresh(scene_name)
    again = kept_knot_plan(desired, TIMES)
    solved_desired = _fresh(scene_name)
    solved = knot_plan(solved_desired, TIMES)
    assert not first.table.kept and again.table.kept
    assert len(list((kept / KIND).glob("*.npz"))) == 1
    assert _equal_plans(again, solved) and _equal_plans(first, solved)
    for (t, q, dq, ddq), (t2, q2, dq2, ddq2) in zip(
        desired._last, solved_desired._last, strict=True
    ):
        assert t == t2 and np.array_equal(q, q2) and np.array_equal(dq, dq2)  # warm start
        assert np.array_equal(ddq, ddq2)


def test_every_input_of_the_plan_is_in_its_key(monkeypatch):
    desired = _fresh("paper")
    content = desired.content()
    key = cache.digest("knot plan", content, TIMES)
    assert cache.digest("knot plan", desired.content(), TIMES) == key  # the same inputs
    heavier = desired.scene.object.model.copy()
    heavier.inertias[1] = pin.Inertia(2.0 * heavier.inertias[1].mass, np.zeros(3), np.eye(3))
    moved = [(m.copy(), f) for m, f in content[0]]
    moved[0][0].jointPlacements[1].translation += np.array([1e-12, 0, 0])
    warm = [(0.5, *desired._last[0][1:]), desired._last[1]]
    others = [
        (DesiredSignals(desired.scene, desired.trajectory, internal_force=41.0).content(), TIMES),
        (content[:-1] + (warm,), TIMES),  # the warm start
        (content[:1] + (heavier,) + content[2:], TIMES),  # the object's model
        ((moved,) + content[1:], TIMES),  # a robot's model, 1e-12 m off
        (content, TIMES[:-1]),  # the instants
    ]
    keys = [key] + [cache.digest("knot plan", *other) for other in others]
    assert len(set(keys)) == len(keys)
    monkeypatch.setattr(cache, "source_digest", lambda: "other code")
    assert cache.digest("knot plan", content, TIMES) not in keys  # the package's code


def test_a_spline_motion_is_digested_by_its_waypoints(kept):
    spec = load_scene_spec("three_arms")
    desired = _fresh("three_arms")
    assert type(desired.trajectory).__module__.startswith("coop_pin.")
    key = cache.digest("knot plan", desired.content(), TIMES)
    import dataclasses

    motion = dataclasses.replace(
        spec.motion, poses=[list(p) for p in spec.motion.poses[:-1]]
        + [[spec.motion.poses[-1][0] + 1e-9, *spec.motion.poses[-1][1:]]]
    )  # fmt: skip
    moved = dataclasses.replace(spec, motion=motion)
    other = scene_experiment(build_scene(moved), ExperimentConfig()).desired
    assert cache.digest("knot plan", other.content(), TIMES) != key


def test_a_trajectory_of_the_users_own_is_solved_each_time_and_not_kept(kept):
    desired = _fresh("paper")
    trajectory = desired.trajectory
    own = DesiredSignals(
        desired.scene, lambda t: trajectory(t), desired.internal_force, desired.redundancy
    )
    with pytest.raises(cache.Uncacheable, match="function from|its content is not known"):
        cache.digest(own.content())
    plan = kept_knot_plan(own, TIMES)
    assert not plan.table.kept and not kept.exists()
    assert _equal_plans(plan, knot_plan(_fresh("paper"), TIMES))


def test_an_entry_that_does_not_read_is_solved_again_and_replaced(kept):
    kept_knot_plan(_fresh("paper"), TIMES)
    (entry,) = (kept / KIND).glob("*.npz")
    entry.write_bytes(b"not an npz")
    plan = kept_knot_plan(_fresh("paper"), TIMES)
    assert not plan.table.kept
    again = kept_knot_plan(_fresh("paper"), TIMES)
    assert again.table.kept and _equal_plans(again, plan)
    np.savez(entry, knots=np.array([0, 5]))  # reads, but not whole
    assert not kept_knot_plan(_fresh("paper"), TIMES).table.kept


def test_a_folder_that_cannot_be_written_costs_the_solve_only(tmp_path, monkeypatch):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    monkeypatch.setenv("COOP_PIN_CACHE", str(blocker / "cache"))  # under a file: no folder
    plan = kept_knot_plan(_fresh("paper"), TIMES)
    assert not plan.table.kept and blocker.read_text() == ""


@pytest.mark.parametrize("off", ["off", "0", "OFF"])
def test_off_keeps_nothing(tmp_path, monkeypatch, off):
    monkeypatch.setenv("COOP_PIN_CACHE", off)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", str(tmp_path))
    kept_knot_plan(_fresh("paper"), TIMES)
    assert cache.folder() is None and not list(tmp_path.iterdir())


def test_the_default_folder_is_the_users_cache(monkeypatch, tmp_path):
    monkeypatch.delenv("COOP_PIN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.folder() == tmp_path / "xdg" / "coop-pin"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert cache.folder() == tmp_path / ".cache" / "coop-pin"


def test_each_kind_keeps_its_most_recently_used_entries(kept, monkeypatch):
    monkeypatch.setattr(cache, "KEEP", 2)
    for name in ("a", "b"):
        cache.store("test", name, {"x": np.array([1.0])})
    (kept / "test" / "a.npz").touch()  # older, then used: b is the least recently used
    import os

    os.utime(kept / "test" / "b.npz", (1, 1))
    assert cache.load("test", "a") is not None
    cache.store("test", "c", {"x": np.array([2.0])})
    assert sorted(p.stem for p in (kept / "test").glob("*")) == ["a", "c"]
    assert cache.load("test", "c")["x"].tolist() == [2.0]


def test_each_kind_keeps_at_most_its_bytes_the_newest_whatever_its_size(kept, monkeypatch):
    import os

    big = {"x": np.zeros(1000)}  # 8 kB
    size = None
    for k, name in enumerate(("a", "b", "c")):
        cache.store("test", name, big)
        os.utime(kept / "test" / f"{name}.npz", (10 + k, 10 + k))  # a, then b, then c
        size = size or (kept / "test" / "a.npz").stat().st_size
    monkeypatch.setattr(cache, "KEEP_BYTES", 2 * size)
    cache.store("test", "d", big)  # the newest: with c, two entries' bytes
    assert sorted(p.stem for p in (kept / "test").glob("*")) == ["c", "d"]
    monkeypatch.setattr(cache, "KEEP_BYTES", 1)
    cache.store("test", "e", big)  # larger than the bound alone: kept, the others are not
    assert sorted(p.stem for p in (kept / "test").glob("*")) == ["e"]


def test_an_entry_is_read_without_pickle(kept):
    cache.store("test", "objects", {"x": np.array([1.0])})
    np.savez(kept / "test" / "objects.npz", x=np.array([{"a": 1}], dtype=object))
    assert cache.load("test", "objects") is None  # refused, as any entry that does not read


def test_the_designed_gains_are_kept_and_are_the_designed_ones(kept):
    from coop_pin.experiments import design

    def built():
        design._DESIGNED.clear()  # this process's memo: the disk's entry is what is tested
        return scene_experiment(build_scene(load_scene_spec("panda_pair")), ExperimentConfig())

    solved = built()
    assert len(list((kept / "designed gains").glob("*.npz"))) == 1
    again = built()
    assert again.design == solved.design
    for a, b in zip(again.laws(), solved.laws(), strict=True):
        assert all(np.array_equal(getattr(a.gains, f), getattr(b.gains, f)) for f in vars(a.gains))


def _run(tmp_path, out: str, *options: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "coop_pin", "run", "paper", "--duration", "0.3"]
    return subprocess.run(
        [*command, "--no-plots", "--quiet", "--out", str(tmp_path / out), *options],
        capture_output=True, text=True, env={**__import__("os").environ,
                                             "COOP_PIN_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip


def test_a_second_run_reads_its_plan_and_checks_and_writes_the_same_log(tmp_path):
    first, second = _run(tmp_path, "first"), _run(tmp_path, "second")
    assert first.returncode == second.returncode == 0, first.stderr + second.stderr
    meta = [json.loads((tmp_path / f / "metadata.json").read_text()) for f in ("first", "second")]
    assert [m["plan"]["knots_from_cache"] for m in meta] == [False, True]
    assert all(m["check"] == "passed" for m in meta)
    assert len(list((tmp_path / "cache" / "run checks").glob("*.npz"))) == 1
    logs = [np.load(tmp_path / f / "trajectory.npz") for f in ("first", "second")]
    assert logs[0].files == logs[1].files
    assert all(np.array_equal(logs[0][name], logs[1][name]) for name in logs[0].files)


def test_a_refused_check_is_not_kept_and_is_refused_again(tmp_path):
    for _ in range(2):
        done = _run(tmp_path, "refused", "--set", "gains.ell=100000")
        assert done.returncode == 2 and "the sampled loop cannot hold these gains" in done.stderr
        assert not (tmp_path / "refused").exists()
    assert not list((tmp_path / "cache").glob("run checks/*.npz"))
