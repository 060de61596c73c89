"""Checkpoints: round trip, resume from the saved step (bit-identical to an uninterrupted run),
clear errors for corrupt / truncated / foreign files, and TrainConfig validation."""
import numpy as np
import pytest
import torch

from energyaction.train import CheckpointError, TrainConfig, load_checkpoint, save_checkpoint, train_model


def _model(seed=0):
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Linear(3, 16), torch.nn.SiLU(), torch.nn.Linear(16, 2))


def _data(rng):
    x = rng.normal(size=(64, 3)).astype(np.float32)
    return {"x": x, "y": np.stack([x[:, 0] * x[:, 1], np.sin(x[:, 2])], axis=1).astype(np.float32)}


def _loss(model, batch, gen):
    noise = 0.01 * torch.randn(batch["x"].shape, generator=gen)  # uses the generator: tests RNG restore
    return torch.mean((model(batch["x"] + noise) - batch["y"]) ** 2)


def _cfg(**kw):
    base = dict(steps=40, batch_size=16, lr=1e-2, warmup=5, seed=7, progress=False, checkpoint_every=10)
    base.update(kw)
    return TrainConfig(**base)


def test_round_trip(tmp_path, rng):
    model = _model()
    opt = torch.optim.Adam(model.parameters())
    model(torch.zeros(1, 3)).sum().backward()
    opt.step()
    path = save_checkpoint(tmp_path / "a" / "ck.pt", kind="policy", step=12, config={"k": [1, 2]},
                           model=model.state_dict(), optimizer=opt.state_dict(), normalization={"mean": [0.5]},
                           extra={"loss": 0.25})
    ck = load_checkpoint(path, kind="policy")
    assert ck["step"] == 12 and ck["config"] == {"k": [1, 2]} and ck["normalization"] == {"mean": [0.5]}
    assert ck["extra"] == {"loss": 0.25}
    for k, v in model.state_dict().items():
        assert torch.equal(ck["model"][k], v)
    opt2 = torch.optim.Adam(_model(1).parameters())
    opt2.load_state_dict(ck["optimizer"])
    assert not list(tmp_path.joinpath("a").glob("*.tmp"))  # no temp file left behind
    with pytest.raises(CheckpointError, match="expected a 'coord_weights'"):
        load_checkpoint(path, kind="coord_weights")


def test_resume_continues_from_saved_step_and_matches_uninterrupted(tmp_path, rng):
    data = _data(rng)
    ref = _model()
    full = train_model(ref, data, _loss, _cfg(), kind="policy", model_config={}, checkpoint=tmp_path / "ref.pt")
    assert full.step == 40 and len(full.losses) == 40

    class Crash(RuntimeError):
        pass

    calls = {"n": 0}

    def crashing_loss(model, batch, gen):
        calls["n"] += 1
        if calls["n"] == 26:
            raise Crash()
        return _loss(model, batch, gen)

    path = tmp_path / "run.pt"
    with pytest.raises(Crash):
        train_model(_model(), data, crashing_loss, _cfg(), kind="policy", model_config={}, checkpoint=path)
    assert load_checkpoint(path)["step"] == 20  # last periodic checkpoint before the crash
    resumed_model = _model(seed=99)  # weights come from the checkpoint, not from this init
    resumed = train_model(resumed_model, data, _loss, _cfg(), kind="policy", model_config={}, checkpoint=path)
    assert resumed.resumed_from == 20 and resumed.step == 40 and len(resumed.losses) == 20
    np.testing.assert_array_equal(resumed.losses, full.losses[20:])
    for (k, a), b in zip(ref.state_dict().items(), resumed_model.state_dict().values()):
        assert torch.equal(a, b), k
    assert load_checkpoint(path)["step"] == 40
    # a finished checkpoint only loads
    again = train_model(_model(5), data, _loss, _cfg(), kind="policy", model_config={}, checkpoint=path)
    assert again.step == 40 and again.losses == []
    with pytest.raises(ValueError, match="beyond the requested"):
        train_model(_model(), data, _loss, _cfg(steps=30), kind="policy", model_config={}, checkpoint=path)


def test_corrupt_truncated_and_foreign_files_raise_clear_errors(tmp_path, rng):
    path = save_checkpoint(tmp_path / "ok.pt", kind="policy", step=1, config={}, model=_model().state_dict())
    raw = path.read_bytes()
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match=r"trunc\.pt: corrupt"):
        load_checkpoint(trunc)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all" * 10)
    with pytest.raises(CheckpointError, match=r"garbage\.pt: corrupt"):
        load_checkpoint(garbage)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not an energyaction checkpoint"):
        load_checkpoint(foreign)
    with pytest.raises(CheckpointError, match="no such file"):
        load_checkpoint(tmp_path / "missing.pt")
    # resuming from a corrupt checkpoint fails loudly instead of silently restarting
    with pytest.raises(CheckpointError, match="corrupt"):
        train_model(_model(), _data(rng), _loss, _cfg(), kind="policy", model_config={}, checkpoint=garbage)
    assert issubclass(CheckpointError, ValueError)


@pytest.mark.parametrize("field,value,match", [
    ("steps", 0, "steps"), ("batch_size", 0, "batch_size"), ("lr", -1.0, "lr"), ("lr", float("nan"), "lr"),
    ("final_lr_ratio", 2.0, "final_lr_ratio"), ("device", "tpu", "device"), ("grad_clip", -1.0, "grad_clip")])
def test_train_config_validation(field, value, match):
    with pytest.raises(ValueError, match=match):
        _cfg(**{field: value})


def test_cuda_request_without_cuda_is_a_clear_error():
    if torch.cuda.is_available():
        assert TrainConfig(device="auto").device == "cuda"
    else:
        assert TrainConfig(device="auto").device == "cpu"
        with pytest.raises(ValueError, match="CUDA is not available"):
            TrainConfig(device="cuda")


def test_lr_schedule_warmup_and_cosine():
    cfg = _cfg(steps=100, warmup=10, lr=1.0, final_lr_ratio=0.1)
    assert cfg.lr_at(0) == pytest.approx(0.1) and cfg.lr_at(9) == pytest.approx(1.0)
    assert cfg.lr_at(10) == pytest.approx(1.0) and cfg.lr_at(100) == pytest.approx(0.1)
    assert all(cfg.lr_at(s) >= cfg.lr_at(s + 1) for s in range(10, 100))
