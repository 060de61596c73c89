"""Same task and seed give bit-identical physics whatever the process simulated before."""
import hashlib
import os
import subprocess
import sys

import pytest

from energyaction import tasks

SCRIPT = """
import hashlib, sys
from energyaction import tasks
def final_state(name, seed):
    task = tasks.make(name, seed=seed)
    task.reset(seed)
    for step in task.expert():
        task.step(step.action, cartesian=step.cartesian)
    return hashlib.sha1(task.scene.state_vector().tobytes()).hexdigest()
print(final_state(sys.argv[1], int(sys.argv[2])))
"""


def final_state(name, seed, task=None):
    task = task or tasks.make(name, seed=seed)
    task.reset(seed)
    for step in task.expert():
        task.step(step.action, cartesian=step.cartesian)
    return hashlib.sha1(task.scene.state_vector().tobytes()).hexdigest()


@pytest.mark.slow
def test_expert_episode_is_reproducible_across_processes_and_run_orders():
    name, seed = "dual_push_buttons", 3
    fresh = subprocess.run([sys.executable, "-c", SCRIPT, name, str(seed)], capture_output=True, text=True,
                           env=dict(os.environ), check=True).stdout.strip()
    final_state("pick_up_cup", 2)                 # other simulation first, in this process
    assert final_state(name, seed) == fresh
    reused = tasks.make(name, seed=0)             # the same task object after another episode
    final_state(name, 7, reused)
    assert final_state(name, seed, reused) == fresh
