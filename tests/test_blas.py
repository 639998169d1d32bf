"""One BLAS thread for coop-pin's computations in a library session, the user's setting kept."""

import json
import os
import subprocess
import sys

from coop_pin.blas import BLAS_THREAD_VARIABLES

_PROBE = """
import json
import numpy  # first, as a notebook does: too late for OPENBLAS_NUM_THREADS
from threadpoolctl import threadpool_info

from coop_pin.blas import one_blas_thread
from coop_pin.control import regressor
from coop_pin.experiment import ExperimentConfig, paper_experiment


def threads():
    return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]


seen = {"before": threads()}
with one_blas_thread():
    seen["inside"] = threads()
seen["after"] = threads()
find = regressor.find_base_parameters


def recording(*args, **kwargs):  # called by make_controllers, for each robot's regressor
    seen["building"] = threads()
    return find(*args, **kwargs)


regressor.find_base_parameters = recording
experiment = paper_experiment(ExperimentConfig(duration=0.05))
signals = experiment.desired.__class__.__call__


def planning(self, t):
    seen["planning"] = threads()
    return signals(self, t)


experiment.desired.__class__.__call__ = planning
experiment.run()
seen["after the run"] = threads()
print(json.dumps(seen))
"""


def _threads(environment: dict[str, str]) -> dict[str, list[int]]:
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES} | environment
    done = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_library_session_builds_plans_and_runs_on_one_blas_thread_and_gets_its_own_back():
    seen = _threads({})
    assert seen["before"] and all(n >= 1 for n in seen["before"])
    assert seen["inside"] == seen["building"] == seen["planning"] == [1] * len(seen["before"])
    assert seen["after"] == seen["after the run"] == seen["before"]


def test_a_number_the_user_set_is_left_as_it_is():
    seen = _threads({"OPENBLAS_NUM_THREADS": "2"})
    assert seen["inside"] == seen["building"] == seen["planning"] == seen["before"]


_THREADS = """
import json, threading
import numpy
from threadpoolctl import threadpool_info

from coop_pin.blas import one_blas_thread


def threads():
    return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]


seen, a_in, a_out, b_in, b_out = {"before": threads()}, *(threading.Event() for _ in range(4))


def a():
    with one_blas_thread():
        a_in.set()
        b_in.wait()
    a_out.set()


def b():
    a_in.wait()
    with one_blas_thread():
        b_in.set()
        a_out.wait()
        seen["b inside, a left"] = threads()
    b_out.set()


workers = [threading.Thread(target=a), threading.Thread(target=b)]
for w in workers:
    w.start()
for w in workers:
    w.join()
seen["after both"] = threads()
print(json.dumps(seen))
"""


def test_blocks_in_other_threads_than_the_main_one_leave_the_count_alone():
    """The count is the process's: two threads that overlap could not each restore it."""
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    done = subprocess.run(
        [sys.executable, "-c", _THREADS], capture_output=True, text=True, check=True, env=env
    )
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    assert seen["b inside, a left"] == seen["after both"] == seen["before"]
