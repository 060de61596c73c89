"""Gymnasium environment: API checks, semantics, point-cloud fusion."""
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from energyaction import envs, tasks

from test_tasks_base import PointReachTask


@pytest.fixture
def point_task():
    tasks.register(PointReachTask)
    yield
    tasks.unregister(PointReachTask.name)


def test_point_env_passes_check_env(point_task):
    env = envs.make_env("test_point_reach")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test, except:
        # actions are physical keyposes (metres, quaternions, gripper) by contract, not normalised
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space")
        check_env(env, skip_render_check=True)


def test_env_semantics(point_task):
    env = envs.make_env("test_point_reach", max_keyposes=5)
    obs, info = env.reset(seed=2)
    t = tasks.make("test_point_reach", seed=2)
    np.testing.assert_array_equal(obs["object_slots"], t.observation()["object_slots"])
    assert info["success"] is False and info["instruction"] == t.instruction and info["task_seed"] == 2
    np.testing.assert_array_equal(obs["history"], np.repeat(t.current_keypose()[None], 3, 0).astype(np.float32))
    terminated = False
    for step in t.expert():
        t.step(step.action)
        obs, reward, terminated, truncated, info = env.step(step.action)
        assert set(info) >= {"success", "arm_contacts", "report", "instruction"}
    assert terminated and reward == 1.0 and info["success"] and not truncated
    env.reset(seed=2)
    for k in range(5):
        _, reward, terminated, truncated, _ = env.step(env.task.current_keypose())
    assert truncated and not terminated and reward == 0.0
    obs, _ = env.reset(seed=4, options={"variation": 1})
    assert env.task.variation == 1
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"arm": "left"})
    with pytest.raises(ValueError, match="obs_mode"):
        envs.make_env("test_point_reach", obs_mode="depth")
    with pytest.raises(ValueError, match="cameras"):
        envs.make_env("test_point_reach", obs_mode="rgbd")  # the point task has no cameras


def test_register_envs_gymnasium_make(point_task):
    envs.register_envs()
    env = gym.make("energyaction/test_point_reach-v0", disable_env_checker=True)
    obs, _ = env.reset(seed=1)
    assert obs["proprio"].shape == (2, tasks.PROPRIO_DIM)
    env.close()


def _quiet_check_env(env):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space")
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("name", ["push_button", "dual_push_buttons"])
def test_task_env_passes_check_env(name):
    _quiet_check_env(envs.make_env(name))


def test_task_env_expert_episode_and_info():
    env = envs.make_env("pick_and_lift_block", arm="right")
    obs, info = env.reset(seed=5)
    assert obs["object_slots"].shape == (tasks.NUM_SLOTS, tasks.SLOT_FEATURES)
    assert info["arm"] == "right" and not info["success"]
    steps = 0
    for step in env.task.expert():
        obs, reward, terminated, truncated, info = env.step(step.action)
        steps += 1
        assert {"reached", "duration", "arm_contacts", "peak_force"} <= set(info["report"])
    assert terminated and reward == 1.0 and info["success"] and not truncated
    assert steps == env.task.num_steps


def _egl_reason():
    try:
        from energyaction import render
    except ImportError as e:
        return f"energyaction.render unavailable: {e}"
    return render.egl_unavailable_reason()


needs_egl = pytest.mark.skipif(_egl_reason() is not None, reason=f"needs EGL cameras: {_egl_reason()}")


@needs_egl
def test_rgbd_env():
    env = envs.make_env("push_button", obs_mode="rgbd", cameras=["front", "wrist_left"], image_size=64)
    obs, _ = env.reset(seed=1)
    assert obs["front_rgb"].shape == (64, 64, 3) and obs["front_rgb"].dtype == np.uint8
    assert obs["wrist_left_depth"].shape == (64, 64) and obs["front_depth"].max() > 0
    assert obs in env.observation_space
    assert obs["front_rgb"].std() > 0  # not blank


@needs_egl
def test_pointcloud_env_is_cropped_and_fixed_size():
    env = envs.make_env("push_box", obs_mode="pointcloud", image_size=64, num_points=1024)
    obs, _ = env.reset(seed=2)
    pts = obs["points"]
    assert pts.shape == (1024, 3) and obs["point_colors"].shape == (1024, 3)
    ws = envs.WORKSPACE
    assert np.all((pts >= ws[:, 0] - 1e-6) & (pts <= ws[:, 1] + 1e-6))
    # the box is seen: some points lie on its top face
    box = env.task.position(env.task.box)
    near = np.linalg.norm(pts[:, :2] - box[:2], axis=1) < 0.03
    assert near.any() and np.abs(pts[near, 2] - 2 * box[2]).min() < 0.01
    obs2, _ = env.reset(seed=2)
    np.testing.assert_array_equal(obs2["points"], pts)


@needs_egl
def test_rgb_array_render_mode():
    env = envs.make_env("push_button", render_mode="rgb_array", image_size=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0
