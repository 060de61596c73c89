"""Gymnasium integration: ids registered on import, gym.make with the env checker on and a
spec, the normalised action space, gym.make_vec over several episodes."""
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import energyaction
from energyaction import envs, tasks


def test_import_registers_every_task():
    for name in tasks.names():
        assert envs.env_id(name) in gym.registry, name
    spec = gym.spec("energyaction/push_button-v0")
    assert spec.disable_env_checker is False and spec.kwargs == {"task_name": "push_button"}


def test_gym_make_with_env_checker_and_spec():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the passive checker of gym.make and check_env: no warning at all
        env = gym.make("energyaction/push_button-v0", obs_mode="state", render_mode=None)
        assert env.spec.id == "energyaction/push_button-v0"
        assert env.spec.kwargs["obs_mode"] == "state"
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (16,), np.float32)
        obs, info = env.reset(seed=3)
        assert obs in env.observation_space and info["task_seed"] == 3
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space and isinstance(info["success"], bool)
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_observations_stay_in_the_space_when_fingers_are_wedged():
    # Random actions (the env checker's) can drive a gripper into the other arm and the table: Bullet's
    # soft joint limits then let the finger opening leave [0, 0.08] m (episode 221: 0.085 m, then
    # -0.015 m). The declared space covers that; it once made the env checker fail at random.
    env = gym.make("energyaction/push_button-v0", obs_mode="state", disable_env_checker=True)
    env.action_space.seed(221)
    obs, _ = env.reset(seed=221)
    openings = []
    for _ in range(4):
        obs, *_ = env.step(env.action_space.sample())
        assert obs in env.observation_space
        openings.append(obs["proprio"][:, 15])
    openings = np.array(openings)
    assert openings.min() < 0.0 and openings.max() > 0.08, openings  # the episode still wedges the fingers
    env.close()


def test_normalized_actions_map_onto_keyposes():
    rng = np.random.default_rng(0)
    k = envs.KEYPOSE_LOW + rng.random((5, 16)) * (envs.KEYPOSE_HIGH - envs.KEYPOSE_LOW)
    np.testing.assert_allclose(envs.denormalize_action(envs.normalize_action(k)), k, atol=1e-12)
    np.testing.assert_array_equal(envs.denormalize_action(-np.ones(16)), envs.KEYPOSE_LOW)
    np.testing.assert_array_equal(envs.denormalize_action(np.ones(16)), envs.KEYPOSE_HIGH)
    with pytest.raises(ValueError, match="action"):
        envs.denormalize_action(np.zeros(8))
    with pytest.raises(ValueError, match="action_mode"):
        envs.make_env("push_button", action_mode="joint")
    # The same keypose through both action modes gives the same episode.
    a, b = envs.make_env("push_button"), envs.make_env("push_button", action_mode="normalized")
    a.reset(seed=1)
    b.reset(seed=1)
    target = a.task.current_keypose() + np.r_[0.03, 0, 0, 0, 0, 0, 0, 0, np.zeros(8)]
    oa = a.step(target)[0]
    ob = b.step(envs.normalize_action(target))[0]
    np.testing.assert_allclose(oa["proprio"], ob["proprio"], atol=1e-3)  # physics: round-off, not mapping


def test_make_env_has_the_registered_spec():
    env = envs.make_env("push_button", max_keyposes=4)
    assert env.spec is not None and env.spec.id == "energyaction/push_button-v0"
    assert env.spec.kwargs["max_keyposes"] == 4 and env.spec.kwargs["action_mode"] == "keypose"
    rebuilt = env.spec.make()  # the spec reproduces the environment
    assert rebuilt.unwrapped.max_keyposes == 4 and rebuilt.unwrapped.action_mode == "keypose"


def test_make_vec_runs_several_episodes():
    from energyaction.train.synthetic import register_synthetic_tasks, unregister_synthetic_tasks
    register_synthetic_tasks()
    try:
        envs.register_envs()  # tasks registered after import need another call
        venv = gym.make_vec("energyaction/synthetic_pick-v0", num_envs=2, vectorization_mode="sync",
                            max_keyposes=2)
        obs, info = venv.reset(seed=[10, 11])
        assert obs["proprio"].shape == (2, 2, tasks.PROPRIO_DIM)
        venv.action_space.seed(0)
        ends = 0
        for _ in range(7):
            obs, reward, terminated, truncated, info = venv.step(venv.action_space.sample())
            ends += int(np.sum(terminated | truncated))
            assert obs["history"].shape == (2, tasks.HISTORY_LEN, 16)
        assert ends >= 4  # every env finished at least two episodes (autoreset in between)
        venv.close()
    finally:
        unregister_synthetic_tasks()


def _egl_reason():
    from energyaction import render
    return render.egl_unavailable_reason()


@pytest.mark.skipif(_egl_reason() is not None, reason=f"needs EGL cameras: {_egl_reason()}")
def test_gym_make_rgbd_render_mode():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("energyaction/push_button-v0", obs_mode="rgbd", render_mode="rgb_array",
                       cameras=["front"], image_size=32)
        obs, _ = env.reset(seed=0)
        assert obs["front_rgb"].shape == (32, 32, 3)
        frame = env.render()
        assert frame.shape == (32, 32, 3) and frame.dtype == np.uint8
    env.close()


def test_package_import_registers_without_calling_register_envs():
    # a fresh interpreter: import energyaction alone makes gym.make work
    import subprocess
    import sys
    code = ("import gymnasium as gym, energyaction; e = gym.make('energyaction/reach_target-v0'); "
            "print(e.spec.id)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "energyaction/reach_target-v0"
    assert energyaction.__version__
