"""Where do the arms touch? Per-decision arm-arm contact diagnosis of closed-loop rollouts.

``python -m energyaction.eval.contacts --models runs/demo/stage2/seed0_n20 --tasks coordinated_push_box
--methods independent,full --episodes 10 --out contacts.json``

Runs the same episodes as evaluation (decision seeds of :func:`energyaction.eval.rollout.decision_seed`)
on tuning seeds (``--eval-seed``, default 7000001: never the seeds of the reported tables) and records,
for every decision: the contact events and steps of the executed segment, whether it ran on straight
TCP lines, the TCP-TCP distance before and at the commanded keypose, and, for a segment with contact
on a Bullet task, the minimum TCP-TCP distance along the executed path and the time of the first
contact (the segment is re-executed from a snapshot with its trajectory recorded; execution is
deterministic, so this replays the same motion). The summary says at which decision index contacts
happen, how far apart the TCPs were commanded to be there, and the commanded hand-capsule
clearance (:func:`energyaction.energy.hand_clearance`, what the hand-clearance term E_ee sees).
"""
from __future__ import annotations

import argparse
import sys
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from .rollout import Actor, decision_seed

#: Trajectory sampling (physics steps) of a re-executed segment with contact.
REPLAY_RECORD_EVERY = 5


def _tcp_distance(keypose: np.ndarray) -> float:
    return float(np.linalg.norm(keypose[:3] - keypose[8:11]))


def _hand_clearance(keypose: np.ndarray) -> float:
    from ..energy import hand_clearance
    return float(hand_clearance(keypose)[0])


def _replay_path(task, snapshot, action: np.ndarray, cartesian: bool) -> Dict[str, float]:
    """Re-execute ``action`` from ``snapshot`` with the trajectory recorded; restores the state after."""
    world = task.world
    after = world.snapshot()
    try:
        world.restore(snapshot)
        options = {**task.keypose_executor_options(cartesian), "record_every": REPLAY_RECORD_EVERY}
        r = world.execute_keyposes(action[None, :], **options)
        path = np.asarray(r.trajectory)
        if path.shape[0] == 0:
            return {}
        return {"path_min_tcp_distance": float(np.linalg.norm(path[:, 1:4] - path[:, 9:12], axis=1).min()),
                "first_contact_time": float(r.first_arm_arm_contact_time)}
    finally:
        world.restore(after)


def contact_rows(make_env: Callable[[], object], actor: Actor, seeds: Sequence[int]) -> List[Dict]:
    """One row per decision of ``actor`` on the episodes ``seeds`` of ``make_env()`` (see the module doc)."""
    env = make_env()
    rows: List[Dict] = []
    try:
        for seed in seeds:
            obs, info = env.reset(seed=int(seed))
            if hasattr(actor, "reset"):
                actor.reset(info)
            task = env.task
            has_world = hasattr(task, "world") and hasattr(task.world, "snapshot")
            for t in range(int(env.max_keyposes)):
                current = np.asarray(task.current_keypose(), dtype=np.float64)
                action = np.asarray(actor.act(obs, decision_seed(int(seed), t)).action, dtype=np.float64)
                cartesian = bool(task.segment_is_cartesian(action))
                snapshot = task.world.snapshot() if has_world else None
                obs, _, terminated, truncated, info = env.step(action)
                report = info.get("report") or {}
                row = {"seed": int(seed), "decision": t, "contacts": int(info.get("arm_contacts", 0)),
                       "contact_steps": int(report.get("arm_contact_steps", 0)), "cartesian": cartesian,
                       "reached": bool(report.get("reached", True)), "tcp_distance_before": _tcp_distance(current),
                       "tcp_distance_commanded": _tcp_distance(action),
                       "hand_clearance_commanded": _hand_clearance(action), "success": bool(info.get("success", False))}
                if row["contacts"] > 0 and has_world:
                    row.update(_replay_path(task, snapshot, action, cartesian))
                rows.append(row)
                if terminated or truncated:
                    break
    finally:
        close = getattr(env, "close", None)
        if close:
            close()
    return rows


def summary(rows: Sequence[Dict]) -> Dict:
    """Episodes with contact, contacts per decision index, median commanded TCP distance of the
    decisions with and without contact, median path minimum over the contact segments."""
    episodes = sorted({r["seed"] for r in rows})
    hit = sorted({r["seed"] for r in rows if r["contacts"] > 0})
    by_decision: Dict[int, int] = {}
    for r in rows:
        if r["contacts"] > 0:
            by_decision[r["decision"]] = by_decision.get(r["decision"], 0) + 1
    with_c = [r["tcp_distance_commanded"] for r in rows if r["contacts"] > 0]
    without = [r["tcp_distance_commanded"] for r in rows if r["contacts"] == 0]
    path = [r["path_min_tcp_distance"] for r in rows if "path_min_tcp_distance" in r]
    clear_c = [r["hand_clearance_commanded"] for r in rows if r["contacts"] > 0]
    clear_n = [r["hand_clearance_commanded"] for r in rows if r["contacts"] == 0]

    def med(v):
        return float(np.median(v)) if v else float("nan")

    return {"episodes": len(episodes), "episodes_with_contact": len(hit),
            "contacts_by_decision": dict(sorted(by_decision.items())),
            "median_commanded_tcp_distance_contact": med(with_c),
            "median_commanded_tcp_distance_no_contact": med(without),
            "median_path_min_tcp_distance_contact": med(path),
            "median_commanded_hand_clearance_contact": med(clear_c),
            "median_commanded_hand_clearance_no_contact": med(clear_n),
            "min_commanded_hand_clearance": float(min(clear_c + clear_n)) if rows else float("nan"),
            "successes": len({r["seed"] for r in rows if r["success"]})}


def markdown(results: Sequence[Dict]) -> str:
    lines = ["| method | task | episodes with contact | successes | contacts by decision index | "
             "commanded TCP distance, contact / none (m) | path min TCP distance at contact (m) | "
             "commanded hand clearance, contact / none / min (m) |",
             "|---|---|---|---|---|---|---|---|"]
    for res in results:
        s = res["summary"]
        by = ", ".join(f"{k}: {v}" for k, v in s["contacts_by_decision"].items()) or "-"
        lines.append(f"| {res['method']} | {res['task']} | {s['episodes_with_contact']}/{s['episodes']} | "
                     f"{s['successes']}/{s['episodes']} | {by} | {s['median_commanded_tcp_distance_contact']:.3f} / "
                     f"{s['median_commanded_tcp_distance_no_contact']:.3f} | {s['median_path_min_tcp_distance_contact']:.3f} | "
                     f"{s['median_commanded_hand_clearance_contact']:.3f} / "
                     f"{s['median_commanded_hand_clearance_no_contact']:.3f} / {s['min_commanded_hand_clearance']:.3f} |")
    return "\n".join(lines)


def diagnose(models_dir: str, tasks: Sequence[str], methods: Sequence[str], episodes: int, eval_seed: int) -> List[Dict]:
    """:func:`contact_rows` and :func:`summary` for every (method, task) over ``models_dir``."""
    from ..envs import make_env
    from .rollout import evaluation_seeds
    from .methods import build_actor
    from ..modelset import ModelSet
    if int(episodes) < 1:
        raise ValueError(f"episodes: expected >= 1, got {episodes}")
    models = ModelSet.load(models_dir)
    out = []
    for method in methods:
        actor = build_actor(method, models)
        for task in tasks:
            rows = contact_rows(lambda: make_env(task), actor, evaluation_seeds(eval_seed, task, episodes))
            out.append({"method": method, "task": task, "summary": summary(rows), "rows": rows})
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m energyaction.eval.contacts", description=__doc__.split("\n\n")[0])
    p.add_argument("--models", required=True)
    p.add_argument("--tasks", required=True)
    p.add_argument("--methods", default="independent,full")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--eval-seed", type=int, default=7_000_001)
    p.add_argument("--out", default=None, help="write the results as JSON here (and a .md beside it)")
    a = p.parse_args(argv)
    from .report import run_table_tool
    return run_table_tool(lambda: diagnose(a.models, [t for t in a.tasks.split(",") if t],
                                           [m for m in a.methods.split(",") if m], a.episodes, a.eval_seed),
                          markdown, a.out)


if __name__ == "__main__":
    sys.exit(main())
