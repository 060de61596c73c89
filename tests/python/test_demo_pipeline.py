"""The main job's configuration, and the expert-trained policy on the easiest Bullet task."""
import numpy as np
import pytest

from energyaction import tasks
from energyaction.demo import DEMO_METHODS, demo_config

EASIEST = "reach_target"


def test_demo_defaults():
    cfg = demo_config(out="x")
    assert cfg.bimanual_tasks == ["dual_push_buttons", "coordinated_lift_ball", "coordinated_push_box"]
    assert len(cfg.bimanual_tasks) == 3 and set(cfg.bimanual_tasks) <= set(tasks.names("bimanual"))
    assert cfg.demos == [5, 20] and cfg.episodes == 25 and cfg.methods == list(DEMO_METHODS) and cfg.out == "x"
    assert set(DEMO_METHODS) == {"joint", "independent", "full", "full_alg1"}


@pytest.mark.slow
def test_expert_trained_policy_solves_the_easiest_task(tmp_path):
    """Stage 1 on 20 expert demos of reach_target (either arm), closed loop in Bullet on 10 fresh
    episodes: stated success rate >= 70%."""
    assert EASIEST in tasks.names("unimanual")
    from energyaction.collect import collect
    from energyaction.envs import make_env
    from energyaction.eval.methods import UnimanualActor
    from energyaction.eval.rollout import evaluate_actor
    from energyaction.policies.features import ObservationLayout
    from energyaction.train import TrainConfig
    from energyaction.train.data import load_samples
    from energyaction.train.stages import pretrain_unimanual
    path = tmp_path / "reach.h5"
    collect(EASIEST, 20, 0, str(path), progress=False)
    samples = load_samples([path])
    layout = ObservationLayout.from_observation(samples, num_tasks=len(tasks.names()))
    tp = pretrain_unimanual(samples, layout, "flow", {"network": {"hidden": 128, "depth": 3}},
                            TrainConfig(steps=1500, batch_size=128, lr=2e-3, progress=False))
    eps = evaluate_actor(lambda: make_env(EASIEST), UnimanualActor(tp), range(900, 910))
    rate = np.mean([e.success for e in eps])
    print(f"{EASIEST}: expert-trained stage-1 policy success {rate:.0%} over {len(eps)} episodes")
    assert rate >= 0.7, rate
