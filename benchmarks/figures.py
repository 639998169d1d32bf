"""Drawing a run's figures in one process: fixed margins (checked) against a tight layout.

`python benchmarks/figures.py [--rounds N]` runs the paper pair and the Panda pair for 6 s
(without figures), then draws each run's ten figures from its files with `write_figures`, in
turn with the package's layout (`coop_pin.app.plots.layout.png`: fixed margins,
laid out tight only where the check fails) and with every figure laid out tight before it is
drawn (what `png` did before 2026-12-22). The rounds are interleaved after a warm-up; medians.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

from coop_pin.app.cli import single_threaded_blas

single_threaded_blas()

import coop_pin.app.plots.layout as layout  # noqa: E402
from coop_pin.app.plots import write_figures  # noqa: E402
from coop_pin.app.run import run_experiment  # noqa: E402
from coop_pin.app.runs import read_run  # noqa: E402
from coop_pin.experiments import ExperimentConfig, scene_experiment  # noqa: E402
from coop_pin.scene import build_scene, load_scene_spec  # noqa: E402

SCENES = ("paper", "panda_pair")


def tight_png(fig) -> bytes:
    """The figure laid out tight, then drawn: one layout pass and one drawing per figure."""
    fig.set_dpi(layout.DPI)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi="figure")
    return buffer.getvalue()


@contextlib.contextmanager
def tight_layout_only():
    original = layout.png
    layout.png = tight_png
    import coop_pin.app.plots.write as write

    write.png = tight_png
    try:
        yield
    finally:
        layout.png = write.png = original


def counted_checks():
    """Wrap `layout.fits` to count the figures that fail it (laid out tight)."""
    failed = []
    original = layout.fits

    def fits(fig):
        ok = original(fig)
        if not ok:
            failed.append(fig)
        return ok

    layout.fits = fits
    return failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="counted rounds (default 3)")
    args = parser.parse_args(argv)
    print("| scene | fixed margins [s] | tight layout [s] | fixed / tight | laid out tight |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for scene in SCENES:
            folder = Path(tmp) / scene
            experiment = scene_experiment(
                build_scene(load_scene_spec(scene)), ExperimentConfig(duration=6.0)
            )
            run_experiment(experiment, folder, plots=False)
            arrays, metadata, _ = read_run(folder)
            times: dict[str, list[float]] = {"fixed": [], "tight": []}
            failed = counted_checks()
            for round_ in range(args.rounds + 1):
                for how in ("fixed", "tight"):
                    out = Path(tmp) / f"{scene}-{how}"
                    out.mkdir(exist_ok=True)
                    with tight_layout_only() if how == "tight" else contextlib.nullcontext():
                        start = time.perf_counter()
                        paths = write_figures(arrays, metadata, out)
                        seconds = time.perf_counter() - start
                    if round_:
                        times[how].append(seconds)
            fixed, tight = (statistics.median(times[k]) for k in ("fixed", "tight"))
            per_round = len(failed) // (args.rounds + 1)
            print(
                f"| {scene} | {fixed:.2f} | {tight:.2f} | {fixed / tight:.3f} | "
                f"{per_round} of {len(paths)} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
