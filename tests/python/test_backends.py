"""energyaction.backends: the work graph, its executors (serial, process pool, Ray), the store, the
progress reporting and the experiment's dry run; the same small study on every backend gives the
same episodes and the same model hashes; a killed Ray evaluation task is retried cleanly."""
import hashlib
import json
import os
import shutil
import time
from pathlib import Path

import pytest

from energyaction import backends as B
from energyaction import experiment as E
from energyaction.train.synthetic import register_synthetic_tasks, unregister_synthetic_tasks

SETUP = ["energyaction.train.synthetic:register_synthetic_tasks"]
needs_ray = pytest.mark.skipif(not B.ray_available(), reason="ray is not installed (pip install '.[ray]')")


# ---------------------------------------------------------------------- toy units (module level: picklable)
def _add(a, b, inputs):
    return a + b + sum(inputs.values())


def _pid(inputs):
    return os.getpid()


def _raise(inputs):
    raise ValueError("unit: bad input")


class MemoryStore:
    """A store plug-in for the tests: records in a dict shared by every instance."""
    data = {}

    def __init__(self, root):
        self.root = Path(root)

    def exists(self, key):
        return key in self.data

    def read_bytes(self, key):
        return self.data[key]

    def write_bytes(self, key, data):
        self.data[key] = bytes(data)

    def local_path(self, key):
        return self.root / key


def _chain_graph():
    g = B.Graph()
    g.add(B.Unit("a", "p1", _add, (1, 2), cost_s=1.0))
    g.add(B.Unit("b", "p1", _add, (10, 0), cost_s=5.0))
    g.add(B.Unit("c", "p2", _add, (0, 0), deps=("a", "b"), cost_s=2.0))
    g.add(B.Unit("d", "p2", _add, (100, 0), deps=("a",), cost_s=1.0))
    return g.validate()


def test_graph_validation_and_costs():
    g = _chain_graph()
    assert g.total_cost_s() == 9.0 and g.critical_path_s() == 7.0        # b -> c
    assert g.critical_path_s(skip=["b"]) == 3.0 and g.total_cost_s(skip=["b"]) == 4.0
    assert g.dependents()["a"] == ["c", "d"]
    with pytest.raises(ValueError, match="duplicate"):
        g.add(B.Unit("a", "p1", _add))
    with pytest.raises(ValueError, match="unknown unit 'x'"):
        B.Graph([B.Unit("a", "p", _add, deps=("x",))]).validate()
    with pytest.raises(ValueError, match="before its dependency"):
        B.Graph([B.Unit("a", "p", _add, deps=("b",)), B.Unit("b", "p", _add)]).validate()
    assert B.wall_time_estimate(100.0, 30.0, 4) == (30.0, 55.0)
    assert B.wall_time_estimate(100.0, 10.0, 2) == (50.0, 60.0)


def test_serial_and_process_executors_agree():
    g = _chain_graph()
    seen = []
    serial = B.execute(g, "serial", on_done=lambda k, r: seen.append(k))
    assert serial == {"a": 3, "b": 10, "c": 13, "d": 103} and seen == ["a", "b", "c", "d"]
    pool_seen = []
    g.add(B.Unit("pid", "p3", _pid))
    pool = B.execute(g, "process", workers=2, on_done=lambda k, r: pool_seen.append(k))
    assert pool.pop("pid") != os.getpid() and pool == serial
    assert sorted(pool_seen) == ["a", "b", "c", "d", "pid"] and pool_seen.index("c") > pool_seen.index("b")
    # Known results are inputs, not work: only the rest runs.
    assert B.execute(g, "serial", done={"a": 0, "b": 0, "pid": 0}) == {"a": 0, "b": 0, "c": 0, "d": 100, "pid": 0}
    with pytest.raises(ValueError, match="backend"):
        B.execute(g, "mpi")
    with pytest.raises(ValueError, match="workers"):
        B.execute(g, "process", workers=0)
    with pytest.raises(ValueError, match="done"):
        B.execute(g, "serial", done={"zz": 1})
    with pytest.raises(ValueError, match="bad input"):
        B.execute(B.Graph([B.Unit("x", "p", _raise), B.Unit("y", "p", _pid)]), "process", workers=2)


def test_local_store_is_atomic_and_sweeps_stale_temporaries(tmp_path):
    store = B.LocalStore(tmp_path)
    store.write_bytes("eval/a/b.json", b"{}")
    assert store.exists("eval/a/b.json") and store.read_bytes("eval/a/b.json") == b"{}"
    assert not list(tmp_path.rglob("*.tmp"))
    with pytest.raises(ValueError, match="key"):
        store.local_path("../outside")
    with pytest.raises(OSError, match="missing.json"):
        store.read_bytes("missing.json")
    stale, fresh = tmp_path / "eval" / ".b.json.x1.tmp", tmp_path / "eval" / ".b.json.x2.tmp"
    stale.write_text("half"), fresh.write_text("half")
    os.utime(stale, (time.time() - 7200, time.time() - 7200))
    assert store.sweep_temporaries(3600) == [stale]
    assert fresh.exists() and not stale.exists()


def test_progress_prints_one_summary_per_phase(capsys):
    g = _chain_graph()
    lines = []
    fmt = {"p1": lambda r, t: f"p1 {sorted(r)}", "p2": lambda r, t: f"p2 {len(r)}"}
    prog = B.Progress(g, ["b", "c", "d"], enabled=True, log=lines.append, summaries=fmt, done={"a": 3})
    for k, v in (("b", 10), ("d", 103), ("c", 13)):
        prog.done(k, v)
        if k == "b":
            assert "units 1/3 done, 2 left" in str(prog.bar)
    prog.close()
    assert lines == ["p1 [3, 10]", "p2 2"]
    assert "units 3/3 done, 0 left" in capsys.readouterr().err     # the bar (stderr)
    quiet = []
    prog = B.Progress(g, ["c", "d"], enabled=False, log=quiet.append, summaries=fmt, done={"a": 3, "b": 10})
    assert quiet == ["p1 [3, 10]"]
    prog.done("c", 1), prog.done("d", 2)
    assert quiet == ["p1 [3, 10]", "p2 2"]


# ---------------------------------------------------------------------- the experiment on the graph
def _cfg(tmp_path, out, workers=1, backend="local", cache="cache", **kw):
    base = dict(out=str(tmp_path / out), cache=str(tmp_path / cache), bimanual_tasks=["synthetic_bimanual_pick"],
                unimanual_tasks=["synthetic_pick"], demos=[2, 4], seeds=[0], episodes=3,
                methods=["independent", "full_alg1"], pretrain_demos=6, pretrain_steps=40, finetune_steps=20,
                prior_steps=20, joint_steps=20, coord_steps=20, batch_size=32, hidden=32, depth=1, workers=workers,
                progress=False, setup=SETUP, backend=backend)
    return E.ExperimentConfig(**{**base, **kw})


@pytest.fixture
def synthetic():
    register_synthetic_tasks()
    yield
    unregister_synthetic_tasks()


def test_graph_of_a_study_and_dry_run(tmp_path, synthetic, capsys):
    cfg = _cfg(tmp_path, "out", seeds=[0, 1])
    g = E.build_graph(cfg)
    phases = [u.phase for u in g]
    assert phases == ["collect"] * 2 + ["stage1"] * 2 + ["stage2"] * 4 + ["eval"] * 8
    ev = g.units[E.eval_key(1, 4, "full_alg1", "synthetic_bimanual_pick")]
    assert ev.deps == ("stage2/seed1_n4",) and ev.resources.gpus == 0
    assert g.units["stage2/seed1_n4"].deps == ("stage1/seed1/flow", "collect/synthetic_bimanual_pick")
    assert g.units["stage1/seed0/flow"].resources.gpus == 1.0     # device "auto": a GPU where the cluster has one
    assert E.build_graph(_cfg(tmp_path, "o", device="cpu")).units["stage1/seed0/flow"].resources.gpus == 0
    p = E.plan(cfg, slots=2)
    assert len(p["units"]) == 16 and p["cached"] == 0
    c = E.COST_MODEL
    assert ev.cost_s == pytest.approx(c["unit_overhead_s"] + c["eval_episode_s"] * c["adaptive_factor"] * 3)
    assert p["estimate_s"] == max(p["work_s"] / 2, p["critical_path_s"]) and p["work_s"] == g.total_cost_s()
    # A finished cell is not listed any more (the cache is the source of truth).
    sig = E.eval_signature(cfg, "independent", "synthetic_bimanual_pick")
    B.LocalStore(cfg.out).write_bytes(E.eval_key(0, 2, "independent", "synthetic_bimanual_pick"),
                                      json.dumps({"signature": sig}).encode())
    again = E.plan(cfg, slots=2)
    assert len(again["units"]) == 15 and again["cached"] == 1
    # ... but not for other method options or evaluation seeds: that record is evaluated again.
    for other in (_cfg(tmp_path, "out", seeds=[0, 1], ee_weight=0.0), _cfg(tmp_path, "out", seeds=[0, 1], episodes=5),
                  _cfg(tmp_path, "out", seeds=[0, 1], eval_seed=7), _cfg(tmp_path, "out", seeds=[0, 1], physics="fast")):
        assert E.eval_signature(other, "independent", "synthetic_bimanual_pick") != sig
        assert E.plan(other, slots=2)["cached"] == 0
    # Another physics preset's cells live beside the default ones (the same models, other folder).
    assert E.eval_key(0, 2, "full", "t", "fast") == "eval/seed0_n2/physics-fast/full__t.json"
    assert E.eval_key(0, 2, "full", "t") == E.eval_key(0, 2, "full", "t", "default") == "eval/seed0_n2/full__t.json"
    with pytest.raises(ValueError, match="physics"):
        _cfg(tmp_path, "x", physics="quick")
    assert E.main(["--tasks", "synthetic_bimanual_pick", "--unimanual-tasks", "synthetic_pick", "--demos", "2,4",
                   "--seeds", "2", "--episodes", "3", "--methods", "independent,full_alg1", "--out", cfg.out,
                   "--cache", cfg.cache, "--dry-run", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "eval/seed1_n4/full_alg1__synthetic_bimanual_pick.json" in out
    assert "15 of 16 units to run (1 cached)" in out and "on P = 2 slots" in out
    assert not (tmp_path / "out" / "stage1").exists()     # a dry run runs nothing
    # A store plug-in decides what counts as done.
    pcfg = _cfg(tmp_path, "out", seeds=[0, 1], store="test_backends:MemoryStore")
    MemoryStore.data = {E.eval_key(s, n, m, "synthetic_bimanual_pick"): json.dumps(
        {"episodes": 3, "signature": E.eval_signature(pcfg, m, "synthetic_bimanual_pick")}).encode()
        for s in (0, 1) for n in (2, 4) for m in ("independent", "full_alg1")}
    plugged = E.plan(pcfg)
    assert {u["phase"] for u in plugged["units"]} == {"collect", "stage1", "stage2"} and plugged["cached"] == 8
    with pytest.raises(ValueError, match="store"):
        _cfg(tmp_path, "x", store="test_backends:nothing")
    with pytest.raises(ValueError, match="without exists"):
        _cfg(tmp_path, "x", store="pathlib:PurePosixPath")
    with pytest.raises(ValueError, match="backend"):
        _cfg(tmp_path, "x", backend="slurm")
    with pytest.raises(ValueError, match="ray_address"):
        _cfg(tmp_path, "x", ray_address="127.0.0.1:6379")


def model_hashes(out) -> dict:
    """sha256 of every stage-1/2 model's parameters and normalisation (relative path → hex)."""
    import torch
    hashes = {}
    for p in sorted(Path(out).glob("stage[12]/**/*.pt")):
        ck = torch.load(p, map_location="cpu", weights_only=True)
        h = hashlib.sha256()
        for name in sorted(ck["model"]):
            h.update(name.encode())
            h.update(ck["model"][name].contiguous().numpy().tobytes())
        h.update(json.dumps(ck.get("normalization") and {k: str(v) for k, v in ck["normalization"].items()},
                            sort_keys=True).encode())
        hashes[str(p.relative_to(out))] = h.hexdigest()
    return hashes


def _episodes(summary):
    return sorted((r["method"], r["demos"], r["seed"], r["episode_success"], r["steps"]) for r in summary["records"])


@pytest.fixture(scope="module")
def serial_study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("serial")
    register_synthetic_tasks()
    try:
        cfg = _cfg(tmp, "out")
        yield cfg, E.run_experiment(cfg, log=lambda s: None)
    finally:
        unregister_synthetic_tasks()


@pytest.mark.slow
@needs_ray
def test_ray_backend_equals_serial_and_process_pool(serial_study, tmp_path):
    """The same study with --workers 1, the process pool and Ray (a local loopback cluster of 2
    CPUs): the same per-episode success, the same steps and the same model hashes; a second driver
    on the same storage finds nothing to do."""
    cfg1, serial = serial_study
    logs = []
    try:
        pool = E.run_experiment(_cfg(tmp_path, "pool", workers=2, cache="c_pool"), log=lambda s: None)
        cfg_ray = _cfg(tmp_path, "ray", workers=2, backend="ray", cache="c_ray")
        ray_run = E.run_experiment(cfg_ray, log=logs.append)
        again = E.run_experiment(cfg_ray, log=lambda s: None)
    finally:
        unregister_synthetic_tasks()
    assert pool["meta"]["backend"] == "process" and ray_run["meta"]["backend"] == "ray"
    assert _episodes(serial) == _episodes(pool) == _episodes(ray_run) and len(serial["records"]) == 4
    h1 = model_hashes(cfg1.out)
    assert len(h1) >= 8 and h1 == model_hashes(tmp_path / "pool") == model_hashes(tmp_path / "ray")
    assert [line.split()[0] for line in logs] == ["[collect]", "[stage", "[stage", "[eval]"]
    assert E.plan(cfg_ray)["units"] == [] and _episodes(again) == _episodes(ray_run)
    assert again["meta"]["timings_s"]["total"] < 20
    assert not list((tmp_path / "ray").rglob("*.tmp"))


@pytest.mark.slow
@needs_ray
def test_killed_ray_evaluation_task_is_retried_without_partial_files(serial_study, tmp_path, monkeypatch):
    """One evaluation task's worker exits abruptly half-way through its cell (os._exit); Ray
    retries it; every cell is there once, equal to the serial run, and no partial file is left."""
    cfg1, serial = serial_study
    out = tmp_path / "out"
    for part in ("stage1", "stage2"):      # reuse the trained models: only the evaluation runs
        shutil.copytree(Path(cfg1.out) / part, out / part)
    victim = E.eval_key(0, 4, "full_alg1", "synthetic_bimanual_pick")
    marker = tmp_path / "killed-once"
    monkeypatch.setenv(E.FAULT_ENV, f"{victim}@{marker}")
    cfg = _cfg(tmp_path, "out", workers=2, backend="ray", cache=Path(cfg1.cache).name)
    shutil.copytree(cfg1.cache, cfg.cache, dirs_exist_ok=True)
    try:
        summary = E.run_experiment(cfg, log=lambda s: None)
    finally:
        unregister_synthetic_tasks()
    assert marker.exists(), "the fault hook did not fire"
    assert _episodes(summary) == _episodes(serial)
    files = sorted((out / "eval").rglob("*"))
    records = [f for f in files if f.is_file()]
    assert len(records) == 4 and all(not f.name.startswith(".") for f in records)
    assert all(json.loads(f.read_text())["episodes"] == 3 for f in records)
    assert not list(out.rglob("*.tmp"))
