"""DemoWriter / DemoReader round trip, validation errors, keypose history, keyframe rule."""
import os

import h5py
import numpy as np
import pytest

from energyaction import data
from energyaction.data import DemoReader, DemoWriter, Episode


def make_episode(rng, t=5, task="push_button", arm="left", images=False, seed=7):
    obs = {"object_slots": rng.standard_normal((t, 10, 34)).astype(np.float32),
           "object_mask": rng.random((t, 10)) < 0.5,
           "proprio": rng.standard_normal((t, 2, 16)).astype(np.float32),
           "task_id": np.full(t, 3, dtype=np.int64)}
    if images:
        obs["front_rgb"] = rng.integers(0, 255, (t, 64, 64, 3), dtype=np.uint8)
        obs["front_depth"] = rng.random((t, 64, 64)).astype(np.float32)
    actions = rng.standard_normal((t, 16))
    init = rng.standard_normal(16)
    return Episode(obs=obs, actions=actions, history=data.keypose_history(init, actions), task=task, seed=seed,
                   variation=1, arm=arm, instruction="push the red button", success=True,
                   info={"reached": np.ones(t, dtype=bool), "duration": rng.random(t)})


def assert_episode_equal(a, b):
    assert a.obs.keys() == b.obs.keys()
    for k in a.obs:
        assert a.obs[k].dtype == b.obs[k].dtype
        np.testing.assert_array_equal(a.obs[k], b.obs[k])
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.history, b.history)
    for k in a.info:
        np.testing.assert_array_equal(a.info[k], b.info[k])
    assert (a.task, a.seed, a.variation, a.arm, a.instruction, a.success) == \
           (b.task, b.seed, b.variation, b.arm, b.instruction, b.success)


def test_round_trip_identical_arrays(tmp_path, rng):
    path = tmp_path / "demos.h5"
    eps = [make_episode(rng, t=4, arm="left"), make_episode(rng, t=6, arm="right", images=True),
           make_episode(rng, t=3, arm="both", task="dual_push_buttons")]
    for key in ("front_rgb", "front_depth"):
        eps[1].obs.pop(key)
    img = make_episode(rng, t=2, images=True)
    with DemoWriter(str(path), attrs={"note": "x", "meta": {"a": [1, 2]}}) as w:
        for e in eps + [img]:
            w.add(e)
        assert len(w) == 4
        assert not path.exists()  # atomic: only the temporary file exists until close
    with DemoReader(str(path)) as r:
        assert len(r) == 4 and r.lengths == [4, 6, 3, 2]
        assert r.attrs["format"] == data.FORMAT_NAME and r.attrs["format_version"] == data.FORMAT_VERSION
        assert r.attrs["meta"] == {"a": [1, 2]}
        for i, e in enumerate(eps + [img]):
            assert_episode_equal(r.episode(i), e)
        np.testing.assert_array_equal(r.keyframes(1), np.concatenate([eps[1].history[:1, -1], eps[1].actions]))
        s = r.samples(obs_keys=["object_slots", "proprio", "task_id"])
        n = 15
        assert s["obs/object_slots"].shape == (n, 10, 34) and s["history"].shape == (n, 3, 16)
        assert s["target"].shape == (n, 16)
        np.testing.assert_array_equal(s["episode"], np.repeat([0, 1, 2, 3], [4, 6, 3, 2]))
        np.testing.assert_array_equal(s["arm"], np.repeat([0, 1, 2, 0], [4, 6, 3, 2]))
        np.testing.assert_array_equal(s["target"][4:10], eps[1].actions)
        np.testing.assert_array_equal(s["obs/object_slots"][10:13], eps[2].obs["object_slots"])
        full = r.samples()
        assert "obs/front_rgb" not in full  # keys of episode 0 define the sample keys
    with h5py.File(path, "r") as f:  # images compressed, one chunk per frame
        ds = f["data/demo_3/obs/front_rgb"]
        assert ds.compression == "gzip" and ds.chunks == (1, 64, 64, 3)
        assert f["data/demo_0/obs/object_slots"].compression is None


def test_no_leftover_on_error_and_overwrite_guard(tmp_path, rng):
    path = tmp_path / "d.h5"
    with pytest.raises(RuntimeError):
        with DemoWriter(str(path)) as w:
            w.add(make_episode(rng))
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []
    with DemoWriter(str(path)) as w:
        w.add(make_episode(rng))
    with pytest.raises(FileExistsError, match="exists"):
        DemoWriter(str(path))
    with DemoWriter(str(path), overwrite=True) as w:
        w.add(make_episode(rng, t=2))
    assert DemoReader(str(path)).lengths == [2]
    assert sorted(os.listdir(tmp_path)) == ["d.h5"]
    mask = os.umask(0)
    os.umask(mask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's private 0600


def test_writer_validates_episodes(tmp_path, rng):
    with DemoWriter(str(tmp_path / "v.h5")) as w:
        e = make_episode(rng)
        e.actions = e.actions[:, :8]
        with pytest.raises(ValueError, match=r"actions: expected shape \(T, 16\)"):
            w.add(e)
        e = make_episode(rng)
        e.obs["proprio"] = e.obs["proprio"][:2]
        with pytest.raises(ValueError, match="obs/proprio: expected leading dimension T = 5"):
            w.add(e)
        e = make_episode(rng)
        e.arm = "middle"
        with pytest.raises(ValueError, match="arm"):
            w.add(e)
        e = make_episode(rng)
        e.history = e.history[:, :2]
        with pytest.raises(ValueError, match="history"):
            w.add(e)
        e = make_episode(rng)
        e.actions[0, 0] = np.nan
        with pytest.raises(ValueError, match="finite"):
            w.add(e)


def test_truncated_file_raises_clear_error(tmp_path, rng):
    path = tmp_path / "t.h5"
    with DemoWriter(str(path)) as w:
        for _ in range(3):
            w.add(make_episode(rng, images=True))
    size = path.stat().st_size
    with open(path, "r+b") as f:
        f.truncate(size // 2)
    with pytest.raises(ValueError, match=r"t\.h5.*(truncated|corrupt)"):
        DemoReader(str(path))


def test_foreign_and_non_hdf5_files_raise_clear_error(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.create_dataset("x", data=np.arange(3))
    with pytest.raises(ValueError, match=r"foreign\.h5: not an energyaction demonstration file"):
        DemoReader(str(foreign))
    newer = tmp_path / "newer.h5"
    with h5py.File(newer, "w") as f:
        f.attrs["format"] = data.FORMAT_NAME
        f.attrs["format_version"] = data.FORMAT_VERSION + 1
    with pytest.raises(ValueError, match=r"newer\.h5: unsupported format_version"):
        DemoReader(str(newer))
    text = tmp_path / "notes.h5"
    text.write_text("hello")
    with pytest.raises(ValueError, match=r"notes\.h5: not a readable HDF5 file"):
        DemoReader(str(text))
    with pytest.raises(FileNotFoundError):
        DemoReader(str(tmp_path / "missing.h5"))


def test_incomplete_structure_raises(tmp_path, rng):
    path = tmp_path / "s.h5"
    with DemoWriter(str(path)) as w:
        w.add(make_episode(rng))
        w.add(make_episode(rng))
    with h5py.File(path, "a") as f:
        del f["data/demo_1/history"]
    with pytest.raises(ValueError, match=r"s\.h5: data/demo_1: missing 'history'"):
        DemoReader(str(path))
    with h5py.File(path, "a") as f:
        del f["data/demo_1"]
    with pytest.raises(ValueError, match="expected groups demo_0..demo_1"):
        DemoReader(str(path))


def test_keypose_history():
    init = np.arange(16.0)
    actions = np.stack([np.full(16, 100.0 + k) for k in range(4)])
    h = data.keypose_history(init, actions)
    assert h.shape == (4, 3, 16)
    np.testing.assert_array_equal(h[0], [init, init, init])
    np.testing.assert_array_equal(h[1], [init, init, actions[0]])
    np.testing.assert_array_equal(h[2], [init, actions[0], actions[1]])
    np.testing.assert_array_equal(h[3], [actions[0], actions[1], actions[2]])
    with pytest.raises(ValueError, match="actions"):
        data.keypose_history(init, np.zeros((3, 8)))


def test_keyframe_rule():
    t = 40
    v = np.ones((t, 2, 7))
    g = np.ones((t, 2))
    v[10:15] = 0.0            # both arms rest for 5 frames -> one keyframe at 10 (4-frame buffer)
    g[20:, 1] = 0.0           # right gripper closes at frame 20
    v[30:33, 0] = 0.0         # only the left arm rests -> no keyframe
    keys = data.keyframe_indices(g, v)
    assert keys.tolist() == [10, 20, t - 1]
    assert data.keyframe_indices(np.ones((5, 1)), np.ones((5, 7))).tolist() == [4]
    v[10:16] = 0.0            # a longer rest is split every 5 frames (RLBench's buffer)
    assert data.keyframe_indices(g, v).tolist() == [10, 15, 20, t - 1]
    # A rest right before the end merges into the final keyframe.
    v2 = np.ones((12, 7))
    v2[9:] = 0.0
    assert data.keyframe_indices(np.ones(12), v2).tolist() == [9, 11]
    with pytest.raises(ValueError, match="joint_velocities"):
        data.keyframe_indices(np.ones((5, 2)), np.ones((4, 14)))


def test_atomic_write_replaces_whole_file_or_nothing(tmp_path):
    target = tmp_path / "sub" / "out.json"
    data.atomic_write(target, "first")
    assert target.read_text() == "first"
    data.atomic_write(target, b"second")
    assert target.read_bytes() == b"second"
    with pytest.raises(TypeError):
        data.atomic_write(target, object())          # fails before the rename
    assert target.read_bytes() == b"second"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.json"]   # no temp file left
