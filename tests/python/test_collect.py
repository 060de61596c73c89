"""energyaction collect on the pure-Python point task: filtering, resume, determinism, CLI."""
import json
import os

import numpy as np
import pytest

from energyaction import collect as collect_mod
from energyaction import tasks
from energyaction.data import DemoReader

from test_tasks_base import PointReachTask


@pytest.fixture(autouse=True)
def point_task():
    tasks.register(PointReachTask)
    yield
    tasks.unregister(PointReachTask.name)


def read_all(path):
    with DemoReader(str(path)) as r:
        return [r.episode(i) for i in range(len(r))], r.attrs


def test_episode_seed_is_deterministic_and_distinct():
    seeds = [collect_mod.episode_seed(0, k) for k in range(100)]
    assert len(set(seeds)) == 100
    assert seeds == [collect_mod.episode_seed(0, k) for k in range(100)]
    assert collect_mod.episode_seed(1, 0) != seeds[0]


def test_collect_keeps_only_successes(tmp_path):
    out = tmp_path / "d.h5"
    res = collect_mod.collect("test_point_reach", 12, 3, str(out), progress=False)
    eps, attrs = read_all(out)
    assert res.episodes == 12 == len(eps)
    assert all(e.success for e in eps)
    failing = [k for k in range(res.attempts) if collect_mod.episode_seed(3, k) % 4 == 0]
    assert res.attempts == 12 + len(failing) and len(failing) > 0
    assert res.success_rate == pytest.approx(12 / res.attempts)
    expected = [collect_mod.episode_seed(3, k) for k in range(res.attempts) if k not in failing]
    assert [e.seed for e in eps] == expected
    assert attrs["collect"]["attempts"] == res.attempts and attrs["task_names"] == tasks.names()
    assert not os.path.exists(str(out) + ".parts")
    e = eps[0]
    assert len(e) == 2 and e.actions.shape == (2, 16) and e.history.shape == (2, 3, 16)
    np.testing.assert_array_equal(e.history[1, -1], e.actions[0])
    assert e.info["reached"].dtype == bool and e.instruction.startswith("reach the")
    assert {x.arm for x in eps} == {"left", "right"}
    # Observations are those before each keypose: the proprio TCP of step 1 is the keypose of step 0.
    np.testing.assert_allclose(e.obs["proprio"][1, 0 if e.arm == "left" else 1, :3],
                               e.actions[0, (0 if e.arm == "left" else 8):][:3], atol=1e-6)


def test_interrupted_collection_resumes_without_duplicates_or_losses(tmp_path, monkeypatch):
    ref = tmp_path / "ref.h5"
    collect_mod.collect("test_point_reach", 10, 5, str(ref), progress=False)
    reference, _ = read_all(ref)

    out = tmp_path / "run.h5"
    real = collect_mod.record_episode
    calls = {"n": 0}

    def interrupted(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(collect_mod, "record_episode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        collect_mod.collect("test_point_reach", 10, 5, str(out), progress=False)
    assert not out.exists()
    with open(str(out) + ".parts/attempts.json") as f:
        assert len(json.load(f)) == 5

    # Second interruption between an episode file and its checkpoint update.
    monkeypatch.setattr(collect_mod, "record_episode", real)
    real_write = collect_mod.atomic_write_text
    writes = {"n": 0}

    def crash_on_checkpoint(path, text):
        if path.endswith("attempts.json"):
            writes["n"] += 1
            if writes["n"] == 3:
                raise KeyboardInterrupt
        return real_write(path, text)

    monkeypatch.setattr(collect_mod, "atomic_write_text", crash_on_checkpoint)
    with pytest.raises(KeyboardInterrupt):
        collect_mod.collect("test_point_reach", 10, 5, str(out), progress=False)
    monkeypatch.setattr(collect_mod, "atomic_write_text", real_write)

    with pytest.raises(ValueError, match="different run"):
        collect_mod.collect("test_point_reach", 11, 5, str(out), progress=False)
    res = collect_mod.collect("test_point_reach", 10, 5, str(out), progress=False)
    assert res.resumed_attempts >= 7
    resumed, _ = read_all(out)
    assert [e.seed for e in resumed] == [e.seed for e in reference]
    for a, b in zip(resumed, reference):
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.obs["object_slots"], b.obs["object_slots"])
    assert not os.path.exists(str(out) + ".parts")


def test_collect_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown task"):
        collect_mod.collect("nope", 1, 0, str(tmp_path / "a.h5"), progress=False)
    with pytest.raises(ValueError, match="cameras: unknown camera"):
        collect_mod.collect("test_point_reach", 1, 0, str(tmp_path / "a.h5"), cameras=["side"], progress=False)
    with pytest.raises(ValueError, match="cameras"):  # the point task has no cameras: every attempt fails
        collect_mod.collect("test_point_reach", 1, 0, str(tmp_path / "b.h5"), cameras=["front"], progress=False,
                            max_attempts=2)
    out = tmp_path / "c.h5"
    collect_mod.collect("test_point_reach", 1, 0, str(out), progress=False)
    with pytest.raises(FileExistsError):
        collect_mod.collect("test_point_reach", 1, 0, str(out), progress=False)
    collect_mod.collect("test_point_reach", 2, 0, str(out), progress=False, overwrite=True)
    assert len(read_all(out)[0]) == 2


def test_too_many_failures_keeps_parts_for_resume(tmp_path):
    out = tmp_path / "f.h5"
    # Seed 0 attempts: find a run prefix with a failure early, then cap attempts at the episode count.
    seed = next(s for s in range(100) if collect_mod.episode_seed(s, 0) % 4 == 0)
    with pytest.raises(RuntimeError, match="succeeded"):
        collect_mod.collect("test_point_reach", 3, seed, str(out), progress=False, max_attempts=3)
    assert os.path.isdir(str(out) + ".parts") and not out.exists()
    res = collect_mod.collect("test_point_reach", 3, seed, str(out), progress=False, max_attempts=10)
    assert res.episodes == 3 and res.resumed_attempts == 3


def test_cli_main(tmp_path, capsys):
    out = tmp_path / "cli.h5"
    assert collect_mod.main(["--task", "test_point_reach", "--episodes", "3", "--seed", "1", "--out", str(out),
                             "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "expert success rate" in text and "episodes/min" in text
    assert len(read_all(out)[0]) == 3


def test_energyaction_cli_collect_subcommand(tmp_path, capsys):
    from energyaction import cli
    out = tmp_path / "cli2.h5"
    args = ["collect", "--task", "test_point_reach", "--episodes", "2", "--seed", "4", "--out", str(out), "--no-progress"]
    assert cli.main(args) == 0
    assert "kept 2 demos" in capsys.readouterr().out
    assert cli.main(args) == 1  # exists, no --overwrite
    assert "exists" in capsys.readouterr().err
    assert cli.main(["collect", "--task", "nope", "--episodes", "1", "--out", str(tmp_path / "x.h5")]) == 2
    assert "unknown task" in capsys.readouterr().err
