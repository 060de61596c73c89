"""Contrastive coordination weights: negatives, InfoNCE learns the discriminative term, export
folds the input standardisation exactly, term masks zero the masked weights."""
import numpy as np
import pytest
import torch

from energyaction.data import DemoReader
from energyaction.policies.weights import WeightNetwork, masked_weight_network, weight_features
from energyaction.train.coordination import CoordinationTrainConfig, make_candidates, train_coordination_weights
from energyaction.train.synthetic import write_synthetic_demos


@pytest.fixture
def samples(tmp_path):
    path = write_synthetic_demos(tmp_path / "bi.h5", "synthetic_bimanual_pick", 1, episodes=8, kind="bimanual", seed=2)
    with DemoReader(str(path)) as r:
        s = r.samples()
    s["demo"] = s["episode"]
    return s


def test_candidates(samples):
    cfg = CoordinationTrainConfig(independent=2, shifted=1, noise=2, noise_std=0.05)
    cand, labels = make_candidates(samples, cfg)
    n = len(samples["target"])
    assert cand.shape == (n, 6, 16) and labels.shape == (n, 6)
    assert list(labels[0]) == [0, 1, 1, 2, 3, 3]
    np.testing.assert_array_equal(cand[:, 0], samples["target"])
    # independent / shifted keep the left arm, replace the right arm
    for j in (1, 2, 3):
        np.testing.assert_array_equal(cand[:, j, :8], samples["target"][:, :8])
    assert np.mean(np.any(cand[:, 1, 8:] != samples["target"][:, 8:], axis=1)) > 0.8
    # shifted: right arm comes from the same demo at another step
    for i in range(n):
        same_demo = samples["target"][samples["demo"] == samples["demo"][i]][:, 8:]
        assert any(np.array_equal(cand[i, 3, 8:], r) for r in same_demo)
        assert not np.array_equal(cand[i, 3, 8:], samples["target"][i, 8:])
    # noise perturbs positions only
    diff = cand[:, 4] - samples["target"]
    assert np.all(diff[:, 3:8] == 0) and np.all(diff[:, 11:16] == 0) and np.std(diff[:, :3]) > 0.02


def test_infonce_learns_the_discriminative_term(samples, rng):
    cfg = CoordinationTrainConfig(independent=2, shifted=2, noise=2, steps=300, seed=0)
    cand, labels = make_candidates(samples, cfg)
    n, m, _ = cand.shape
    terms = rng.uniform(0, 1, size=(n, m, 6))       # uninformative terms
    terms[:, :, 3] = 0.2 * rng.uniform(0, 1, size=(n, m))
    terms[:, 1:, 3] += 0.5                           # only "sync" separates positives
    res = train_coordination_weights(cand, labels, samples["history"], terms, cfg, progress=False)
    assert res.metrics["learned_top1"] >= 0.95
    assert res.metrics["uniform_top1"] < 0.6
    assert res.metrics["mean_weights"][3] > 0.6


def test_export_folds_standardisation(samples, rng):
    f = weight_features(samples["target"], samples["history"])
    assert f.shape == (len(f), 22)
    np.testing.assert_allclose(f[:, 16:19], samples["target"][:, 0:3] - samples["history"][:, -1, 0:3])
    model = WeightNetwork(hidden=16, depth=3, mean=f.mean(0), std=f.std(0) + 0.1, seed=3)
    net = masked_weight_network(model.export(), range(6))
    with torch.no_grad():
        ref = model(torch.as_tensor(f, dtype=torch.float32)).numpy()
    got = net.forward(f.astype(np.float32))
    assert np.max(np.abs(got - ref)) <= 1e-4 * max(1.0, np.abs(ref).max())


def test_term_masks(samples):
    f = weight_features(samples["target"], samples["history"]).astype(np.float32)
    for active in ((0, 1, 2, 3), (4, 5)):
        for base in (None, WeightNetwork(hidden=16, depth=3, seed=1).export()):
            logits = masked_weight_network(base, active).forward(f)
            w = torch.softmax(torch.as_tensor(logits), -1).numpy()
            inactive = [k for k in range(6) if k not in active]
            assert np.all(w[:, inactive] == 0)
            np.testing.assert_allclose(w.sum(1), 1, atol=1e-6)
            if base is None:
                np.testing.assert_allclose(w[:, list(active)], 1 / len(active), atol=1e-6)
    with pytest.raises(ValueError, match="active"):
        masked_weight_network(None, [])
    with pytest.raises(ValueError, match="active"):
        masked_weight_network(None, [7])


def test_config_validation():
    with pytest.raises(ValueError, match="negative"):
        CoordinationTrainConfig(independent=0, shifted=0, noise=0)
    with pytest.raises(ValueError, match="noise_std"):
        CoordinationTrainConfig(noise_std=0)
