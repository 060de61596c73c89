"""Task base class and registry, on a pure-Python point-mass task (no Bullet scene needed)."""
import numpy as np
import pytest

from energyaction import tasks
from energyaction.tasks import ExpertStep, ObjectState, Task


class PointReachTask(Task):
    """Arms are points that jump to the commanded keypose; reach a random target with the active arm.
    Seeds divisible by 4 make the expert miss (to exercise failure filtering)."""

    name = "test_point_reach"
    kind = "unimanual"
    variations = ("red target", "blue target")

    def _build(self, rng):
        side = 1.0 if self.arm == "left" else -1.0
        self.target = np.array([rng.uniform(0.3, 0.6), side * rng.uniform(0.1, 0.4), rng.uniform(0.05, 0.3)])
        self.tcp = {"left": np.array([0.3, 0.37, 0.4]), "right": np.array([0.3, -0.37, 0.4])}
        self.grip = {"left": 1.0, "right": 1.0}

    def _objects(self):
        return [ObjectState("target_zone", self.target, size=np.full(3, 0.02))]

    def _pose(self, arm):
        return np.concatenate([self.tcp[arm], [1.0, 0.0, 0.0, 0.0], [self.grip[arm]]])

    def _current_keypose(self):
        return np.concatenate([self._pose("left"), self._pose("right")])

    def _proprio(self):
        out = np.zeros((2, tasks.PROPRIO_DIM))
        for k, arm in enumerate(tasks.ARMS):
            out[k, :8] = self._pose(arm)
            out[k, 15] = 0.08 * self.grip[arm]
        return out

    def _execute(self, action, cartesian):
        for k, arm in enumerate(tasks.ARMS):
            self.tcp[arm] = action[8 * k: 8 * k + 3].copy()
            self.grip[arm] = action[8 * k + 7]
        return {"reached": True, "why": "", "duration": 0.5, "arm_contacts": 0, "peak_force": 0.0}

    def _expert(self):
        above = self.target + [0.0, 0.0, 0.1]
        yield ExpertStep(self.compose({self.arm: np.concatenate([above, [1, 0, 0, 0, 1]])}), label="above")
        goal = self.target + (np.array([0.05, 0, 0]) if self.seed % 4 == 0 else 0.0)
        yield ExpertStep(self.compose({self.arm: np.concatenate([goal, [1, 0, 0, 0, 0]])}), cartesian=True)

    def _success(self):
        return bool(np.linalg.norm(self.tcp[self.arm] - self.target) < 0.01)

    def _instruction(self):
        return f"reach the {self.variations[self.variation]} with the {self.arm} arm"


@pytest.fixture
def point_task():
    tasks.register(PointReachTask)
    yield PointReachTask
    tasks.unregister(PointReachTask.name)


def test_registry_lists_and_makes(point_task):
    assert "test_point_reach" in tasks.names()
    assert "test_point_reach" in tasks.names("unimanual")
    assert "test_point_reach" not in tasks.names("bimanual")
    t = tasks.make("test_point_reach", seed=5, arm="right")
    assert isinstance(t, PointReachTask) and t.arm == "right" and t.seed == 5
    assert t.task_id == tasks.names().index("test_point_reach")


def test_unknown_name_lists_valid_names(point_task):
    with pytest.raises(ValueError, match="unknown task 'nope'.*test_point_reach"):
        tasks.make("nope")
    with pytest.raises(ValueError, match="kind"):
        tasks.names("trimanual")


def test_register_rejects_duplicates_and_non_tasks(point_task):
    class Other(PointReachTask):
        pass
    with pytest.raises(ValueError, match="already registered"):
        tasks.register(Other)
    with pytest.raises(ValueError, match="Task subclass"):
        tasks.register(int)


def test_observation_fixed_shapes(point_task):
    t = tasks.make("test_point_reach", seed=1)
    obs = t.observation()
    assert obs["object_slots"].shape == (tasks.NUM_SLOTS, tasks.SLOT_FEATURES)
    assert obs["object_slots"].dtype == np.float32
    assert obs["object_mask"].tolist() == [True] + [False] * (tasks.NUM_SLOTS - 1)
    assert obs["proprio"].shape == (2, tasks.PROPRIO_DIM) and obs["proprio"].dtype == np.float32
    assert obs["task_id"].shape == () and obs["task_id"].dtype == np.int64
    slot = obs["object_slots"][0]
    np.testing.assert_allclose(slot[:3], t.target, atol=1e-6)
    np.testing.assert_allclose(slot[3:9], [1, 0, 0, 0, 1, 0])  # identity: first two columns
    assert slot[12 + tasks.OBJECT_TYPES.index("target_zone")] == 1.0
    assert slot[12:].sum() == 1.0
    assert np.all(obs["object_slots"][1:] == 0)


def test_seeded_reset_and_arm_variation_draw(point_task):
    a = tasks.make("test_point_reach", seed=3)
    b = tasks.make("test_point_reach", seed=3)
    c = tasks.make("test_point_reach", seed=4)
    np.testing.assert_array_equal(a.observation()["object_slots"], b.observation()["object_slots"])
    assert (a.arm, a.variation) == (b.arm, b.variation)
    assert not np.array_equal(a.observation()["object_slots"], c.observation()["object_slots"])
    arms = {tasks.make("test_point_reach", seed=s).arm for s in range(20)}
    assert arms == {"left", "right"}
    assert {tasks.make("test_point_reach", seed=s).variation for s in range(20)} == {0, 1}
    assert "blue" in tasks.make("test_point_reach", seed=0, variation=1).instruction
    with pytest.raises(ValueError, match="variation"):
        tasks.make("test_point_reach", variation=2)
    with pytest.raises(ValueError, match="arm"):
        tasks.make("test_point_reach", arm="both")


def test_history_and_step(point_task):
    t = tasks.make("test_point_reach", seed=1, arm="left")
    init = t.current_keypose()
    np.testing.assert_array_equal(t.history, np.repeat(init[None], 3, axis=0))
    steps = list(t.expert())
    t2 = tasks.make("test_point_reach", seed=1, arm="left")
    executed = []
    for s in t2.expert():
        t2.step(s.action, cartesian=s.cartesian)
        executed.append(s.action)
    assert len(steps) == 2 and t2.num_steps == 2
    np.testing.assert_array_equal(t2.history, np.stack([init, executed[0], executed[1]]))
    assert t2.success()
    with pytest.raises(ValueError, match=r"action: expected shape \(16,\)"):
        t2.step(np.zeros(8))
    with pytest.raises(ValueError, match="finite"):
        t2.step(np.full(16, np.nan))


def test_validate_action_normalises():
    a = np.zeros(16)
    a[3:7] = [0, 0, 0, -2.0]
    a[11:15] = [0, 0, 1.0, 1.0]
    a[7], a[15] = 1.7, -0.2
    v = tasks.validate_action(a)
    np.testing.assert_allclose(v[3:7], [0, 0, 0, 1])
    np.testing.assert_allclose(v[11:15], np.array([0, 0, 1, 1]) / np.sqrt(2))
    assert v[7] == 1.0 and v[15] == 0.0
    with pytest.raises(ValueError, match="zero norm"):
        tasks.validate_action(np.zeros(16))


def test_slot_array_rejects_bad_objects():
    with pytest.raises(ValueError, match="unknown object type"):
        tasks.slot_array([ObjectState("spaceship", np.zeros(3))])
    with pytest.raises(ValueError, match="at most"):
        tasks.slot_array([ObjectState("block", np.zeros(3))] * (tasks.NUM_SLOTS + 1))


def test_one_executor_rule_for_experts_and_policies(point_task):
    """Task.step(action) without a flag and the expert's steps use the same segment rule."""
    from energyaction.tasks.base import CARTESIAN_MAX_TRANSLATION
    t = tasks.make("test_point_reach", seed=1, arm="left")
    seen = []
    real = t._execute
    t._execute = lambda a, cartesian: (seen.append(cartesian), real(a, cartesian))[1]
    cur = t.current_keypose()
    short = cur.copy()
    short[2] += 0.05
    far = cur.copy()
    far[0] += CARTESIAN_MAX_TRANSLATION + 0.05
    turned = cur.copy()
    turned[3:7] = [0.0, 0.0, np.sin(0.2), np.cos(0.2)]   # 23 degrees about z
    assert t.segment_is_cartesian(short) and not t.segment_is_cartesian(far)
    assert not t.segment_is_cartesian(turned)
    assert t.segment_is_cartesian(cur)                     # nothing moves (e.g. a gripper change)
    t.step(short)
    t.step(far)
    assert seen == [True, False]
    t2 = tasks.make("test_point_reach", seed=1, arm="left")
    for s in t2.expert():
        assert s.cartesian == t2.segment_is_cartesian(s.action)
        t2.step(s.action)
