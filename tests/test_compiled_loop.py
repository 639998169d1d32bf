"""The compiled loop (`coop_pin.compiled_loop`): the Python loop's log and state, bit for bit.

Each case runs one experiment twice, in the compiled loop and in the Python loop (the compiled
module switched off), and asks for equal logs (every array, bit for bit), verdicts and messages,
and equal plant, controller and sensor states after the run. The cases cover the built-in and
the example scenes on coop-pin's plant and on MuJoCo's, both integrators, several plant steps a
sample, noisy and quantized sensors, viscous friction, saturated torques, runs that diverge (a
sample the compiled loop hands to the Python loop, the range check between blocks, MuJoCo
finding its state unstable), and a stop.
"""

import contextlib
import dataclasses
import importlib.util
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from loops import experiment

from coop_pin import compiled_loop
from coop_pin.experiments import ExperimentConfig, scene_experiment
from coop_pin.plant.mujoco import MujocoPlant
from coop_pin.plant.plant import PlantConfig
from coop_pin.plant.sensors import SensorConfig
from coop_pin.scene import build_scene, builtin_scene, load_scene_spec
from coop_pin.simulate import simulate_sampled

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    compiled_loop.PURE_PYTHON, reason="COOP_PIN_PURE_PYTHON=1: the Python forms only"
)

HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None
# (a build without mujoco's headers fails `test_the_install_built_mujocos_plant_in` alone)
needs_mujoco = pytest.mark.skipif(
    not HAS_MUJOCO
    or compiled_loop.PURE_PYTHON
    or compiled_loop.mujoco_form(compiled_loop.loop_module()) != "compiled",
    reason="MuJoCo's plant in the compiled loop needs mujoco, and a build with its headers",
)
# both plants in the compiled loop: coop-pin's closed chain and MuJoCo's
SIMULATORS = pytest.mark.parametrize(
    "simulator", ["pinocchio", pytest.param("mujoco", marks=needs_mujoco)]
)
NOISY = SensorConfig(encoder_counts_per_revolution=4096, encoder_noise=1e-4, force_noise=0.1)


def _run(make, compiled: bool, stop=None):
    e = make()
    c = e.config
    with contextlib.nullcontext() if compiled else compiled_loop.python_loop():
        result = simulate_sampled(
            e.plant, e.controllers, e.desired, c.duration, c.control_period, c.velocity_source,
            None, e.plan(), stop=stop,
        )  # fmt: skip
    return result, e


def _plant_state(plant) -> dict:
    """What the plant's next sample reads and its next step starts from."""
    state = {name: getattr(plant, name) for name in ("q", "v", "t", "last_true_wrenches")}
    if isinstance(plant, MujocoPlant):  # MuJoCo's data: the held torques, the solver's warm start
        d = plant.mj_data
        return state | {
            "applied": np.concatenate(plant.applied_torques()), "time": d.time,
            "qfrc_applied": d.qfrc_applied.copy(), "qacc_warmstart": d.qacc_warmstart.copy(),
        }  # fmt: skip
    return state | {"tau": plant.tau}


def _assert_bits_equal(x, y, what=""):
    """Equal to the bit: -0.0 and 0.0 differ, and so would two NaNs of other payloads."""
    x, y = np.ascontiguousarray(x), np.ascontiguousarray(y)
    assert x.shape == y.shape and x.dtype == y.dtype, what
    if x.dtype == np.float64:
        x, y = x.view(np.uint64), y.view(np.uint64)
    np.testing.assert_array_equal(x, y, what)


def _assert_same_state(a, b):
    """Plant, controllers and the sensors' generator in the same state after both runs."""
    mine, theirs = _plant_state(a.plant), _plant_state(b.plant)
    for name, value in mine.items():
        _assert_bits_equal(
            np.asarray(value, dtype=float), np.asarray(theirs[name], dtype=float), name
        )
    assert a.plant.sensors.rng.bit_generator.state == b.plant.sensors.rng.bit_generator.state
    for ca, cb in zip(a.controllers, b.controllers, strict=True):
        ha, hb = ca.handoff(), cb.handoff()
        assert ha.t_last == hb.t_last
        mine, theirs = [*ha.state, *ha.applied, *ha.last], [*hb.state, *hb.applied, *hb.last]
        for x, y in zip(mine, theirs, strict=True):
            _assert_bits_equal(x, y)


def _assert_same_runs(make, form="compiled"):
    (fast, a), (slow, b) = (_run(make, compiled) for compiled in (True, False))
    assert (fast.loop, slow.loop) == (form, "python") or (
        form == "handed over" and fast.loop.startswith("compiled to sample")
    ), fast.loop
    assert (fast.status, fast.message) == (slow.status, slow.message)
    assert fast.arrays.keys() == slow.arrays.keys()
    for key in fast.arrays:
        _assert_bits_equal(fast.arrays[key], slow.arrays[key], key)
    _assert_same_state(a, b)
    return fast


@pytest.mark.parametrize(
    "scene, settings",
    [
        ("paper", {}),
        ("panda_pair", {}),  # welds (on MuJoCo: the moment through its weld Jacobian)
        ("three_arms", {}),
        ("paper", {"plant": PlantConfig(integrator="euler")}),
        ("panda_pair", {"plant": PlantConfig(integrator="euler")}),
        ("paper", {"control_period": 2e-3}),
        ("paper", {"plant": PlantConfig(sensors=NOISY)}),
        ("panda_pair", {"plant": PlantConfig(sensors=NOISY)}),
    ],
)
@SIMULATORS
def test_the_compiled_loop_logs_what_the_python_loop_logs(scene, settings, simulator):
    result = _assert_same_runs(
        lambda: experiment(scene, duration=0.4, simulator=simulator, **settings)
    )
    assert result.status == "completed" and result.arrays["t"].size > 200


def test_with_viscous_friction():
    spec = builtin_scene("three_arms")
    spec = dataclasses.replace(
        spec, robots=tuple(dataclasses.replace(r, friction=0.8) for r in spec.robots)
    )

    def make():
        return scene_experiment(build_scene(spec), ExperimentConfig(duration=0.4))

    assert np.any(make().plant.dynamics.friction)
    _assert_same_runs(make)


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "examples/scenes").glob("*.toml")))
@SIMULATORS
def test_on_the_example_scenes(name, simulator):
    scene = build_scene(load_scene_spec(str(ROOT / "examples" / "scenes" / f"{name}.toml")))

    def make():
        return scene_experiment(scene, ExperimentConfig(duration=0.2, simulator=simulator))

    _assert_same_runs(make)


@SIMULATORS
def test_with_saturated_torques(simulator):
    """A damping gain far too high on joint 3: the 500 N m limits hold its torque."""
    result = _assert_same_runs(
        lambda: experiment(
            "paper", duration=0.4, simulator=simulator, gains={"K": [20.0, 20.0, 3500.0]}
        )
    )
    tau, applied = result.arrays["robot1.tau"], result.arrays["robot1.tau_applied"]
    assert np.any(tau != applied)  # saturated somewhere


@SIMULATORS
def test_a_run_that_blows_up_is_handed_to_the_python_loop_and_ends_alike(simulator):
    """Without torque limits the torques grow until a grasp opens: the C++ hands the samples
    near the residual's bound to Python's loop, which ends the run."""
    result = _assert_same_runs(
        lambda: experiment(
            "paper",
            duration=3.0,
            simulator=simulator,
            gains={"K": [20.0, 20.0, 3500.0]},
            plant=PlantConfig(torque_limits=False),
        ),  # fmt: skip
        form="handed over",
    )
    assert result.status == "diverged" and "grasp residual" in result.message


@SIMULATORS
def test_a_ctrl_c_as_a_block_returns_keeps_that_block(monkeypatch, simulator):
    """A KeyboardInterrupt just after a call of the C++ returns, before Python counts it.

    The log holds every sample the C++ computed, and the plant, the controllers and the sensors'
    generator are at the last of them: as a Python-loop run stopped after that sample.
    """

    class Interrupting:  # the C++ loop, and a Ctrl-C as its third call returns
        def __init__(self, loop):
            self._loop, self.calls = loop, 0

        def __getattr__(self, name):
            return getattr(self._loop, name)

        def run(self, *args):
            done = self._loop.run(*args)
            self.calls += 1
            if self.calls == 3:
                raise KeyboardInterrupt
            return done

    init = compiled_loop.CompiledRun.__init__

    def interrupted(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.loop = Interrupting(self.loop)

    monkeypatch.setattr(compiled_loop.CompiledRun, "__init__", interrupted)
    settings = {"duration": 1.0, "plant": PlantConfig(sensors=NOISY), "simulator": simulator}
    e = experiment("paper", **settings)
    fast = simulate_sampled(e.plant, e.controllers, e.desired, 1.0, 1e-3, plan=e.plan())
    monkeypatch.undo()
    t = fast.arrays["t"]
    assert fast.status == "interrupted" and t.size == 3 * compiled_loop.BLOCK
    b = experiment("paper", **settings)
    slow, b = _run(lambda: b, False, stop=lambda: signal.SIGINT if b.plant.t >= t[-1] else None)
    assert slow.status == "interrupted"
    for key in fast.arrays:
        _assert_bits_equal(fast.arrays[key], slow.arrays[key], key)
    _assert_same_state(e, b)


def test_the_range_check_between_blocks_ends_both_alike():
    result = _assert_same_runs(lambda: experiment("panda_pair", duration=2.0, parameter_scale=60.0))
    assert result.status == "diverged" and "beyond the physical range" in result.message


@SIMULATORS
def test_a_stop_ends_the_compiled_loop_at_the_end_of_its_block(simulator):
    """The stop is asked after each call (`BLOCK` samples): the log is the Python loop's to there.

    (A signal handler's flag, as the command line's: set here by the progress at 0.12 s.)
    """
    asked: list[int] = []

    def progress(t):
        if t >= 0.12 and not asked:
            asked.append(signal.SIGTERM)

    e = experiment("paper", duration=3.0, simulator=simulator)
    fast = simulate_sampled(
        e.plant, e.controllers, e.desired, 3.0, 1e-3, progress=progress, plan=e.plan(),
        stop=lambda: asked[0] if asked else None,
    )  # fmt: skip
    assert fast.status == "interrupted" and fast.message.startswith("interrupted by SIGTERM")
    t = fast.arrays["t"]
    # the progress after the block through 0.12 s sets it; the next block's end answers it
    assert (
        t.size % compiled_loop.BLOCK == 0 and 0.12 <= t[-1] < 0.12 + 2 * compiled_loop.BLOCK * 1e-3
    )
    b = experiment("paper", duration=3.0, simulator=simulator)  # the same signal, same sample
    slow, b = _run(lambda: b, False, stop=lambda: signal.SIGTERM if b.plant.t >= t[-1] else None)
    assert (slow.status, slow.message) == (fast.status, fast.message)
    for key in fast.arrays:
        _assert_bits_equal(fast.arrays[key], slow.arrays[key], key)
    _assert_same_state(e, b)


@pytest.mark.parametrize("wrapped", ["plant", "controller", "none"])
def test_a_wrapped_plant_or_controller_takes_the_python_loop(wrapped):
    """A member set on an instance (a wrapper, a probe) is user code: the loop must call it."""
    e = experiment("paper", duration=0.01)
    if wrapped == "plant":
        e.plant.advance = e.plant.advance
    if wrapped == "controller":
        e.controllers[1].update = e.controllers[1].update
    result = simulate_sampled(e.plant, e.controllers, e.desired, 0.01, 1e-3, plan=e.plan())
    assert result.loop == ("compiled" if wrapped == "none" else "python")


def test_the_form_is_said_and_a_build_for_another_pin_is_refused():
    assert compiled_loop.form().startswith("compiled (C++, on pin ")
    code = (
        "import pinocchio; pinocchio.__version__ = '0.0.1'\n"
        "from coop_pin import compiled_loop, errors\n"
        "try:\n    compiled_loop.loop_module()\n"
        "except errors.CompiledLoopMismatch as e:\n    print(e)\n"
    )
    said = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert "the compiled loop was built against pin " in said
    assert "pin 0.0.1 is installed; reinstall coop-pin" in said
    off = subprocess.run(
        [sys.executable, "-c", "from coop_pin import compiled_loop; print(compiled_loop.form())"],
        capture_output=True, text=True, check=True,
        env=os.environ | {"COOP_PIN_NO_KERNELS": "loop"},
    ).stdout  # fmt: skip
    assert off.startswith("python (the compiled loop is switched off")


def test_the_mass_matrices_of_a_log_are_pin_crba_s():
    """V's mass matrices in one compiled call: `pin.crba`'s, row by row, bit for bit."""
    import pinocchio as pin

    from coop_pin.metrics import mass_matrices

    e = experiment("panda_pair", duration=0.01)
    c = e.controllers[0]
    rows = np.random.default_rng(5).uniform(-2.0, 2.0, (40, c.model.nq))[:, :]
    strided = np.repeat(rows, 2, axis=1)[:, ::2]  # a view with strides, as the log's are
    got = mass_matrices(c.model, c.data, strided)
    expected = np.array([pin.crba(c.model, c.model.createData(), q) for q in rows])
    np.testing.assert_array_equal(got, expected)
    with compiled_loop.python_loop():
        np.testing.assert_array_equal(mass_matrices(c.model, c.data, strided), expected)


# -- MuJoCo's plant (`MujocoPlant`, in C++ on its own mjData) --------------------------------------


@needs_mujoco
def test_mujoco_finding_its_state_unstable_in_a_compiled_step_ends_the_run_as_in_python():
    """An object thrown at 2e10 m/s: MuJoCo's step resets its state and warns; the run diverges."""

    def make():
        e = experiment("paper", duration=0.05, simulator="mujoco")
        v = np.zeros(e.plant.scene.model.nv)
        v[0] = 2e10
        e.plant.reset(e.plant.q, v)
        return e

    result = _assert_same_runs(make)
    assert result.status == "diverged" and result.message.startswith("MuJoCo found a NaN")
    assert result.arrays["t"].size == 1


@needs_mujoco
def test_a_build_for_another_mujoco_runs_mujoco_in_the_python_loop(monkeypatch):
    loaded = compiled_loop.loop_module()
    assert compiled_loop.mujoco_form(loaded) == "compiled"
    assert compiled_loop.form().endswith("MuJoCo plants: compiled)")
    monkeypatch.setattr(loaded, "MUJOCO_VERSION", 3002000)
    said = compiled_loop.mujoco_form(loaded)
    assert said.startswith("python (the compiled loop was built for MuJoCo 3.2.0, ")
    e = experiment("paper", duration=0.01, simulator="mujoco")
    assert simulate_sampled(e.plant, e.controllers, e.desired, 0.01, 1e-3, plan=e.plan()).loop == (
        "python"
    )


@needs_mujoco
def test_a_stop_asked_as_the_compiled_loop_hands_a_sample_over_is_answered_after_it():
    """The C++ stepped the plant to the sample it hands over: Python computes that sample before
    it answers a stop, so the run ends there, and MuJoCo's instability in that step is said."""
    e = experiment("paper", duration=0.05, simulator="mujoco")
    v = np.zeros(e.plant.scene.model.nv)
    v[0] = 2e10  # MuJoCo's first step finds the state unstable
    e.plant.reset(e.plant.q, v)
    result = simulate_sampled(
        e.plant, e.controllers, e.desired, 0.05, 1e-3, plan=e.plan(), stop=lambda: signal.SIGTERM
    )
    assert result.status == "diverged" and result.message.startswith("MuJoCo found a NaN")


@needs_mujoco
def test_a_mujoco_error_in_a_compiled_step_fails_the_run_and_keeps_its_log():
    """MuJoCo's own error (here: an integrator it does not know) ends the process through its
    default hook; in the compiled loop it fails the run, with the samples before it kept, as
    in the Python loop (where the bindings raise mujoco.FatalError)."""
    results = []
    for compiled in (True, False):
        e = experiment("paper", duration=0.2, simulator="mujoco")
        e.plant.mj_model.opt.integrator = 99
        with contextlib.nullcontext() if compiled else compiled_loop.python_loop():
            results.append(
                simulate_sampled(e.plant, e.controllers, e.desired, 0.2, 1e-3, plan=e.plan())
            )
    fast, slow = results
    assert fast.status == slow.status == "failed"
    assert "integrator" in fast.message.lower() and "integrator" in slow.message.lower()
    assert fast.arrays["t"].size == slow.arrays["t"].size == 1
    _assert_bits_equal(fast.arrays["object.pose"], slow.arrays["object.pose"])


@needs_mujoco
def test_a_plant_measured_before_the_run_starts_the_compiled_loop_as_the_python_one():
    """`measure` before the run leaves MuJoCo's data fresh: the loop does not compute it again."""

    def make():
        e = experiment("panda_pair", duration=0.1, simulator="mujoco")
        e.plant.measure()
        return e

    _assert_same_runs(make)


@pytest.mark.skipif(not HAS_MUJOCO, reason="mujoco is not installed")
def test_the_install_built_mujocos_plant_in():
    """`make` installs mujoco before the build, which reads its headers (hatch_build.py)."""
    assert compiled_loop.mujoco_form(compiled_loop.loop_module()) == "compiled"


@pytest.mark.plumbing
def test_a_built_wheel_carries_the_compiled_loop_and_runs_it_where_it_is_installed(tmp_path):
    """`make wheel`: a machine with a compiler builds it for one without (same pin and Python)."""
    import zipfile

    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
         str(tmp_path), str(ROOT)],
        check=True, env=os.environ | {"COOP_PIN_REQUIRE_KERNEL": "1"},
    )  # fmt: skip
    wheel = next(tmp_path.glob("coop_pin-*.whl"))
    assert not wheel.name.endswith("-none-any.whl")  # a binary wheel, tagged for this platform
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.startswith("coop_pin/_compiled_loop.") and n.endswith(".so") for n in names)
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
         str(wheel)],
        check=True,
    )  # fmt: skip
    said = subprocess.run(
        [sys.executable, "-c",
         "from coop_pin import compiled_loop; print(compiled_loop.__file__); "
         "print(compiled_loop.form())"],
        check=True, capture_output=True, text=True, cwd=tmp_path,
        env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
    ).stdout.splitlines()  # fmt: skip
    assert said[0].startswith(str(target)) and said[1].startswith("compiled (C++, on pin ")


@needs_mujoco
def test_on_mujoco_its_implicitfast_integrator_too():
    plant = PlantConfig(integrator="implicitfast")
    _assert_same_runs(
        lambda: experiment("panda_pair", duration=0.4, simulator="mujoco", plant=plant)
    )
