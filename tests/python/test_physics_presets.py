"""Named physics presets (sim.PHYSICS_PRESETS): tasks, environments and the evaluation use them;
"default" is what every committed result uses, "fast" trades fidelity for fewer physics steps."""
import numpy as np
import pytest

from energyaction import envs, sim, tasks

from test_tasks_base import PointReachTask


@pytest.fixture
def point_task():
    tasks.register(PointReachTask)
    yield
    tasks.unregister(PointReachTask.name)


def test_presets_and_their_errors():
    assert set(sim.PHYSICS_PRESETS) >= {"default", "fast", "reference"}
    assert sim.physics_preset("default") == ({}, {})
    scene, executor = sim.physics_preset("fast")
    scene["time_step"] = 1.0  # a copy: the preset itself is unchanged
    assert sim.physics_preset("fast")[0]["time_step"] == pytest.approx(1 / 120)
    assert sim.physics_preset("reference")[1] == sim.REFERENCE_EXECUTOR
    with pytest.raises(ValueError, match="physics: expected one of default, fast, reference"):
        sim.physics_preset("quick")
    with pytest.raises(ValueError, match="physics"):
        tasks.make("push_button", physics="quick")
    with pytest.raises(ValueError, match=r"executor_options: unknown executor option\(s\) \['speed'\]"):
        tasks.make("push_button", executor_options={"speed": 2.0})
    with pytest.raises(ValueError, match="velocity_scale: expected a float, got 'a'"):
        tasks.make("push_button", executor_options={"velocity_scale": "a"})
    with pytest.raises(ValueError, match="executor_options: 'cartesian' is chosen per keypose"):
        tasks.make("push_button", executor_options={"cartesian": True})
    with pytest.raises(TypeError):  # the presets are read-only
        sim.PHYSICS_PRESETS["fast"]["executor"]["velocity_scale"] = 0.1


def test_fast_preset_runs_fewer_steps_and_overrides_stack():
    default = tasks.make("dual_push_buttons", seed=3)
    fast = tasks.make("dual_push_buttons", seed=3, physics="fast")
    assert default.physics == "default" and fast.physics == "fast"
    assert fast.scene.options.time_step == pytest.approx(1 / 120) and fast.scene.options.solver_iterations == 25
    assert default.scene.options.time_step == pytest.approx(1 / 240) and default.scene.options.solver_iterations == 50
    # the same initial state (placement is not physics), the same expert, fewer and longer steps
    np.testing.assert_allclose(fast.observation()["object_slots"], default.observation()["object_slots"], atol=1e-3)
    steps = {}
    for t in (default, fast):
        reports = [t.step(s.action, cartesian=s.cartesian) for s in t.expert()]
        assert t.success()
        steps[t.physics] = sum(r["steps"] for r in reports)
    assert steps["fast"] < steps["default"] / 2.5, steps
    for name in ("coordinated_lift_ball", "coordinated_push_box"):  # the other demo tasks' experts too
        t = tasks.make(name, seed=3, physics="fast")
        for s in t.expert():
            t.step(s.action, cartesian=s.cartesian)
        assert t.success(), name
    # the class's executor overrides stay; instance options (preset, then explicit) come on top
    t = tasks.make("dual_push_buttons", physics="fast", executor_options={"velocity_scale": 0.25},
                   scene_options={"solver_iterations": 40})
    opts = t.keypose_executor_options(cartesian=True)
    assert opts["velocity_scale"] == 0.25 and opts["cartesian"] is True and opts["stop_on_failure"] is False
    assert t.scene.options.solver_iterations == 40 and t.scene.options.time_step == pytest.approx(1 / 120)
    ball = tasks.make("coordinated_lift_ball", physics="fast")
    assert ball.keypose_executor_options(False)["blocked_force"] == type(ball).executor["blocked_force"] == 1e4


def test_environments_take_the_preset():
    env = envs.make_env("push_button", physics="fast")
    assert env.task.physics == "fast" and env.spec.kwargs["physics"] == "fast"
    assert env.spec.make().unwrapped.task.physics == "fast"
    assert envs.make_env("push_button").task.physics == "default"
    task = tasks.make("push_button", physics="fast")
    assert envs.make_env(task, physics="fast").task is task and envs.make_env(task).task is task
    with pytest.raises(ValueError, match="physics: the task instance runs the 'fast' preset, not 'default'"):
        envs.make_env(task, physics="default")


def test_tasks_without_a_scene_take_only_the_default(point_task):
    assert envs.make_env("test_point_reach").task.name == "test_point_reach"
    with pytest.raises(ValueError, match="physics: task 'test_point_reach' has no Bullet scene"):
        envs.make_env("test_point_reach", physics="fast")


def test_eval_command_rejects_an_unknown_preset(tmp_path, capsys):
    from energyaction import cli
    (tmp_path / "models").mkdir()
    assert cli.main(["eval", "--models", str(tmp_path / "models"), "--methods", "joint", "--tasks",
                     "dual_push_buttons", "--physics", "quick"]) == 2
    assert "physics: expected one of default, fast, reference, got 'quick'" in capsys.readouterr().err
