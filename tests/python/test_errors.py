"""The error contract (README "Errors", issue 11 items 4-7): ValueError naming the argument, a
FileFormatError naming the file, OSError naming the path; every CLI command turns them into one
``error:`` line and a non-zero exit, never a traceback. Also: documented caps, checkpoint and
stage-2 folder content hashes, the gc-free DualPandaScene, cached stages in results.json."""
import gc
import json
import os
import subprocess
import sys
import warnings
import weakref

import numpy as np
import pytest
import torch

import energyaction
from energyaction import denoise, energy, kinematics, nn, sim
from energyaction import checkpoint as ck

FileFormatError = energyaction.FileFormatError


def run_cli(*args, cwd=None, timeout=300):
    env = dict(os.environ)
    env.pop("ENERGYACTION_TRACEBACK", None)
    return subprocess.run([sys.executable, "-m", "energyaction.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, env=env)


def assert_one_error_line(r, command, *fragments):
    assert r.returncode not in (0, -11, 139), (r.returncode, r.stderr[-3000:])
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("warning")]
    errors = [ln for ln in lines if ln.startswith(f"energyaction {command}: error:")]
    assert len(errors) == 1, r.stderr[-3000:]
    for f in fragments:
        assert f in errors[0], (f, errors[0])


# ----------------------------------------------------------------------------- CLI
def test_cli_bad_files_are_one_error_line(tmp_path):
    bad = tmp_path / "junk.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 200)
    r = run_cli("train", "--stage", "1", "--demos", bad, "--out", tmp_path / "s1.pt", "--steps", 1, "--no-progress")
    assert_one_error_line(r, "train", "junk.h5")
    assert r.returncode == 2
    r = run_cli("eval", "--models", tmp_path / "nope", "--tasks", "coordinated_push_box", "--episodes", 1)
    assert_one_error_line(r, "eval", "nope")


def test_cli_unwritable_output_folder_is_one_error_line(tmp_path):
    blocker = tmp_path / "afile"      # a file where a folder is needed (root ignores permission bits)
    blocker.write_text("x")
    r = run_cli("collect", "--task", "reach_target", "--episodes", 1, "--out", blocker / "d.h5", "--no-progress")
    assert_one_error_line(r, "collect", str(blocker))


def test_cli_truncated_attempts_json_names_the_file(tmp_path):
    out = tmp_path / "d.h5"
    parts = tmp_path / "d.h5.parts"
    r = run_cli("collect", "--task", "reach_target", "--episodes", 1, "--out", out, "--no-progress",
                "--max-attempts", 1)
    assert r.returncode == 0 or "only" in r.stderr, r.stderr[-2000:]
    if out.exists():  # the run finished: make a parts folder to resume from by hand
        parts.mkdir()
        from energyaction.collect import _run_config
        (parts / "run.json").write_text(json.dumps(_run_config("reach_target", 1, 0, [], 128, None, None, None)))
    (parts / "attempts.json").write_text('{"0": {"seed": 1, "succ')
    r = run_cli("collect", "--task", "reach_target", "--episodes", 1, "--out", out, "--no-progress", "--overwrite")
    assert_one_error_line(r, "collect", "attempts.json")


def test_cli_unexpected_errors_have_no_traceback(tmp_path, monkeypatch):
    from energyaction import cli
    def boom(args):
        raise RuntimeError("something\nbroke")
    parser = cli.build_parser()
    args = parser.parse_args(["demo-analytic", "--out", str(tmp_path)])
    args.func = boom
    monkeypatch.setattr(cli, "build_parser", lambda argv=None: type("P", (), {"parse_args": lambda self, a: args})())
    assert cli.main([]) == 1


# ----------------------------------------------------------------------------- stray types and caps
def _field():
    spec = nn.make_denoiser_spec(4, cond_dim=0, hidden=8, depth=1)
    return denoise.FlowPolicy(nn.Network(spec, nn.init_weights(spec, seed=0)))


def test_step_and_batch_caps_name_argument_and_cap():
    f = _field()
    with pytest.raises(ValueError, match=r"^num_steps: .*10000"):
        denoise.sample_flow(f, 10 ** 6)
    with pytest.raises(ValueError, match=r"^num_steps: .*10000"):
        denoise.sample_flow(f, 2 ** 31)
    with pytest.raises(ValueError, match=r"^batch_size: .*65536"):
        denoise.sample_flow(f, 2, batch_size=10 ** 5)
    with pytest.raises(ValueError, match=r"^x0: .*MAX_BATCH_SIZE"):
        denoise.sample_flow(f, 2, x0=np.zeros((denoise.MAX_BATCH_SIZE + 1, 4)))
    with pytest.raises(ValueError, match=r"^k_max: .*10000"):
        energy.adaptive_step_count(1.0, k_max=10 ** 6)
    with pytest.raises(ValueError, match=r"^num_train_steps: .*10000"):
        denoise.DiffusionSchedule(10 ** 6)
    with pytest.raises(ValueError, match=r"^k: .*2\*\*31"):
        denoise.DiffusionSchedule(100).alpha_bar(2 ** 31)
    assert denoise.sample_flow(f, 3, batch_size=2).samples.shape == (2, 4)


def test_ik_and_point_jacobian_bad_values():
    c = kinematics.panda("left")
    target = c.forward(kinematics.HOME_Q)
    for bad in (-np.inf, np.nan, 1.5, -1, 2 ** 64):
        with pytest.raises(ValueError, match=r"^seed:"):
            c.ik(target, kinematics.HOME_Q, seed=bad)
    with pytest.raises(ValueError, match=r"^max_iterations: .*100000"):
        c.ik(target, kinematics.HOME_Q, max_iterations=2 ** 31)
    with pytest.raises(ValueError, match=r"^point_world: .*finite"):
        c.point_jacobian(kinematics.HOME_Q, 3, [np.nan, 0, 0])
    with pytest.raises(ValueError, match=r"^point_world:"):
        c.point_jacobian(kinematics.HOME_Q, 3, [1j, 0, 0])
    assert c.ik(target, kinematics.HOME_Q, seed=2 ** 63).converged


def test_complex_input_to_total_energy_is_value_error():
    spec = nn.make_denoiser_spec(10, cond_dim=8, hidden=16, depth=1)
    arm = lambda seed: denoise.FlowPolicy(nn.Network(spec, nn.init_weights(spec, seed=seed)))
    total = energy.TotalEnergy(energy.CompositionalEnergy(arm(1), arm(2)),
                               energy.CoordinationEnergy(energy.CoordinationParams()))
    x = np.zeros((1, 20))
    cond = np.zeros((1, total.cond_dim))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # used to be accepted with a ComplexWarning
        with pytest.raises(ValueError, match=r"^x1:.*complex"):
            total.evaluate(x.astype(complex), cond)
        with pytest.raises(ValueError, match=r"^cond:.*complex"):
            total.evaluate(x, cond.astype(complex))


# ----------------------------------------------------------------------------- checkpoints
def _save(path, **extra):
    model = {"w": torch.arange(4096, dtype=torch.float32), "b": torch.ones(3)}
    return ck.save_checkpoint(path, kind="policy", step=5, config={"a": 1}, model=model, extra=extra)


def test_overwritten_checkpoint_bytes_are_detected(tmp_path):
    path = _save(tmp_path / "c.pt")
    payload = ck.load_checkpoint(path, kind="policy")
    assert payload["version"] == 2 and len(payload["content_sha256"]) == 64
    raw = bytearray(path.read_bytes())
    needle = torch.arange(4096, dtype=torch.float32).numpy().tobytes()[4000:4040]
    at = bytes(raw).find(needle)
    assert at > 0
    raw[at:at + 20] = b"\x7f" * 20           # 20 overwritten bytes inside a tensor (torch ignores the zip CRC)
    path.write_bytes(bytes(raw))
    with pytest.raises(ck.CheckpointError, match=r"c\.pt.*content hash mismatch"):
        ck.load_checkpoint(path)
    assert issubclass(ck.CheckpointError, FileFormatError)


def test_version_1_checkpoint_loads_with_warning(tmp_path):
    path = tmp_path / "old.pt"
    torch.save({"format": ck.FORMAT, "version": 1, "kind": "policy", "step": 1, "config": {},
                "model": {"w": torch.ones(2)}, "extra": {}}, path)
    with pytest.warns(energyaction.IntegrityWarning, match="old.pt"):
        assert ck.load_checkpoint(path)["step"] == 1
    torch.save({"format": ck.FORMAT, "version": 2, "kind": "policy", "step": 1, "config": {},
                "model": {"w": torch.ones(2)}, "extra": {}}, path)
    with pytest.raises(ck.CheckpointError, match="missing content_sha256"):
        ck.load_checkpoint(path)


def test_stage2_manifest_detects_modified_files(tmp_path):
    folder = tmp_path / "stage2"
    folder.mkdir()
    _save(folder / "left_flow.pt")
    (folder / "calibration.json").write_text(json.dumps({"tau_low": 1.0}))
    assert not ck.verify_manifest(folder)     # no manifest: accepted (earlier releases)
    ck.write_manifest(folder)
    assert ck.verify_manifest(folder)
    (folder / "calibration.json").write_text(json.dumps({"tau_low": 2.0}))
    with pytest.raises(ck.CheckpointError, match=r"calibration\.json: content hash mismatch"):
        ck.verify_manifest(folder)
    from energyaction.modelset import ModelSet
    with pytest.raises(ck.CheckpointError, match=r"calibration\.json"):
        ModelSet.load(folder)
    (folder / "calibration.json").write_text('{"tau_lo')
    ck.remove_manifest(folder)
    from energyaction.data import read_json
    with pytest.raises(FileFormatError, match=r"calibration\.json: not valid JSON"):
        read_json(folder / "calibration.json")


# ----------------------------------------------------------------------------- memory
def test_dual_panda_scene_is_freed_without_the_gc():
    gc.collect()
    gc.disable()
    try:
        s = sim.DualPandaScene()
        s.left.chain, s.right.keypose(), s.scene.num_bodies  # touch the views
        arm, view = s.arm("left"), s.scene
        ref = weakref.ref(s)
        del s
        assert ref() is None, "DualPandaScene kept alive by a reference cycle"
        assert arm.keypose().shape == (8,) and view.num_bodies >= 2   # views keep the C++ scene alive
    finally:
        gc.enable()


def test_cached_stage1_keeps_final_loss_and_rows(tmp_path):
    from energyaction import experiment
    cfg = experiment.ExperimentConfig(out=str(tmp_path), bimanual_tasks=["coordinated_push_box"], pretrain_steps=5)
    path = experiment.stage1_path(cfg, 0, "flow")
    _save(path, final_loss=0.25, rows=123)
    rec = experiment.run_stage1(cfg, 0, "flow", ["unused.h5"])
    assert rec["cached"] and rec["final_loss"] == 0.25 and rec["rows"] == 123


@pytest.mark.slow
def test_dual_panda_scene_create_delete_rss_is_bounded():
    """2000 cycles used to peak at 1 GB RSS (the cycle waited for the GC); bounded now."""
    code = """
import gc
from energyaction import sim
def rss():
    return [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmRSS:")][0]
for _ in range(10):
    s = sim.DualPandaScene(); s.left.keypose(); del s
start = rss()
gc.disable()
for _ in range(300):
    s = sim.DualPandaScene(); s.left.keypose(); s.scene.num_bodies; del s
print("GROWTH_KB", rss() - start)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    growth = int(r.stdout.split("GROWTH_KB")[1].split()[0])
    assert growth < 60_000, f"{growth} KB over 300 DualPandaScene cycles without the GC"
