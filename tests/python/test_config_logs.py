"""Experiment config files (TOML / YAML) validated into ExperimentConfig, CLI flags overriding
them; training loss curves as CSV next to the checkpoint (and TensorBoard when installed)."""
import csv

import numpy as np
import pytest
import torch

from energyaction import cli
from energyaction.config import dataclass_from_mapping, read_config_file
from energyaction.experiment import load_experiment_config
from energyaction.experiment import ExperimentConfig, config_from_args

TOML = """
bimanual_tasks = ["coordinated_lift_ball", "dual_push_buttons"]
demos = [5, 20]
seeds = [3, 4]
episodes = 7
methods = ["joint", "full[ddim+flow]"]
gamma_max = 0.1
progress = false
"""


def _parsed(argv):
    args = cli.build_parser(argv).parse_args(argv)
    return config_from_args(args, args.config_base)


def test_toml_config_and_flag_overrides(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(TOML)
    cfg = load_experiment_config(path)
    assert cfg.bimanual_tasks == ["coordinated_lift_ball", "dual_push_buttons"] and cfg.seeds == [3, 4]
    assert cfg.methods == ["joint", "full[ddim+flow]"] and cfg.gamma_max == 0.1 and cfg.episodes == 7
    via_cli = _parsed(["experiment", "--config", str(path)])
    assert via_cli.seeds == [3, 4] and via_cli.episodes == 7 and via_cli.demos == [5, 20] and not via_cli.progress
    over = _parsed(["experiment", "--config", str(path), "--episodes", "2", "--seeds", "3", "--demos", "1"])
    assert over.episodes == 2 and over.seeds == [0, 1, 2] and over.demos == [1]
    assert over.bimanual_tasks == cfg.bimanual_tasks and over.gamma_max == 0.1   # the rest from the file
    count = tmp_path / "count.toml"
    count.write_text('bimanual_tasks = ["dual_push_buttons"]\nseeds = 2\n')
    assert load_experiment_config(count).seeds == [0, 1]


def test_config_errors_name_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('bimanual_tasks = ["dual_push_buttons"]\nepisodez = 3\n')
    with pytest.raises(ValueError, match=r"episodez: unknown setting .*valid: out, cache"):
        load_experiment_config(bad)
    bad.write_text('bimanual_tasks = ["dual_push_buttons"]\nepisodes = "many"\n')
    with pytest.raises(ValueError, match=r"episodes: expected an integer, got str 'many'"):
        load_experiment_config(bad)
    bad.write_text('bimanual_tasks = ["dual_push_buttons"]\ndemos = [5, "x"]\n')
    with pytest.raises(ValueError, match=r"demos\[1\]: expected an integer"):
        load_experiment_config(bad)
    bad.write_text('bimanual_tasks = ["dual_push_buttons"]\nepisodes = 0\n')
    with pytest.raises(ValueError, match="episodes: expected >= 1"):     # the dataclass's own check
        load_experiment_config(bad)
    bad.write_text("episodes = [")
    with pytest.raises(ValueError, match="not valid TOML"):
        read_config_file(bad)
    with pytest.raises(OSError, match="missing.toml"):
        read_config_file(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="expected a .toml"):
        read_config_file(tmp_path / "x.json")
    assert cli.main(["experiment", "--config", str(tmp_path / "missing.toml")]) == 1   # an I/O failure (README "Errors": exit 1)
    assert "missing.toml" in capsys.readouterr().err
    with pytest.raises(ValueError, match="gamma_max: expected a number"):
        dataclass_from_mapping(ExperimentConfig, {"bimanual_tasks": ["x"], "gamma_max": "high"})


def test_yaml_config(tmp_path):
    pytest.importorskip("yaml")
    path = tmp_path / "study.yaml"
    path.write_text("bimanual_tasks: [dual_push_buttons]\ndemos: [10]\nseeds: 2\nsteps: null\n")
    cfg = load_experiment_config(path)
    assert cfg.bimanual_tasks == ["dual_push_buttons"] and cfg.demos == [10] and cfg.seeds == [0, 1]


class _Quadratic(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.ones(3))


def _loss(model, batch, gen):
    return ((model.w - batch["x"]) ** 2).mean()


def _train(path, steps, **kw):
    from energyaction.train.loop import TrainConfig, train_model
    cfg = TrainConfig(steps=steps, batch_size=4, lr=1e-2, warmup=0, seed=0, device="cpu", progress=False,
                      checkpoint_every=3, **kw)
    data = {"x": np.random.default_rng(0).normal(size=(16, 3)).astype(np.float32)}
    return train_model(_Quadratic(), data, _loss, cfg, kind="test", model_config={}, checkpoint=path)


def test_loss_csv_next_to_checkpoint_survives_resume(tmp_path):
    from energyaction.train.loop import loss_log_path, read_loss_log
    ck = tmp_path / "model.pt"
    first = _train(ck, 6)
    log = loss_log_path(ck)
    assert log == tmp_path / "model.losses.csv"
    rows = read_loss_log(log)
    assert [r["step"] for r in rows] == list(range(1, 7))
    np.testing.assert_allclose([r["loss"] for r in rows], first.losses)
    with open(log, newline="") as f:
        assert next(csv.reader(f)) == ["step", "loss", "lr"]
    second = _train(ck, 10)                        # resumes at step 6
    rows2 = read_loss_log(log)
    assert [r["step"] for r in rows2] == list(range(1, 11))
    np.testing.assert_allclose([r["loss"] for r in rows2], first.losses + second.losses)
    assert not list(tmp_path.glob("*.tmp*"))          # written atomically, no leftovers
    off = tmp_path / "quiet.pt"
    _train(off, 3, log=False)
    assert not loss_log_path(off).exists()


def test_tensorboard_event_files_when_installed(tmp_path):
    pytest.importorskip("tensorboard")
    from energyaction.train.loop import tensorboard_dir
    ck = tmp_path / "model.pt"
    _train(ck, 4)
    events = list(tensorboard_dir(ck).glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    acc = EventAccumulator(str(tensorboard_dir(ck)))
    acc.Reload()
    assert [e.step for e in acc.Scalars("loss/train")] == [1, 2, 3, 4]
