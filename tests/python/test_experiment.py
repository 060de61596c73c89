"""Tiny end-to-end study on the kinematic stand-in tasks: collect → pre-train → transfer →
evaluate every method → report; cached rerun; the expert-trained unimanual policy succeeds."""
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

from energyaction.experiment import ALL_METHODS, ExperimentConfig, check_method, method_kinds, run_experiment, \
    stage1_path
from energyaction.train.synthetic import register_synthetic_tasks, unregister_synthetic_tasks

METHODS = list(ALL_METHODS) + ["full[ddim+flow]"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    register_synthetic_tasks()
    root = tmp_path_factory.mktemp("study")
    cfg = ExperimentConfig(out=str(root / "out"), cache=str(root / "cache"), bimanual_tasks=["synthetic_bimanual_pick"],
                           unimanual_tasks=["synthetic_pick"], demos=[10], seeds=[0], episodes=6, methods=METHODS,
                           pretrain_demos=30, pretrain_steps=1500, finetune_steps=300, prior_steps=300,
                           joint_steps=400, coord_steps=150, batch_size=128, hidden=96, depth=2, progress=False)
    summary = run_experiment(cfg, log=lambda s: None)
    yield cfg, summary
    unregister_synthetic_tasks()


@pytest.mark.slow
def test_outputs_are_well_formed(study):
    cfg, summary = study
    out = cfg.out
    data = json.loads(open(f"{out}/results.json").read())
    assert {r["method"] for r in data["rows"]} == set(METHODS)
    for r in data["rows"]:
        assert 0 <= r["success_mean"] <= 100 and r["episodes"] == 6
        assert r["ms_per_action"] > 0 and sum(r["steps_histogram"].values()) > 0
    rows = {r["method"]: r for r in data["rows"]}
    assert set(rows["full"]["steps_histogram"]) == {"50"}  # JSON keys; eval.methods.FLOW_STEPS
    assert set(rows["full[ddim+flow]"]["steps_histogram"]) == {"50"}  # mixed kinds: DDIM's 50 steps
    for alg in ("full_alg1", "full_alg2"):
        assert all(1 <= int(k) <= 50 for k in rows[alg]["steps_histogram"])
    for name in ("table.md", "table.csv", "success_vs_demos.png", "denoising_steps.png"):
        assert (cfg.out and open(f"{out}/{name}", "rb").read(4))
    md = open(f"{out}/table.md").read()
    assert "EnergyAction + Alg. 1 (adaptive)" in md and "synthetic_bimanual_pick (10)" in md
    cal = summary["meta"]["stage2"][0]["calibration"]
    assert cal["tau_low"] <= cal["tau_high"]
    assert cal["weights"]["learned_top1"] >= cal["weights"]["uniform_top1"]


@pytest.mark.slow
def test_cached_rerun_reuses_everything(study):
    cfg, summary = study
    again = run_experiment(cfg, log=lambda s: None)
    assert again["meta"]["timings_s"]["total"] < 30
    assert [r["successes"] for r in again["records"]] == [r["successes"] for r in summary["records"]]
    assert all(c["cached"] for c in again["meta"]["collect"])


@pytest.mark.slow
def test_expert_trained_unimanual_policy_reaches_stated_success(study):
    """Stage-1 policy (trained on the expert's demos of the easiest task) in closed loop:
    stated success rate >= 80% over 20 fresh episodes."""
    from energyaction.envs import make_env
    from energyaction.eval.methods import UnimanualActor
    from energyaction.eval.rollout import evaluate_actor
    from energyaction.policies.trained import load_policy
    cfg, _ = study
    actor = UnimanualActor(load_policy(stage1_path(cfg, 0, "flow")))
    eps = evaluate_actor(lambda: make_env("synthetic_pick"), actor, range(5000, 5020))
    rate = np.mean([e.success for e in eps])
    assert rate >= 0.8, rate


def test_method_names():
    assert method_kinds("full[ddpm+flow]", "flow") == ("ddpm", "flow")
    assert method_kinds("full", "ddim") == ("ddim", "ddim")
    with pytest.raises(ValueError, match="unknown method"):
        check_method("full[vae+flow]")
    with pytest.raises(ValueError, match="bimanual_tasks"):
        ExperimentConfig(bimanual_tasks=[])
    with pytest.raises(ValueError, match="demos"):
        ExperimentConfig(bimanual_tasks=["x"], demos=[0])


@pytest.mark.slow
def test_energy_landscape_of_a_real_decision(study, tmp_path):
    from energyaction.eval.landscape import decision_landscape
    from energyaction.experiment import stage2_dir
    cfg, _ = study
    path = decision_landscape(stage2_dir(cfg, 0, 10), "synthetic_bimanual_pick", cfg.eval_seeds(
        "synthetic_bimanual_pick")[0], tmp_path / "land.png", resolution=21)
    data = path.read_bytes()
    assert data[:4] == b"\x89PNG" and len(data) > 20_000


@pytest.mark.slow
def test_cli_eval_command(study, tmp_path, capsys):
    from energyaction import cli
    from energyaction.experiment import stage2_dir
    cfg, _ = study
    assert cli.main(["eval", "--models", str(stage2_dir(cfg, 0, 10)), "--tasks", "synthetic_bimanual_pick",
                     "--methods", "independent,full_alg2", "--episodes", "2", "--out", str(tmp_path / "ev"),
                     "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "Independent unimanual" in out and (tmp_path / "ev" / "table.md").exists()
    assert cli.main(["eval", "--models", str(tmp_path / "missing"), "--tasks", "synthetic_bimanual_pick"]) == 2
    # Safety-distance ablation flags reach the report's metadata.
    assert cli.main(["eval", "--models", str(stage2_dir(cfg, 0, 10)), "--tasks", "synthetic_bimanual_pick",
                     "--methods", "full", "--episodes", "1", "--d-ee", "0.001", "--d-joint", "0.001",
                     "--out", str(tmp_path / "ab"), "--no-progress"]) == 0
    meta = json.loads((tmp_path / "ab" / "results.json").read_text())["meta"]
    assert meta["coordination"] == {"d_ee": 0.001, "d_joint": 0.001} and meta["physics"] == "default"
    # --physics reaches the environments (the synthetic tasks have no Bullet scene, so no presets)
    assert cli.main(["eval", "--models", str(stage2_dir(cfg, 0, 10)), "--tasks", "synthetic_bimanual_pick",
                     "--methods", "independent", "--episodes", "1", "--physics", "fast", "--no-progress"]) == 2
    assert "physics: task 'synthetic_bimanual_pick' has no Bullet scene" in capsys.readouterr().err


def test_a_registered_method_is_evaluated_end_to_end(study):
    """A MethodSpec registered by a user reaches the actor builder, the evaluation and the table."""
    from energyaction import methods
    from energyaction.eval import evaluate
    from energyaction.eval.methods import MethodOptions, build_actor
    from energyaction.experiment import stage2_dir
    from energyaction.modelset import ModelSet
    cfg, _ = study
    methods.register(methods.MethodSpec("ecompose_ee", "E-Compose + ee only", "guided", terms=("ee",)))
    try:
        folder = stage2_dir(cfg, 0, 10)
        models = ModelSet.load(folder)
        opts = MethodOptions()
        actor = build_actor("ecompose_ee", models, opts)
        assert actor.field is models.guided(("ee",), opts.learned_weights, opts.gamma_max, opts.ee_weight,
                                            opts.prior_until)
        assert actor.field is not models.guided(learned=opts.learned_weights, gamma_max=opts.gamma_max,
                                                ee_weight=opts.ee_weight, prior_until=opts.prior_until)
        summary = evaluate(folder, methods=["ecompose_ee", "full"], tasks=["synthetic_bimanual_pick"], episodes=2)
        assert "E-Compose + ee only" in summary["markdown"]
        assert [r["method"] for r in summary["records"]] == ["ecompose_ee", "full"]
    finally:
        methods.unregister("ecompose_ee")


@pytest.mark.slow
def test_process_parallel_run_equals_serial_run(tmp_path):
    """workers=2 (spawned processes, setup hook registers the stand-in tasks) gives the same
    records as the serial run: every random source is seeded."""
    setup = ["energyaction.train.synthetic:register_synthetic_tasks"]

    def cfg(out, workers):
        return ExperimentConfig(out=str(tmp_path / out), cache=str(tmp_path / "cache"),
                                bimanual_tasks=["synthetic_bimanual_pick"], unimanual_tasks=["synthetic_pick"],
                                demos=[2, 4], seeds=[0], episodes=3, methods=["independent", "full_alg1"],
                                pretrain_demos=6, pretrain_steps=40, finetune_steps=20, prior_steps=20, joint_steps=20,
                                coord_steps=20, batch_size=32, hidden=32, depth=1, workers=workers, progress=False,
                                setup=setup)
    try:
        serial = run_experiment(cfg("serial", 1), log=lambda s: None)
        parallel = run_experiment(cfg("parallel", 2), log=lambda s: None)
    finally:
        unregister_synthetic_tasks()  # the setup hook also registered them in this process
    key = lambda r: (r["method"], r["demos"])  # noqa: E731
    for a, b in zip(sorted(serial["records"], key=key), sorted(parallel["records"], key=key)):
        assert (a["episode_success"], a["steps"]) == (b["episode_success"], b["steps"])
    assert len(serial["records"]) == 4


def test_worker_processes_compose_without_helper_thread(monkeypatch, tmp_path):
    """Experiment workers own one core each: their ModelSet builds composed fields with parallel=False."""
    import numpy as np
    from energyaction import denoise
    from energyaction import modelset as models_module

    class Exported:
        def __init__(self, seed):
            self.seed = seed

        def export(self):
            return denoise.GaussianField(np.full(10, 0.1 * self.seed), np.eye(10))

    monkeypatch.setattr(models_module, "COMPOSE_PARALLEL", None)
    make = lambda: models_module.ModelSet(tmp_path, Exported(1), Exported(2), None, None, None, {})
    assert make().composed(with_prior=False).parallel == denoise_default_parallel()
    import torch
    threads = torch.get_num_threads()
    try:
        models_module.init_single_core_worker([])
    finally:
        torch.set_num_threads(threads)
    assert models_module.COMPOSE_PARALLEL is False
    assert make().composed(with_prior=False).parallel is False


def denoise_default_parallel():
    from energyaction.compose import ComposedField
    return bool(ComposedField.default_parallel())


def test_model_set_coordination_overrides(tmp_path):
    """Safety-distance ablations: overrides reach every coordination energy; bad ones fail at load."""
    import pytest as _pytest
    from energyaction import modelset as models_module

    ms = models_module.ModelSet(tmp_path, None, None, None, None, None, {}, {"d_ee": 0.001, "d_joint": 0.001})
    params = ms.coordination().params
    assert params.d_ee == 0.001 and params.d_joint == 0.001
    assert models_module.ModelSet(tmp_path, None, None, None, None, None, {}).coordination().params.d_ee == 0.15
    with _pytest.raises(ValueError, match="coordination"):
        models_module.ModelSet.load(tmp_path, coordination={"d_eee": 0.1})
    with _pytest.raises(ValueError, match="d_ee"):
        models_module.ModelSet.load(tmp_path, coordination={"d_ee": float("nan")})


def test_sandbox_coordination_and_hand_clearance_guidance_defaults(tmp_path):
    """Training and evaluation energies use the hand-capsule E_ee; the evaluated guided methods give it
    a fixed guidance weight (MethodOptions.ee_weight), 0 restoring the paper's learned-only guidance."""
    import pytest as _pytest
    from energyaction import modelset as models_module
    from energyaction.eval.methods import EE_WEIGHT, MethodOptions

    ms = models_module.ModelSet(tmp_path, None, None, None, None, None, {})
    assert ms.coordination().params.ee_mode == "hand_capsules"
    assert models_module.coordination_params(ee_mode="tcp_distance").ee_mode == "tcp_distance"
    assert EE_WEIGHT > 0 and MethodOptions().ee_weight == EE_WEIGHT
    fixed = models_module.gamma_schedule(0.03, EE_WEIGHT).fixed_weights
    assert list(fixed) == [0, 0, 0, 0, EE_WEIGHT, 0]
    assert list(models_module.gamma_schedule(0.03, 0.0).fixed_weights) == [0.0] * 6
    from energyaction.energy import TEMPORAL_TERMS
    calls = []
    ms._get = lambda key, build: calls.append(key)          # record the cache keys, build nothing
    ms.guided(TEMPORAL_TERMS, True, 0.03, EE_WEIGHT)
    ms.guided(gamma_max=0.03, ee_weight=EE_WEIGHT)
    assert calls[0][4] is None and calls[1][4] == EE_WEIGHT   # no ee term, no ee weight
    cfg = ExperimentConfig(bimanual_tasks=["coordinated_push_box"], ee_weight=0.0)
    assert cfg.method_options().ee_weight == 0.0
    assert ExperimentConfig(bimanual_tasks=["coordinated_push_box"]).method_options().ee_weight == EE_WEIGHT
    with _pytest.raises(ValueError, match="^ee_weight"):
        MethodOptions(ee_weight=-1.0)


def test_energy_aware_floor_and_threshold_quantile_options(tmp_path):
    """Algorithms 1-2 take k_min and a tau_low quantile from the stored calibration quantiles."""
    from energyaction import modelset as models_module
    from energyaction.eval.methods import ALG_K_MIN, MethodOptions
    assert MethodOptions().k_min is None and MethodOptions().effective_k_min == ALG_K_MIN == 30
    assert MethodOptions(k_max=10).effective_k_min == 10          # the default floor is capped at k_max
    assert MethodOptions(k_max=10, k_min=1).effective_k_min == 1
    assert ExperimentConfig(bimanual_tasks=["coordinated_push_box"], k_min=7).method_options().effective_k_min == 7
    with pytest.raises(ValueError, match="^k_min"):
        MethodOptions(k_min=0)
    with pytest.raises(ValueError, match="^k_min"):
        MethodOptions(k_max=10, k_min=11)
    with pytest.raises(ValueError, match="^tau_low_quantile"):
        MethodOptions(tau_low_quantile=1.5)
    cal = {"tau_low": 2.0, "tau_high": 9.0, "energy_quantiles": {"0.1": 0.5, "0.5": 2.0, "0.9": 9.0}}
    ms = models_module.ModelSet(tmp_path, None, None, None, None, None, cal)
    assert ms.thresholds() == (2.0, 9.0)
    assert ms.thresholds(0.1) == (0.5, 9.0)
    assert ms.thresholds(0.1, 0.5) == (0.5, 2.0)
    with pytest.raises(ValueError, match="^tau_low_quantile: 0.3 is not among"):
        ms.thresholds(0.3)
    assert 0.05 in models_module.CALIBRATION_QUANTILES and 0.99 in models_module.CALIBRATION_QUANTILES


@pytest.mark.slow
def test_no_pretraining_trains_the_arms_from_scratch(tmp_path):
    """unimanual_tasks=[] (paper Fig. 4 at 0 tasks): stage 1 is a fresh initialisation, stage 2
    fits the condition statistics on the bimanual rows and trains both arms."""
    from energyaction import tasks
    from energyaction.checkpoint import load_checkpoint
    from energyaction.policies.trained import load_policy
    registered_before = "synthetic_bimanual_pick" in tasks.names()   # the module's study fixture
    register_synthetic_tasks()
    try:
        cfg = ExperimentConfig(out=str(tmp_path / "out"), cache=str(tmp_path / "cache"),
                               bimanual_tasks=["synthetic_bimanual_pick"], unimanual_tasks=[], demos=[5], seeds=[0],
                               episodes=2, methods=["independent"], finetune_steps=50, batch_size=32, hidden=32,
                               depth=2, progress=False)
        summary = run_experiment(cfg, log=lambda s: None)
        ck = load_checkpoint(stage1_path(cfg, 0, "flow"))
        assert ck["step"] == 0 and ck["config"]["role"] == "untrained"
        left = load_policy(tmp_path / "out" / "stage2" / "seed0_n5" / "left_flow.pt")
        assert left.encoder is not None and np.any(left.encoder.std != 1.0)
        assert len(summary["records"]) == 1
    finally:
        if not registered_before:
            unregister_synthetic_tasks()


@pytest.mark.slow
def test_accuracy_and_sweep_tools(study, tmp_path):
    """eval.accuracy (held-out sampler error) and eval.sweep (closed loop on tuning seeds) on the
    study's models: more steps integrate better, midpoint counts 2 evaluations per step, sweeps
    are deterministic and the CLIs write their tables."""
    from energyaction.eval import accuracy, sweep
    from energyaction.modelset import ModelSet
    from energyaction.experiment import find_demos, stage2_dir
    cfg, _ = study
    register_synthetic_tasks()   # idempotent: an earlier test's setup hook may have unregistered them
    models_dir = stage2_dir(cfg, 0, 10)
    demo = str(find_demos(cfg.cache, "synthetic_bimanual_pick", cfg.collect_seed, 10))
    held = accuracy.held_out_samples([demo], 5)
    rows = accuracy.sampler_accuracy(ModelSet.load(models_dir), held, methods=("independent", "ecompose"),
                                     grid=(("flow", 2), ("flow", 20), ("midpoint", 10)), noise_seeds=(0,))
    by = {(r["method"], r["sampler"], r["steps"]): r for r in rows}
    assert by[("ecompose", "flow", 20)]["int_err_cm"] < by[("ecompose", "flow", 2)]["int_err_cm"]
    assert by[("independent", "midpoint", 10)]["evaluations"] == 20
    assert all(r["pos_err_cm"] >= 0 and r["rows"] == len(held["target"]) for r in rows)
    with pytest.raises(ValueError, match="skip"):
        accuracy.held_out_samples([demo], 100)
    args = (str(models_dir), "full", "gamma_max", [0.0, 0.03], ["synthetic_bimanual_pick"], 2, 7_000_001)
    first, again = sweep.sweep(*args), sweep.sweep(*args)
    assert [r["value"] for r in first] == [0.0, 0.03] and all(r["episodes"] == 2 for r in first)
    assert first == again
    with pytest.raises(ValueError, match="option"):
        sweep.sweep(str(models_dir), "full", "nonsense", [1.0], ["synthetic_bimanual_pick"], 1, 1)
    hand = sweep.sweep(str(models_dir), "full", "ee_weight", [0.0, 1000.0], ["synthetic_bimanual_pick"], 1, 7_000_001,
                       fixed={"ee_mode": "hand_capsules", "d_hand": 0.03})
    assert [r["value"] for r in hand] == [0.0, 1000.0]
    out = tmp_path / "acc.json"
    assert accuracy.main(["--models", str(models_dir), "--demos", demo, "--skip", "5", "--methods", "joint",
                          "--out", str(out)]) == 0
    assert json.loads(out.read_text())[0]["method"] == "joint" and out.with_suffix(".md").exists()
    assert accuracy.main(["--models", str(tmp_path / "missing"), "--demos", demo, "--skip", "5"]) == 2


def test_stage2_done_requires_what_the_methods_need(tmp_path):
    """A stage-2 folder trained for other methods lacks the joint policy, the coordination weights or
    the Algorithm 1-2 thresholds; a later run that needs them must not take it as done (a guided
    method used to run silently with uniform weights there, and full_alg1 failed)."""
    import json as _json
    from dataclasses import replace as _replace
    from energyaction import experiment as E
    plain = ExperimentConfig(out=str(tmp_path / "out"), bimanual_tasks=["coordinated_push_box"], methods=["independent"])
    folder = E.stage2_dir(plain, 0, 5)
    assert not E.stage2_done(plain, 0, 5)
    folder.mkdir(parents=True)
    (folder / "stage2.json").write_text("{}")
    assert E.stage2_done(plain, 0, 5)
    with_joint = _replace(plain, methods=["independent", "joint"])
    assert not E.stage2_done(with_joint, 0, 5)
    (folder / "joint.pt").write_bytes(b"x")
    assert E.stage2_done(with_joint, 0, 5)
    guided = _replace(plain, methods=["independent", "full"])
    assert not E.stage2_done(guided, 0, 5)
    (folder / "coord_weights.pt").write_bytes(b"x")
    assert not E.stage2_done(guided, 0, 5)          # weights file without its metrics
    (folder / "calibration.json").write_text(_json.dumps({"weights": {}}))
    assert E.stage2_done(guided, 0, 5)
    adaptive = _replace(plain, methods=["independent", "full_alg1"])
    assert not E.stage2_done(adaptive, 0, 5)
    (folder / "calibration.json").write_text(_json.dumps({"weights": {}, "tau_low": 1.0, "tau_high": 2.0}))
    assert E.stage2_done(adaptive, 0, 5)


def test_cached_models_trained_with_other_settings_are_refused(tmp_path):
    """A stage-2 folder (or a stage-1 checkpoint) trained with other steps or network size is never
    silently reused: the run stops with a ValueError naming the folder and each differing setting."""
    import json as _json
    from dataclasses import asdict, replace as _replace
    from energyaction import experiment as E
    from energyaction.train.transfer import _jsonable
    cfg = ExperimentConfig(out=str(tmp_path / "out"), bimanual_tasks=["coordinated_push_box"], methods=["independent"],
                           finetune_steps=600, hidden=64, depth=2)
    folder = E.stage2_dir(cfg, 0, 5)
    folder.mkdir(parents=True)
    (folder / "stage2.json").write_text(_json.dumps({"config": _jsonable(asdict(cfg.stage2(0)))}))
    assert E.stage2_done(cfg, 0, 5)
    assert E.stage2_done(_replace(cfg, device="cpu", progress=False), 0, 5)     # not training settings
    with pytest.raises(ValueError, match=r"out: .*seed0_n5 was trained with other settings \(finetune_steps: "
                                         r"trained with 600, this run asks 1800"):
        E.stage2_done(_replace(cfg, finetune_steps=1800), 0, 5)
    with pytest.raises(ValueError, match=r"policy_fields"):
        E.stage2_done(_replace(cfg, hidden=128), 0, 5)
    # Stage 1: an untrained (0-step) stage-1 checkpoint of width 64 is not reused at width 128.
    from energyaction import tasks
    from energyaction.policies.features import ObservationLayout
    from energyaction.tasks.base import NUM_SLOTS, PROPRIO_DIM, SLOT_FEATURES
    from energyaction.train.stages import untrained_unimanual
    layout = ObservationLayout(NUM_SLOTS, SLOT_FEATURES, PROPRIO_DIM, len(tasks.names()))
    path = E.stage1_path(cfg, 0, "flow")
    untrained_unimanual(layout, "flow", {**cfg.policy_fields(), "init_seed": 0}, path)
    E.check_stage1_settings(cfg, path)
    with pytest.raises(ValueError, match=r"out: .*unimanual_flow.pt was trained with other settings \(hidden: "
                                         r"trained with 64, this run asks 128"):
        E.check_stage1_settings(_replace(cfg, hidden=128), path)
    with pytest.raises(ValueError, match="hidden"):
        E.run_stage1(_replace(cfg, hidden=128, unimanual_tasks=[]), 0, "flow", [])


def test_stage1_uses_the_asked_number_of_demos_from_a_larger_cache(tmp_path):
    """--pretrain-demos P with a cached file of more demonstrations trains stage 1 on the first P
    per task (it used to take the whole file), records P, and refuses a checkpoint of another P."""
    from dataclasses import replace as _replace
    from energyaction import experiment as E
    from energyaction.checkpoint import load_checkpoint
    from energyaction.train.data import first_demos_per_task, load_samples
    from energyaction import tasks
    registered_before = "synthetic_bimanual_pick" in tasks.names()   # the module's study fixture
    register_synthetic_tasks()
    try:
        cfg = ExperimentConfig(out=str(tmp_path / "out"), cache=str(tmp_path / "cache"),
                               bimanual_tasks=["synthetic_bimanual_pick"], unimanual_tasks=["synthetic_pick"],
                               methods=["independent"], pretrain_demos=3, pretrain_steps=5, batch_size=16, hidden=16,
                               depth=1, progress=False)
        demo = E.collect_task("synthetic_pick", 6, cfg.cache, 0, False)["path"]
        assert E.find_demos(cfg.cache, "synthetic_pick", 0, 3) is not None     # the 6-demo file serves P = 3
        E.run_stage1(cfg, 0, "flow", [demo])
        extra = load_checkpoint(E.stage1_path(cfg, 0, "flow"))["extra"]
        samples = load_samples([demo])
        assert extra["pretrain_demos"] == 3
        assert extra["rows"] == len(first_demos_per_task(samples, 3)["target"]) < len(samples["target"])
        with pytest.raises(ValueError, match=r"pretrain_demos: trained with 3, this run asks 6"):
            E.run_stage1(_replace(cfg, pretrain_demos=6), 0, "flow", [demo])
    finally:
        if not registered_before:
            unregister_synthetic_tasks()


@pytest.mark.slow
def test_eval_cells_reuse_the_loaded_models(study, tmp_path, monkeypatch):
    """A worker loads a (seed, N) folder's models once for all of its cells; a changed file loads
    them again; the records are the same as with models loaded for the cell alone."""
    import energyaction.experiment as E
    from energyaction.modelset import ModelSet
    cfg, _ = study
    cfg = dataclasses.replace(cfg, out=str(tmp_path / "out"))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "stage2").symlink_to(Path(study[0].out) / "stage2")
    loads = []
    real_load = ModelSet.load.__func__
    monkeypatch.setattr(ModelSet, "load", classmethod(lambda cls, *a, **k: loads.append(a[0]) or real_load(cls, *a, **k)))
    E._LOADED_MODELS.clear()
    task = "synthetic_bimanual_pick"
    first = E.run_eval_cell(cfg, 0, 10, "full", task)
    second = E.run_eval_cell(cfg, 0, 10, "independent", task)  # same folder and kinds: no second load
    assert len(loads) == 1
    for method, rec in (("full", first), ("independent", second)):
        Path(E.eval_path(cfg, 0, 10, method, task)).unlink()
        E._LOADED_MODELS.clear()
        again = E.run_eval_cell(cfg, 0, 10, method, task)
        assert again["episode_success"] == rec["episode_success"] and again["steps"] == rec["steps"]
    assert len(loads) == 3
    calib = E.stage2_dir(cfg, 0, 10) / "calibration.json"
    os.utime(calib, ns=(calib.stat().st_atime_ns, calib.stat().st_mtime_ns + 1))
    Path(E.eval_path(cfg, 0, 10, "full", task)).unlink()
    E.run_eval_cell(cfg, 0, 10, "full", task)
    assert len(loads) == 4
