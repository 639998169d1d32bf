"""How heavy a box the Panda pair carries: the payload check, and runs with and without limits.

The built-in `panda_pair` scene holds the shipped 1 kg box; here its mass and inertia are scaled
by each factor given (a temporary URDF). For each factor: what `coop-pin check` says (the torque
the desired motion needs against the effort limits, or its refusal), then the run with the
actuators saturating at the limits (the default) and without (`--no-limits`, the ideal law).
Run: python examples/payload_limits.py [duration_s] [factor ...]   (default: 3 s; 1 10 22 30)
"""

import dataclasses
import re
import sys
import tempfile
from pathlib import Path

import coop_pin as cp
from coop_pin.app.checks import check_scene
from coop_pin.errors import LimitExceeded
from coop_pin.experiments import scene_experiment
from coop_pin.metrics import compute_metrics
from coop_pin.plant.plant import PlantConfig
from coop_pin.resources import shipped_urdf


def heavy_scene(factor: float, folder: Path) -> cp.SceneSpec:
    """The Panda pair holding the box with its mass and inertia times `factor`."""
    text = shipped_urdf("box").read_text()
    inertial = re.search(r"<inertial>.*?</inertial>", text, re.S).group(0)
    scaled = re.sub(
        r'(mass value|ixx|iyy|izz)="([0-9.]+)"',
        lambda m: f'{m.group(1)}="{float(m.group(2)) * factor:g}"',
        inertial,
    )
    box = folder / f"box_x{factor:g}.urdf"
    box.write_text(text.replace(inertial, scaled))
    spec = cp.load_scene_spec("panda_pair")
    return dataclasses.replace(spec, object=dataclasses.replace(spec.object, source=str(box)))


def check_verdict(spec: cp.SceneSpec) -> str:
    """The payload line of `coop-pin check`, or its refusal."""
    try:
        report = check_scene(spec)
    except LimitExceeded as e:
        return f"refused: {e.joint} needs {e.value:.1f} > {e.limit:g} N m at t = {e.t:.2f} s"
    line = next(x for x in report.splitlines() if "within the effort limits" in x)
    return "ok: " + line.split("(", 1)[1].rstrip(")")


def run(spec: cp.SceneSpec, duration: float, limits: bool) -> str:
    """One run: its status, the left arm's saturated share, the final object error."""
    config = cp.ExperimentConfig(duration=duration, plant=PlantConfig(torque_limits=limits))
    experiment = scene_experiment(cp.build_scene(spec), config)
    result = experiment.run()
    metrics = compute_metrics(result.arrays, ["left", "right"])
    saturated = max(m["saturated_fraction"] for m in metrics["robots"].values())
    error = metrics["object_position_error_final"]
    return f"{result.status}, saturated {saturated:.0%}, final error {error:.3g} m"


def main(duration: float, factors: list[float]) -> None:
    """Print one block per factor."""
    with tempfile.TemporaryDirectory() as folder:
        for factor in factors:
            spec = heavy_scene(factor, Path(folder))
            print(f"box x{factor:g} ({factor:g} kg)")
            print(f"  check:       {check_verdict(spec)}")
            print(f"  limits:      {run(spec, duration, True)}")
            print(f"  --no-limits: {run(spec, duration, False)}")


if __name__ == "__main__":
    arguments = [float(x) for x in sys.argv[1:]]
    main(arguments[0] if arguments else 3.0, arguments[1:] or [1.0, 10.0, 22.0, 30.0])
