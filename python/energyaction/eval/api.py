"""One call from Python to evaluate trained stage-2 models in closed loop.

    from energyaction.eval import evaluate
    summary = evaluate("runs/n20", methods=["full[ddpm+flow]"], tasks=["coordinated_lift_ball"], episodes=25)
    print(summary["markdown"])

Each method loads the models its name says (:meth:`ModelSet.for_method`: ``full[ddpm+flow]`` is
a DDPM left arm composed with a flow right arm), samples each arm kind with its own sampler and
step count (:mod:`energyaction.eval.methods`) and runs the same evaluation episodes as
``energyaction eval`` (which calls this function).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence
from ..defaults import GAMMA_MAX

STAGE2_SUMMARY = "stage2.json"


def models_metadata(models_dir) -> Dict:
    """``stage2.json`` of a stage-2 folder ({} when absent): ``demos_per_task`` ({task: N}) and
    ``config`` (the Stage2Config, its ``seed`` included)."""
    path = Path(models_dir) / STAGE2_SUMMARY
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise OSError(f"{path}: unreadable stage-2 summary ({e})") from None


def demos_label(models_dir, task: str, demos: Optional[int] = None) -> int:
    """Demonstrations per task the models saw: ``demos`` when given, else the folder's
    ``stage2.json`` ``demos_per_task[task]`` (ValueError naming ``demos`` when neither says)."""
    if demos is not None:
        return int(demos)
    per_task = models_metadata(models_dir).get("demos_per_task") or {}
    if task not in per_task:
        raise ValueError(f"demos: {Path(models_dir) / STAGE2_SUMMARY} records no demonstration count for task "
                         f"{task!r} (it has {sorted(per_task) or 'none'}); pass demos= (eval --demos N)")
    return int(per_task[task])


def seed_label(models_dir, seed: Optional[int] = None) -> int:
    """Training seed of the models: ``seed`` when given, else ``stage2.json`` ``config.seed`` (else 0)."""
    if seed is not None:
        return int(seed)
    return int((models_metadata(models_dir).get("config") or {}).get("seed", 0))


def evaluate(models_dir, methods: Sequence[str], tasks: Sequence[str], episodes: int = 25, *, kind: str = "flow",
             eval_seed: int = 1_000_003, steps: Optional[int] = None, gamma_max: Optional[float] = GAMMA_MAX,
             k_max: Optional[int] = None, learned_weights: bool = True, ee_weight: Optional[float] = None,
             k_min: Optional[int] = None, prior_until: Optional[float] = None,
             coordination: Optional[Mapping[str, float]] = None, max_keyposes: Optional[int] = None,
             physics: str = "default", demos: Optional[int] = None, seed: Optional[int] = None, out=None,
             progress: bool = False, title: str = "energyaction eval") -> Dict:
    """Evaluate ``methods`` (in this order) on ``tasks``; returns the report summary (``rows``,
    ``markdown``, ...) with ``records`` added, and writes the report into ``out`` when given
    (one JSON record per (method, task) too).

    kind: arm kind of the methods without kinds in their name; physics: physics preset of the
    episodes (``sim.PHYSICS_PRESETS``); demos / seed: table labels (default: the folder's
    ``stage2.json``); the other options are :class:`MethodOptions`'."""
    from ..envs import make_env
    from ..methods import check_method
    from .rollout import evaluation_seeds
    from .methods import FLOW_STEPS, MethodOptions, build_actor
    from ..modelset import ModelSet
    from ..data import atomic_write
    from .report import summarize, average_over_tasks, markdown_table, write_report
    from .rollout import evaluate_actor, record_from_episodes

    methods = [check_method(m) for m in methods]
    tasks = list(tasks)
    if not methods:
        raise ValueError("methods: expected at least one method")
    if not tasks:
        raise ValueError("tasks: expected at least one bimanual task")
    if int(episodes) < 1:
        raise ValueError(f"episodes: expected >= 1, got {episodes}")
    from ..sim import physics_preset
    physics_preset(physics)  # a clear error before any model is loaded
    labels = {t: demos_label(models_dir, t, demos) for t in tasks}
    train_seed = seed_label(models_dir, seed)
    options = MethodOptions(steps=steps, gamma_max=gamma_max, k_max=FLOW_STEPS["composed"] if k_max is None else k_max,
                            learned_weights=learned_weights, **{k: v for k, v in (
                                ("ee_weight", ee_weight), ("k_min", k_min), ("prior_until", prior_until)) if v is not None})
    coordination = dict(coordination or {})
    records = []
    for method in methods:
        models = ModelSet.for_method(models_dir, method, kind, coordination=coordination)
        actor = build_actor(method, models, options)
        for task in tasks:
            eps = evaluate_actor(lambda: make_env(task, max_keyposes=max_keyposes, physics=physics), actor,
                                 evaluation_seeds(eval_seed, task, episodes), progress=progress,
                                 desc=f"{method} {task}")
            rec = record_from_episodes(method, task, labels[task], train_seed, eps)
            if out is not None:
                atomic_write(Path(out) / f"{method}__{task}.json", json.dumps(rec))
            records.append(rec)
    if out is not None:
        meta = {"models": str(models_dir), "coordination": coordination, "steps": steps, "gamma_max": gamma_max,
                "methods": methods, "physics": physics}
        summary = dict(write_report(records, out, meta=meta, title=title, method_order=methods))
    else:
        rows = summarize(records, methods)
        summary = {"rows": rows, "markdown": markdown_table(rows, average_over_tasks(rows, records, methods))}
    summary["records"] = records
    return summary
