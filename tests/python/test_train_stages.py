"""Stage 1 / stage 2 on synthetic contract-conforming demos: the trained conditional policy,
sampled by the C++ sampler, reproduces the demonstrated keyposes; checkpoints reload exactly."""
import numpy as np
import pytest
import torch

from energyaction import policies as P
from energyaction.policies.features import ObservationLayout
from energyaction.policies.sampling import sample_policy
from energyaction.train import TrainConfig
from energyaction.train.data import encode_arm, first_demos_per_task, load_samples, unimanual_arrays
from energyaction.policies.trained import load_policy
from energyaction.train.stages import finetune_arm, pretrain_unimanual, train_joint, train_prior
from energyaction.train.synthetic import write_synthetic_demos

SMALL = {"network": {"hidden": 64, "depth": 2, "time_embed_dim": 16}}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("demos")
    uni = load_samples([write_synthetic_demos(d / "uni.h5", "synthetic_pick", 0, episodes=24, seed=1)])
    bi = load_samples([write_synthetic_demos(d / "bi.h5", "synthetic_bimanual_pick", 1, episodes=12,
                                             kind="bimanual", seed=2)])
    layout = ObservationLayout.from_observation(uni, num_tasks=2)
    return uni, bi, layout


def _pos_error(policy, encoder, samples, arm=None, seed=0):
    arrays = unimanual_arrays(samples, encoder, arm=arm)
    res = sample_policy(policy, arrays["cond"], seed=seed)
    err = np.abs(res.samples[:, :3] - arrays["x1"][:, :3]).mean()
    base = np.abs(arrays["x1"][:, :3] - arrays["x1"][:, :3].mean(0)).mean()
    return err, base, res


@pytest.fixture(scope="module")
def pretrained(data, tmp_path_factory):
    uni, _, layout = data
    path = tmp_path_factory.mktemp("ck") / "uni.pt"
    tp = pretrain_unimanual(uni, layout, "flow", SMALL, TrainConfig(steps=600, batch_size=128, lr=3e-3, warmup=30,
                                                                   progress=False), checkpoint=path)
    return tp


def test_pretrained_policy_reproduces_demos_through_the_cpp_sampler(data, pretrained):
    uni, _, _ = data
    err, base, res = _pos_error(pretrained.policy, pretrained.encoder, uni)
    print("pretrained err", err, "mean-baseline", base)
    assert res.steps == 5
    # normalised position units (the workspace box spans 2): a conditional model is far better than the mean
    assert err < 0.5 * base, (err, base)
    g = res.samples[:, 9]
    target_g = unimanual_arrays(uni, pretrained.encoder)["x1"][:, 9]
    assert np.mean(np.sign(g) == np.sign(target_g)) > 0.9


def test_checkpoint_reload_gives_identical_outputs(data, pretrained):
    uni, _, _ = data
    again = load_policy(pretrained.path)
    assert again.role == "unimanual" and again.policy.config == pretrained.policy.config
    cond = again.encoder.arms(uni, uni["history"], uni["arm"])
    np.testing.assert_array_equal(cond, pretrained.encoder.arms(uni, uni["history"], uni["arm"]))
    a = sample_policy(pretrained.policy, cond[:8], seed=3).samples
    b = sample_policy(again.policy, cond[:8], seed=3).samples
    np.testing.assert_array_equal(a, b)


def test_stage2_parts(data, pretrained, tmp_path):
    _, bi, layout = data
    bi5 = first_demos_per_task(bi, 5)
    assert len(np.unique(bi5["demo"])) == 5
    cfg = TrainConfig(steps=300, batch_size=64, lr=1e-3, warmup=20, progress=False)
    left = finetune_arm(pretrained, bi5, 0, cfg, checkpoint=tmp_path / "left.pt")
    assert left.role == "left"
    assert left.encoder.state_dict() == pretrained.encoder.state_dict()  # stage-1 statistics kept
    # fine-tuning starts from the pre-trained weights and moves away from them
    moved = [not torch.equal(a, b) for a, b in zip(left.policy.state_dict().values(),
                                                  pretrained.policy.state_dict().values())]
    assert any(moved)
    err, base, _ = _pos_error(left.policy, left.encoder, bi5, arm=0)
    print("finetuned err", err, "mean-baseline", base)
    assert err < 0.5 * base, (err, base)
    prior = train_prior(bi5, "flow", SMALL, cfg, checkpoint=tmp_path / "prior.pt")
    assert prior.encoder is None and prior.policy.config.dim == 20 and prior.policy.config.cond_dim == 0
    s = sample_policy(prior.policy, None, num_samples=16, seed=0)
    assert s.samples.shape == (16, 20) and np.all(np.isfinite(s.samples))
    joint = train_joint(bi5, layout, "ddim", SMALL, cfg, checkpoint=tmp_path / "joint.pt")
    assert joint.policy.config.cond_dim == 2 * layout.arm_cond_dim and joint.policy.kind == "ddim"
    c = joint.encoder.joint(bi5, bi5["history"])
    out = sample_policy(joint.policy, c[:4], seed=1)
    assert out.samples.shape == (4, 20) and out.steps == 50
    assert load_policy(tmp_path / "joint.pt").role == "joint"


def test_encode_arm_matches_codec_layout(data):
    uni, _, _ = data
    x = encode_arm(uni["target"], 0)
    assert x.shape == (len(uni["target"]), 10)
    np.testing.assert_allclose(x[:, 9], 2 * uni["target"][:, 7] - 1, atol=1e-6)
