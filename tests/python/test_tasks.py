"""Built-in tasks on the Bullet dual-Panda scene: registry, resets, observations, expert success."""
import time

import numpy as np
import pytest

from energyaction import tasks

UNIMANUAL = tasks.names("unimanual")
BIMANUAL = tasks.names("bimanual")
ALL = UNIMANUAL + BIMANUAL
EXPERT_SEEDS = 20
MIN_SUCCESS = 0.95

_cache = {}


def task_instance(name):
    """One task object per name for the whole module (building a scene costs a few ms; resets are cheap)."""
    if name not in _cache:
        _cache[name] = tasks.make(name, seed=0)
    return _cache[name]


def test_registry_covers_the_suite():
    assert len(UNIMANUAL) >= 12
    for name in ("reach_target", "push_button", "pick_and_lift_block", "open_drawer", "push_box"):
        assert name in UNIMANUAL
    for name in ("dual_push_buttons", "coordinated_lift_ball", "coordinated_push_box", "handover_item_easy"):
        assert name in BIMANUAL
    assert len(set(ALL)) == len(ALL)
    assert [tasks.task_id(n) for n in ALL] == list(range(len(ALL)))
    with pytest.raises(ValueError, match="valid names: reach_target"):
        tasks.make("reach_targets")


@pytest.mark.parametrize("name", ALL)
def test_reset_state_and_observation(name):
    task = task_instance(name)
    kind = "bimanual" if name in BIMANUAL else "unimanual"
    assert task.kind == kind and task.instruction
    states, slots = {}, {}
    for seed in (3, 4, 5):
        obs = task.reset(seed)
        assert not task.success(), f"{name}: success right after reset (seed {seed})"
        assert obs["object_slots"].shape == (tasks.NUM_SLOTS, tasks.SLOT_FEATURES)
        assert obs["object_mask"].dtype == bool and obs["object_mask"].any()
        assert obs["proprio"].shape == (2, tasks.PROPRIO_DIM)
        assert int(obs["task_id"]) == tasks.task_id(name)
        assert np.all(np.isfinite(obs["object_slots"])) and np.all(np.isfinite(obs["proprio"]))
        assert np.all(obs["object_slots"][~obs["object_mask"]] == 0)
        states[seed] = task.scene.state_vector()
        slots[seed] = obs["object_slots"]
    # Different seeds: different initial states.
    assert not np.array_equal(slots[3], slots[4]) and not np.array_equal(slots[4], slots[5])
    # Same seed: the bit-identical state, after other episodes on the same object and in a new one.
    task.reset(4)
    for step in task.expert():
        task.step(step.action, cartesian=step.cartesian)
        break
    task.reset(3)
    np.testing.assert_array_equal(task.scene.state_vector(), states[3])
    fresh = tasks.make(name, seed=3)
    np.testing.assert_array_equal(fresh.scene.state_vector(), states[3])
    np.testing.assert_array_equal(fresh.observation()["object_slots"], slots[3])


@pytest.mark.parametrize("name", UNIMANUAL)
def test_unimanual_tasks_use_either_arm(name):
    left = tasks.make(name, seed=7, arm="left")
    right = tasks.make(name, seed=7, arm="right")
    assert left.arm == "left" and right.arm == "right"
    yl = left.observation()["object_slots"][0, 1]
    yr = right.observation()["object_slots"][0, 1]
    assert yl > yr  # objects are placed in front of the active arm
    drawn = {tasks.make(name, seed=s).arm for s in range(8)}
    assert drawn == {"left", "right"}


def test_observation_is_task_agnostic():
    shapes = {name: {k: v.shape for k, v in task_instance(name).observation().items()} for name in ALL}
    assert len({tuple(sorted(s.items())) for s in shapes.values()}) == 1


def test_replaying_expert_actions_reproduces_the_episode():
    task = task_instance("pick_and_lift_block")
    task.reset(11)
    actions = []
    for step in task.expert():
        task.step(step.action, cartesian=step.cartesian)
        actions.append((step.action, step.cartesian))
    final = task.scene.state_vector()
    task.reset(11)
    for a, c in actions:
        task.step(a, cartesian=c)
    np.testing.assert_array_equal(task.scene.state_vector(), final)
    assert task.success()


def run_expert(task, seed):
    task.reset(seed)
    reports = []
    for step in task.expert():
        reports.append(task.step(step.action, cartesian=step.cartesian))
    return task.success(), reports


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_expert_success_rate(name):
    task = task_instance(name)
    t0 = time.perf_counter()
    outcomes = [run_expert(task, seed)[0] for seed in range(EXPERT_SEEDS)]
    rate = float(np.mean(outcomes))
    per_episode = (time.perf_counter() - t0) / EXPERT_SEEDS
    failed = [s for s, ok in enumerate(outcomes) if not ok]
    assert rate >= MIN_SUCCESS, f"{name}: expert success {rate:.0%} < {MIN_SUCCESS:.0%} (failed seeds {failed})"
    assert per_episode < 10.0, f"{name}: {per_episode:.1f} s per episode"
