"""Condition vectors: base frames, masking, standardisation, joint layout, errors."""
import numpy as np
import pytest

from energyaction.data import DemoReader
from energyaction.policies.features import (ARM_BASES, CLIP, ConditionEncoder, ObservationLayout, keypose_features,
                                            quat_to_r6, raw_arm_features)
from energyaction.train.synthetic import write_synthetic_demos


def _rotation_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_quat_to_r6_matches_rotation_matrix(rng):
    for _ in range(20):
        q = rng.normal(size=4)
        r = _rotation_matrix(q)
        np.testing.assert_allclose(quat_to_r6(q), np.concatenate([r[:, 0], r[:, 1]]), atol=1e-12)


@pytest.fixture
def samples(tmp_path):
    path = write_synthetic_demos(tmp_path / "uni.h5", "synthetic_pick", 0, episodes=6, seed=3)
    with DemoReader(str(path)) as r:
        return r.samples()


def test_arm_features_are_in_the_arm_base_frame(samples):
    layout = ObservationLayout.from_observation(samples, num_tasks=3)
    assert layout.arm_cond_dim == 10 * 35 + 10 + 8 + 11 + 30 + 3 + 3
    left = raw_arm_features(samples, samples["history"], "left", layout)
    right = raw_arm_features(samples, samples["history"], "right", layout)
    assert left.shape == right.shape == (len(samples["target"]), layout.arm_cond_dim)
    # slot 0 position relative to each base
    pos = samples["obs/object_slots"][:, 0, :3]
    np.testing.assert_allclose(left[:, 0:3], pos - ARM_BASES["left"], atol=1e-6)
    np.testing.assert_allclose(right[:, 0:3], pos - ARM_BASES["right"], atol=1e-6)
    # unused slots are all zero (features and mask flag)
    empty = ~samples["obs/object_mask"][0]
    slot_block = left[:, :10 * 35].reshape(len(left), 10, 35)
    assert np.all(slot_block[:, empty] == 0)
    # own proprio TCP and last history entry
    off = 10 * 35
    np.testing.assert_allclose(left[:, off:off + 10],
                               keypose_features(samples["obs/proprio"][:, 0, :8], ARM_BASES["left"]), atol=1e-6)
    # the other arm's TCP in this arm's base frame, then its gripper opening
    np.testing.assert_allclose(left[:, off + 18:off + 28],
                               keypose_features(samples["obs/proprio"][:, 1, :8], ARM_BASES["left"]), atol=1e-6)
    np.testing.assert_allclose(right[:, off + 18:off + 28],
                               keypose_features(samples["obs/proprio"][:, 0, :8], ARM_BASES["right"]), atol=1e-6)
    np.testing.assert_allclose(left[:, off + 28], samples["obs/proprio"][:, 1, -1], atol=1e-6)
    hist = left[:, off + 29:off + 59].reshape(-1, 3, 10)
    np.testing.assert_allclose(hist, keypose_features(samples["history"][:, :, 0:8], ARM_BASES["left"]), atol=1e-12)
    # task one-hot, arm one-hot, present flag
    tail = left[:, -6:]
    assert np.all(tail[:, 0] == 1) and np.all(tail[:, 1:3] == 0)
    assert np.all(tail[:, 3] == 1) and np.all(tail[:, 4] == 0) and np.all(tail[:, 5] == 1)
    assert np.all(right[:, -3:-1] == [0, 1])


def test_encoder_standardises_continuous_columns_only(samples):
    layout = ObservationLayout.from_observation(samples, num_tasks=3)
    enc = ConditionEncoder(layout).fit(samples, samples["history"], samples["arm"])
    c = enc.arms(samples, samples["history"], samples["arm"])
    assert c.dtype == np.float32
    cont = layout.continuous_columns()
    raw = np.concatenate([raw_arm_features({k: v[samples["arm"] == i] for k, v in samples.items()},
                                           samples["history"][samples["arm"] == i], i, layout) for i in (0, 1)])
    spread = raw.std(0)
    floors = layout.scale_floors()
    varying = cont & (spread > floors)
    assert varying.sum() > 10
    np.testing.assert_allclose(enc.std[varying], spread[varying])
    np.testing.assert_allclose(c[:, varying].mean(0), 0, atol=1e-4)
    np.testing.assert_allclose(c[:, varying].std(0), 1, atol=1e-3)
    # columns that barely vary keep their physical floor instead of a tiny spread
    quiet = cont & ~varying
    assert quiet.any()
    np.testing.assert_array_equal(enc.std[quiet], floors[quiet])
    assert np.all(np.abs(c) <= CLIP)
    assert np.all(c[:, -1] == 1.0)  # present flag untouched
    joint = enc.joint(samples, samples["history"])
    assert joint.shape == (len(c), 2 * layout.arm_cond_dim)
    np.testing.assert_array_equal(joint[:, :layout.arm_cond_dim], enc.arm(samples, samples["history"], 0))
    enc2 = ConditionEncoder.from_state_dict(enc.state_dict())
    np.testing.assert_array_equal(enc2.arm(samples, samples["history"], 1), enc.arm(samples, samples["history"], 1))


def test_bad_inputs_raise_value_errors(samples):
    layout = ObservationLayout.from_observation(samples, num_tasks=3)
    with pytest.raises(ValueError, match="history"):
        raw_arm_features(samples, samples["history"][:, :2], 0, layout)
    with pytest.raises(ValueError, match="arm"):
        raw_arm_features(samples, samples["history"], "middle", layout)
    with pytest.raises(ValueError, match="task_id"):
        raw_arm_features({**samples, "obs/task_id": samples["obs/task_id"] + 3}, samples["history"], 0, layout)
    with pytest.raises(ValueError, match="object_slots"):
        raw_arm_features({"object_slots": np.zeros(3)}, samples["history"], 0, layout)
    with pytest.raises(ValueError, match="missing key"):
        raw_arm_features({"object_slots": np.zeros((10, 34))}, samples["history"][0], 0, layout)


def test_symmetric_objects_get_canonical_rotations():
    from energyaction.policies.features import canonical_slot_rotations
    from energyaction.tasks.base import OBJECT_TYPES, SLOT_FEATURES
    rng = np.random.default_rng(0)
    slots = np.zeros((4, 10, SLOT_FEATURES))
    axis_tilt = []
    for b in range(4):
        yaw, tilt = rng.uniform(-np.pi, np.pi), rng.uniform(0, 0.5)
        cz, sz, ct, st = np.cos(yaw), np.sin(yaw), np.cos(tilt), np.sin(tilt)
        rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        rx = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
        r = rx @ rz                                   # spin about the own axis, then a tilt
        for k, name in enumerate(("ball", "cup", "block")):
            slots[b, k, 3:9] = np.concatenate([r[:, 0], r[:, 1]])
            slots[b, k, 12 + OBJECT_TYPES.index(name)] = 1
        axis_tilt.append(r[:, 2])
    out = canonical_slot_rotations(slots)
    np.testing.assert_allclose(out[:, 0, 3:9], np.tile([1, 0, 0, 0, 1, 0], (4, 1)))          # ball: identity
    for b in range(4):
        c0, c1 = out[b, 1, 3:6], out[b, 1, 6:9]
        np.testing.assert_allclose(np.cross(c0, c1), axis_tilt[b], atol=1e-12)            # cup keeps its axis
        np.testing.assert_allclose([c0 @ c0, c1 @ c1, c0 @ c1], [1, 1, 0], atol=1e-12)
    same_axis = slots.copy()
    np.testing.assert_allclose(out[:, 2], slots[:, 2])                                      # block unchanged
    # two cups that differ only by a spin about their axis give the same canonical rotation
    spin = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    r = np.stack([same_axis[0, 1, 3:6], same_axis[0, 1, 6:9], np.cross(same_axis[0, 1, 3:6], same_axis[0, 1, 6:9])], 1)
    r2 = r @ spin
    same_axis[0, 1, 3:9] = np.concatenate([r2[:, 0], r2[:, 1]])
    np.testing.assert_allclose(canonical_slot_rotations(same_axis)[0, 1], out[0, 1], atol=1e-12)


#: Documented bound on unclipped standardised inputs of closed-loop bimanual rollouts, for an
#: encoder fitted on unimanual data (docs/results/README.md; measured 8.6-12.0 on the demo tasks).
Z_BOUND = 20.0


@pytest.mark.slow
def test_stage1_statistics_stay_bounded_on_closed_loop_bimanual_rollouts(tmp_path):
    """Regression for the exploding-inputs bug: stage-1 statistics (unimanual demos, the other arm
    idle) applied to held-out closed-loop bimanual episodes must not give 100-sigma inputs."""
    from energyaction import collect, tasks
    from energyaction.train.data import load_samples
    files = []
    for name in ("pick_and_lift_block", "push_box", "push_button", "lift_ball"):
        out = tmp_path / f"{name}.h5"
        collect.collect(name, 4, 0, str(out), progress=False)
        files.append(str(out))
    uni = load_samples(files)
    layout = ObservationLayout.from_observation(uni, num_tasks=len(tasks.names()))
    enc = ConditionEncoder(layout).fit(uni, uni["history"], uni["arm"])
    worst = 0.0
    for name in ("coordinated_lift_ball", "coordinated_push_box", "dual_push_buttons"):
        task = tasks.make(name, seed=0)
        for seed in (9001, 9002):                      # not the collection seeds
            task.reset(seed)
            for step in task.expert():
                obs = task.observation()
                for arm in (0, 1):
                    z = enc.standardise(raw_arm_features(obs, task.history, arm, layout), clip=False)
                    worst = max(worst, float(np.abs(z).max()))
                    assert np.all(np.abs(enc.arm(obs, task.history, arm)) <= CLIP)
                task.step(step.action)
    assert worst < Z_BOUND, f"standardised inputs reached {worst:.1f} sigma"
