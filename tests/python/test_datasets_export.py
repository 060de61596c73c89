"""Datasets others read: robomimic's conventions in the demo HDF5, and the LeRobot export."""
import json
import os

import h5py
import numpy as np
import pytest

from energyaction import cli, collect, data, tasks
from energyaction.train.synthetic import register_synthetic_tasks, unregister_synthetic_tasks


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    register_synthetic_tasks()
    path = tmp_path_factory.mktemp("demos") / "bi.h5"
    collect.collect("synthetic_bimanual_pick", 3, 0, str(path), progress=False)
    yield path
    unregister_synthetic_tasks()


def _camera_demos(path, t=5, size=32):
    """A demo file with a 'front' camera (synthetic images: no EGL needed)."""
    rng = np.random.default_rng(0)
    with data.DemoWriter(str(path)) as w:
        for k in range(2):
            img = np.zeros((t, size, size, 3), np.uint8)
            for i in range(t):
                img[i, :, : 4 * (i + 1)] = (200, 30 + 40 * k, 90)   # a bar that grows frame by frame
            w.add(data.Episode(obs={"proprio": rng.normal(size=(t, 2, 16)).astype(np.float32),
                                    "object_slots": rng.normal(size=(t, 4, 20)).astype(np.float32),
                                    "front_rgb": img},
                               actions=rng.normal(size=(t, 16)), history=rng.normal(size=(t, 3, 16)),
                               task="push_button", seed=k, instruction="push the red button", success=k == 0))
    return path


def test_demo_files_follow_robomimic_conventions(demos):
    with h5py.File(demos, "r") as f:
        env_args = json.loads(f["data"].attrs["env_args"])     # robomimic: FileUtils.get_env_metadata_from_dataset
        assert env_args == {"env_name": "energyaction/synthetic_bimanual_pick-v0", "type": 2,
                            "env_kwargs": {"obs_mode": "state", "action_mode": "keypose"}}
        assert int(f["data"].attrs["total"]) == sum(f[f"data/{d}"].attrs["num_samples"] for d in f["data"])
        for name in f["data"]:
            g = f[f"data/{name}"]
            t = int(g.attrs["num_samples"])
            assert g["actions"].shape == (t, 16) and g["rewards"].shape == (t,) and g["dones"].shape == (t,)
            np.testing.assert_array_equal(g["dones"][()], np.r_[np.zeros(t - 1), 1])
            np.testing.assert_array_equal(g["rewards"][()], np.r_[np.zeros(t - 1), float(g.attrs["success"])])
            assert {"object_slots", "proprio", "object_mask", "task_id"} <= set(g["obs"].keys())
    import gymnasium as gym
    from energyaction import envs
    envs.register_envs()
    env = gym.make(env_args["env_name"], **env_args["env_kwargs"])   # env_args rebuild the environment
    env.reset(seed=0)
    assert env.unwrapped.action_mode == "keypose"
    assert data.DemoReader(str(demos)).samples()["target"].shape[1] == 16  # the reader is unchanged


def test_export_lerobot_layout(demos, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "ds"
    assert cli.main(["export", "--format", "lerobot", "--demos", str(demos), "--out", str(out)]) == 0
    info = json.loads((out / "meta" / "info.json").read_text())
    reader = data.DemoReader(str(demos))
    assert info["codebase_version"] == "v2.1" and info["total_episodes"] == len(reader) == 3
    assert info["total_frames"] == sum(reader.lengths) and info["total_videos"] == 0 and info["video_path"] is None
    assert info["features"]["action"]["shape"] == [16] and info["features"]["observation.state"]["shape"] == [32]
    episodes = [json.loads(l) for l in (out / "meta" / "episodes.jsonl").read_text().splitlines()]
    assert [e["length"] for e in episodes] == reader.lengths
    tasks_ = [json.loads(l) for l in (out / "meta" / "tasks.jsonl").read_text().splitlines()]
    assert tasks_[0]["task_index"] == 0 and tasks_[0]["task"] == reader.episode(0).instruction
    index = 0
    for e in range(3):
        table = pq.read_table(out / info["data_path"].format(episode_chunk=0, episode_index=e))
        assert set(table.column_names) == set(info["features"])
        ep = reader.episode(e)
        np.testing.assert_allclose(np.stack(table["action"].to_numpy(zero_copy_only=False)), ep.actions, rtol=1e-6)
        assert table["index"].to_pylist() == list(range(index, index + len(ep)))
        assert table["next.done"].to_pylist()[-1] is True
        index += len(ep)
    stats = [json.loads(l) for l in (out / "meta" / "episodes_stats.jsonl").read_text().splitlines()]
    assert len(stats[0]["stats"]["action"]["mean"]) == 16
    assert cli.main(["export", "--format", "lerobot", "--demos", str(demos), "--out", str(out)]) == 2  # exists


def _scheduling():
    """(policy, priority, CPUs) of the calling thread, or None off Linux."""
    if not hasattr(os, "sched_getscheduler"):
        return None
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, frozenset(os.sched_getaffinity(0))


def test_export_lerobot_camera_videos(tmp_path):
    pytest.importorskip("pyarrow")
    av = pytest.importorskip("av")
    from energyaction.export import export_lerobot
    src = _camera_demos(tmp_path / "cams.h5")
    scheduling = _scheduling()
    info = export_lerobot([src], tmp_path / "ds", fps=2)
    # SVT-AV1 run as root makes the encoding thread SCHED_FIFO 99; the export undoes it (a real-time
    # test process once starved a later test's child processes for good)
    assert _scheduling() == scheduling
    key = "observation.images.front"
    assert info["features"][key]["dtype"] == "video" and info["features"][key]["shape"] == [32, 32, 3]
    assert info["total_videos"] == 2
    video = tmp_path / "ds" / info["video_path"].format(episode_chunk=0, video_key=key, episode_index=1)
    with av.open(str(video)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == 5
    # the growing bar: the lit width increases frame by frame (lossy codec: compare coarse widths)
    widths = [int((f[16, :, 0] > 100).sum()) for f in frames]
    assert widths == sorted(widths) and widths[-1] > widths[0] + 8
    assert not list(tmp_path.glob(".tmp-ds-*"))


def test_export_with_lerobot_when_installed(demos, tmp_path):
    pytest.importorskip("lerobot")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from energyaction.export import export_lerobot
    export_lerobot([demos], tmp_path / "ds")
    ds = LeRobotDataset("local/energyaction", root=tmp_path / "ds")
    assert ds.num_episodes == 3 and tuple(ds[0]["action"].shape) == (16,)
