"""Kind swapping cannot lie: a method's name decides which arm kinds are loaded (or it raises),
each kind samples with its own sampler and step count in evaluation and in landscapes, an action
outside the workspace is reported; the one-call Python evaluation and the eval CLI polish."""
import json
import shutil
import warnings

import numpy as np
import pytest

from energyaction import cli, collect, tasks
from energyaction.eval import evaluate
from energyaction.eval.landscape import decision_landscape_result
from energyaction.eval.methods import build_actor
from energyaction.modelset import ModelSet, method_kinds, workspace_violation
from energyaction.train.synthetic import register_synthetic_tasks, unregister_synthetic_tasks

TASK = "synthetic_bimanual_pick"
TINY = {"network": {"hidden": 32, "depth": 2}, "init_seed": 0}


@pytest.fixture(scope="module")
def stage2(tmp_path_factory):
    """A stage-2 folder with flow and DDIM arms (a few optimiser steps: kinds, not skill, are tested)."""
    from energyaction.policies.features import ObservationLayout
    from energyaction.train.data import load_samples
    from energyaction.train.stages import untrained_unimanual
    from energyaction.train.transfer import Stage2Config, run_stage2
    register_synthetic_tasks()
    root = tmp_path_factory.mktemp("kinds")
    demos = root / "bi.h5"
    collect.collect(TASK, 3, 0, str(demos), progress=False)
    samples = load_samples([demos])
    layout = ObservationLayout.from_observation(samples, num_tasks=len(tasks.names()))
    pre = {k: untrained_unimanual(layout, k, TINY) for k in ("flow", "ddim")}
    cfg = Stage2Config(finetune_steps=2, prior_steps=2, joint_steps=2, batch_size=8, device="cpu", progress=False,
                       arm_kinds=("flow", "ddim"), joint=False, coordination=False, calibrate=False,
                       policy_fields=TINY)
    run_stage2(pre, samples, layout, root / "s2", cfg)
    yield root / "s2"
    unregister_synthetic_tasks()


def test_method_name_loads_its_kinds(stage2):
    assert method_kinds("full[ddim+flow]") == ("ddim", "flow")
    assert method_kinds("full", "ddim") == ("ddim", "ddim")
    models = ModelSet.for_method(stage2, "full[ddim+flow]")
    assert models.kinds == ("ddim", "flow")
    actor = build_actor("full[ddim+flow]", models)
    assert (actor.sampler, actor.steps) == ("ddim", 50)   # mixed: the kind with the most default steps


def test_mismatched_kinds_raise(stage2, tmp_path):
    with pytest.raises(ValueError, match=r"names arm kinds \('ddim', 'flow'\).*loaded arms are \('flow', 'flow'\)"):
        build_actor("full[ddim+flow]", ModelSet.load(stage2))          # the silent flow + flow of the issue
    with pytest.raises(ValueError, match="no ddpm left arm"):
        ModelSet.for_method(stage2, "full[ddpm+flow]")
    with pytest.raises(ValueError, match="kinds"):
        ModelSet.load(stage2, kinds=("flow", "vae"))
    lying = tmp_path / "s2"
    shutil.copytree(stage2, lying)
    shutil.copy(lying / "left_flow.pt", lying / "left_ddim.pt")          # a file named ddim holding flow
    (lying / "manifest.json").unlink(missing_ok=True)   # else the folder's manifest rejects the new file first
    with pytest.raises(ValueError, match="holds a flow policy, not the ddim policy"):
        ModelSet.for_method(lying, "full[ddim+flow]")


@pytest.mark.parametrize("kind, sampler, steps", [("flow", "flow", 50), ("ddim", "ddim", 50)])
def test_each_kind_samples_with_its_own_sampler(stage2, kind, sampler, steps):
    actor = build_actor("full", ModelSet.for_method(stage2, "full", kind))
    assert (actor.sampler, actor.steps) == (sampler, steps)


def test_workspace_violation():
    home = np.array([0.4, 0.3, 0.3, 1, 0, 0, 0, 1, 0.4, -0.3, 0.3, 1, 0, 0, 0, 1.0])
    assert workspace_violation(home) is None
    far = home.copy()
    far[0] = 30.0
    msg = workspace_violation(far)
    assert "left TCP at [30.0" in msg and "outside the reachable workspace" in msg
    far[8 + 2] = np.nan
    assert "right TCP" in workspace_violation(far)


def test_landscape_samples_like_eval_and_reports_outside_actions(stage2, tmp_path, monkeypatch):
    seed = 4242
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)    # a barely trained arm may sample outside
        res = decision_landscape_result(stage2, TASK, seed, tmp_path / "a.png", method="full[ddim+flow]",
                                        resolution=5)
    assert res.kinds == ("ddim", "flow") and (res.sampler, res.steps) == ("ddim", 50)
    assert res.path.read_bytes()[:4] == b"\x89PNG"
    assert (res.outside_workspace is None) == (workspace_violation(res.action) is None)
    # An action 30 m out is reported (warning + flag), not plotted silently.
    from energyaction.eval import methods

    class FarCodec:
        def decode(self, x):
            a = methods.BimanualCodec().decode(x)
            a[0] = 30.0
            return a
    monkeypatch.setattr(methods, "_BIMANUAL_CODEC", FarCodec())
    with pytest.warns(RuntimeWarning, match="outside the reachable workspace"):
        far = decision_landscape_result(stage2, TASK, seed, tmp_path / "b.png", method="full", kind="ddim",
                                        resolution=5)
    assert far.outside_workspace and "left TCP at [30.0" in far.outside_workspace
    with pytest.raises(ValueError, match="method"):
        decision_landscape_result(stage2, TASK, seed, tmp_path / "c.png", method="independent", resolution=5)


def test_one_call_evaluation_keeps_order_and_reads_demo_count(stage2, tmp_path):
    methods = ["full[ddim+flow]", "independent", "ecompose"]
    summary = evaluate(stage2, methods, [TASK], episodes=1, out=tmp_path / "ev")
    assert [r["method"] for r in summary["rows"]] == methods
    assert all(r["demos"] == 3 for r in summary["rows"])           # stage2.json demos_per_task
    md = (tmp_path / "ev" / "table.md").read_text()
    assert f"{TASK} (3)" in md
    labels = [line.split("|")[1].strip() for line in md.splitlines() if line.startswith("| ") and "Method" not in line]
    from energyaction.eval.report import method_label
    assert labels == [method_label(m) for m in methods]
    assert json.loads((stage2 / "stage2.json").read_text())["demos_per_task"] == {TASK: 3}


def test_cli_eval_order_demos_and_version(stage2, tmp_path, capsys):
    assert cli.main(["eval", "--models", str(stage2), "--tasks", TASK, "--methods", "independent,full[ddim+flow]",
                     "--episodes", "1", "--out", str(tmp_path / "cli"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"{TASK} (3)" in out and f"{TASK} (0)" not in out
    assert out.index("Independent unimanual") < out.index("ddim")
    assert cli.main(["eval", "--models", str(stage2), "--tasks", TASK, "--methods", "independent",
                     "--episodes", "1", "--demos", "7", "--out", str(tmp_path / "cli7"), "--no-progress"]) == 0
    assert f"{TASK} (7)" in capsys.readouterr().out
    meta = json.loads((stage2 / "stage2.json").read_text())
    del meta["demos_per_task"]
    old = tmp_path / "old"
    shutil.copytree(stage2, old)
    (old / "stage2.json").write_text(json.dumps(meta))
    assert cli.main(["eval", "--models", str(old), "--tasks", TASK, "--methods", "independent", "--episodes", "1",
                     "--out", str(tmp_path / "cli_old"), "--no-progress"]) == 2
    assert "--demos" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    import energyaction
    assert capsys.readouterr().out.startswith(f"energyaction {energyaction.__version__} (core ")


def test_readme_kind_swap_example_runs(stage2, capsys):
    import pathlib
    import re
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = re.search(r"```py\n(from energyaction.eval import evaluate.*?)```", readme, flags=re.S).group(1)
    code = (block.replace('"runs/n20"', repr(str(stage2))).replace("ddpm", "ddim")
            .replace('"coordinated_lift_ball"', repr(TASK)).replace("episodes=25", "episodes=1"))
    exec(compile(code, "README.md[kind swap]", "exec"), {"__name__": "__readme__"})
    assert "full[ddim+flow]" in capsys.readouterr().out
