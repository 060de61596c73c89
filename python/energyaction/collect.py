"""Collect expert demonstrations into an HDF5 file (``energyaction collect``).

Episode k of a run uses the seed :func:`episode_seed` (S, k), so a run is reproducible and
resumable. Attempts are made for k = 0, 1, 2, ... until ``episodes`` successful demonstrations are
kept (failed expert runs are dropped and counted in the success rate), or ``max_attempts`` is hit.

Resume: while running, every successful episode is written atomically to its own file in
``<out>.parts/`` and a checkpoint ``attempts.json`` (atomic too) records every attempted index and
its outcome. An interrupted run started again with the same arguments skips the attempted indices
and continues; when done the episodes are merged in index order into ``<out>`` (atomically) and the
parts directory is removed. No episode is duplicated or lost whatever the moment of interruption.

Command line::

    energyaction collect --task push_button --episodes 20 --seed 0 --out demos.h5 [--cameras front,overhead]
    python -m energyaction.collect ...   (same arguments)
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from .data import DemoReader, DemoWriter, Episode, atomic_write_text
from .errors import FileFormatError
from .tasks.scene_task import CAMERAS

__all__ = ["CAMERAS", "episode_seed", "record_episode", "collect", "CollectResult", "add_arguments", "main"]

_PARTS_VERSION = 1


def episode_seed(seed: int, index: int) -> int:
    """Seed of episode ``index`` of a run with seed ``seed`` (independent streams, 0 <= value < 2**31)."""
    if seed < 0 or index < 0:
        raise ValueError(f"seed, index: expected non-negative ints, got {seed}, {index}")
    state = np.random.SeedSequence([int(seed), int(index)]).generate_state(1, dtype=np.uint32)[0]
    return int(state) & 0x7FFFFFFF


def record_episode(task, seed: int, cameras: Sequence[str] = (), image_size: int = 128,
                   variation: Optional[int] = None) -> Episode:
    """Reset ``task`` at ``seed``, run its expert, return the episode (``success`` set by the
    task's predicate). Observations are taken at each keyframe, before the keypose is executed."""
    task.reset(seed, variation=variation)
    obs_steps: List[Dict[str, np.ndarray]] = []
    actions, histories, reports = [], [], []
    for step in task.expert():
        if len(actions) >= 4 * task.max_keyposes:
            raise RuntimeError(f"{task.name}: expert produced more than {4 * task.max_keyposes} keyposes")
        obs = task.observation()
        if cameras:
            obs.update(task.render(cameras, image_size))
        obs_steps.append(obs)
        histories.append(task.history)
        actions.append(step.action)
        reports.append(task.step(step.action, cartesian=step.cartesian))
    if not actions:
        raise RuntimeError(f"{task.name}: the expert produced no keypose")
    obs = {k: np.stack([o[k] for o in obs_steps]) for k in obs_steps[0]}
    info = {}
    for key, value in reports[0].items():
        if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)) and all(key in r for r in reports):
            info[key] = np.asarray([r[key] for r in reports])
    return Episode(obs=obs, actions=np.stack(actions), history=np.stack(histories), task=task.name, seed=int(seed),
                   variation=int(task.variation), arm=task.arm, instruction=task.instruction,
                   success=bool(task.success()), info=info)


@dataclass
class CollectResult:
    """Outcome of :func:`collect`: kept episodes, attempts, expert success rate (kept / attempts),
    wall time of this call (s) and the episode rate (attempted episodes per minute of this call)."""

    path: str
    episodes: int
    attempts: int
    success_rate: float
    seconds: float
    episodes_per_minute: float
    resumed_attempts: int = 0
    errors: Dict[int, str] = field(default_factory=dict)


def _run_config(task_name, episodes, seed, cameras, image_size, arm, variation, task_kwargs) -> Dict:
    return {"parts_version": _PARTS_VERSION, "task": task_name, "episodes": int(episodes), "seed": int(seed),
            "cameras": list(cameras), "image_size": int(image_size), "arm": arm, "variation": variation,
            "task_kwargs": dict(task_kwargs or {})}


def collect(task: str, episodes: int, seed: int, out: str, *, cameras: Sequence[str] = (), image_size: int = 128,
            arm: Optional[str] = None, variation: Optional[int] = None, max_attempts: Optional[int] = None,
            overwrite: bool = False, progress: bool = True, task_kwargs: Optional[Dict] = None) -> CollectResult:
    """Run the expert of ``task`` until ``episodes`` successful demonstrations are kept; write ``out``.

    Args:
        task: registered task name.
        episodes: number of successful demonstrations to keep (>= 1).
        seed: run seed S; attempt k uses ``episode_seed(S, k)``.
        out: destination HDF5 file (written atomically when the run completes).
        cameras: camera names (subset of CAMERAS) to render at every keyframe (needs EGL).
        image_size: square image resolution (pixels).
        arm: unimanual tasks: "left"/"right"/None (None: drawn per episode from its seed).
        variation: fixed variation index (None: drawn per episode).
        max_attempts: attempt cap (default 2 * episodes + 10); when hit with too few successes the
            parts are kept (a rerun with a larger cap resumes) and RuntimeError is raised.
        overwrite: replace an existing ``out``.
        progress: show a tqdm progress bar.
        task_kwargs: extra keyword arguments for ``tasks.make``.

    Returns:
        CollectResult.
    """
    from . import tasks as task_registry

    if not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes: expected an int >= 1, got {episodes!r}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative int, got {seed!r}")
    cameras = list(cameras)
    unknown = [c for c in cameras if c not in CAMERAS]
    if unknown:
        raise ValueError(f"cameras: unknown camera(s) {unknown}; valid: {', '.join(CAMERAS)}")
    if image_size < 16:
        raise ValueError(f"image_size: expected >= 16 pixels, got {image_size}")
    max_attempts = 2 * episodes + 10 if max_attempts is None else int(max_attempts)
    if max_attempts < episodes:
        raise ValueError(f"max_attempts: expected >= episodes ({episodes}), got {max_attempts}")
    task_registry.task_class(task)  # clear error for unknown names before touching the disk
    out = os.fspath(out)
    parts = out + ".parts"
    config = _run_config(task, episodes, seed, cameras, image_size, arm, variation, task_kwargs)

    if os.path.exists(out) and not os.path.isdir(parts) and not overwrite:
        raise FileExistsError(f"out: {out} exists (pass --overwrite / overwrite=True to replace it)")
    if os.path.isdir(parts):
        try:
            with open(os.path.join(parts, "run.json")) as f:
                previous = json.load(f)
        except (OSError, ValueError) as e:
            raise FileFormatError(f"{os.path.join(parts, 'run.json')}: unreadable resume checkpoint ({e}); "
                                  f"delete {parts} to start over") from None
        if previous != config:
            diff = {k: (previous.get(k), v) for k, v in config.items() if previous.get(k) != v}
            raise ValueError(f"{parts}: belongs to a different run (differences as (checkpoint, now): {diff}); "
                             f"use the same arguments to resume it, or delete it to start over")
    else:
        os.makedirs(parts)
        atomic_write_text(os.path.join(parts, "run.json"), json.dumps(config, indent=1, sort_keys=True))

    attempts_path = os.path.join(parts, "attempts.json")
    attempts: Dict[int, Dict] = {}
    if os.path.exists(attempts_path):
        try:
            with open(attempts_path) as f:
                attempts = {int(k): dict(v) for k, v in json.load(f).items()}
            if not all(isinstance(v.get("success"), bool) for v in attempts.values()):
                raise ValueError("an entry lacks a boolean 'success'")
        except (ValueError, TypeError, AttributeError) as e:
            raise FileFormatError(f"{attempts_path}: unreadable resume checkpoint ({e}); delete {parts} to "
                                  f"start over") from None
    # An episode file written just before an interruption that hit before the checkpoint update.
    for name in os.listdir(parts):
        if name.startswith("episode_") and name.endswith(".h5"):
            attempts.setdefault(int(name[len("episode_"):-3]), {"success": True})
    for k, entry in attempts.items():
        if entry["success"] and not os.path.exists(_episode_path(parts, k)):
            raise ValueError(f"{parts}: checkpoint lists episode {k} as kept but its file is missing; "
                             f"delete the directory to start over")
    resumed = len(attempts)

    def kept() -> List[int]:
        return sorted(k for k, v in attempts.items() if v["success"])

    t0 = time.perf_counter()
    ran = 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=episodes, initial=min(len(kept()), episodes), desc=f"collect {task}", unit="demo",
                   dynamic_ncols=True, file=sys.stderr)
    try:
        task_obj = None
        index = 0
        while len(kept()) < episodes and len(attempts) < max_attempts:
            if index in attempts:
                index += 1
                continue
            s = episode_seed(seed, index)
            if task_obj is None:
                task_obj = task_registry.make(task, seed=s, arm=arm, variation=variation, **(task_kwargs or {}))
                if cameras:  # configuration problems (no EGL, no cameras) fail here, not as expert failures
                    task_obj.render(cameras, image_size)
            try:
                episode = record_episode(task_obj, s, cameras, image_size, variation)
                error = None
            except (RuntimeError, ValueError) as e:
                episode, error = None, f"{type(e).__name__}: {e}"
            ran += 1
            entry = {"seed": s, "success": bool(episode is not None and episode.success)}
            if error:
                entry["error"] = error
            if entry["success"]:
                with DemoWriter(_episode_path(parts, index), overwrite=True) as w:
                    w.add(episode)
            attempts[index] = entry
            atomic_write_text(attempts_path, json.dumps({str(k): v for k, v in sorted(attempts.items())}))
            if bar is not None:
                n = len(attempts)
                bar.set_postfix(success=f"{len(kept())}/{n}", refresh=False)
                if entry["success"]:
                    bar.update(1)
            index += 1
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    keep = kept()
    n_attempts = len(attempts)
    errors = {k: v["error"] for k, v in attempts.items() if "error" in v}
    if len(keep) < episodes:
        raise RuntimeError(f"{task}: only {len(keep)} of {n_attempts} expert episodes succeeded "
                           f"({len(keep) / max(n_attempts, 1):.0%}); needed {episodes}. Parts kept in {parts}; "
                           f"rerun with a larger --max-attempts to resume."
                           + (f" First error: {next(iter(errors.values()))}" if errors else ""))
    keep = keep[:episodes]
    attrs = {"collect": {**config, "attempts": n_attempts, "success_rate": len(keep) / n_attempts},
             "task_names": task_registry.names()}
    with DemoWriter(out, overwrite=True, attrs=attrs) as writer:
        for k in keep:
            with DemoReader(_episode_path(parts, k)) as r:
                writer.add(r.episode(0))
    shutil.rmtree(parts)
    return CollectResult(path=out, episodes=len(keep), attempts=n_attempts, success_rate=len(keep) / n_attempts,
                         seconds=seconds, episodes_per_minute=60.0 * ran / seconds if seconds > 0 else 0.0,
                         resumed_attempts=resumed, errors=errors)


def _episode_path(parts: str, index: int) -> str:
    return os.path.join(parts, f"episode_{index:06d}.h5")


# ----------------------------------------------------------------------------- command line

def _camera_list(text: str) -> List[str]:
    if text in ("", "none"):
        return []
    if text == "all":
        return list(CAMERAS)
    return [c.strip() for c in text.split(",") if c.strip()]


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``collect`` arguments to ``parser`` (used by ``energyaction collect``)."""
    parser.add_argument("--task", required=True, help="registered task name (energyaction.tasks.names())")
    parser.add_argument("--episodes", type=int, required=True, help="successful demonstrations to keep")
    parser.add_argument("--seed", type=int, default=0, help="run seed S (episode k uses episode_seed(S, k))")
    parser.add_argument("--out", required=True, help="output HDF5 file")
    parser.add_argument("--cameras", type=_camera_list, default=[],
                        help=f"comma-separated cameras ({','.join(CAMERAS)}), 'all' or 'none' (default)")
    parser.add_argument("--image-size", type=int, default=128, help="square image resolution (pixels)")
    parser.add_argument("--arm", choices=["left", "right"], default=None,
                        help="unimanual tasks: fix the arm (default: drawn per episode)")
    parser.add_argument("--variation", type=int, default=None, help="fix the variation (default: drawn)")
    parser.add_argument("--max-attempts", type=int, default=None, help="attempt cap (default 2N + 10)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def run_from_args(args: argparse.Namespace) -> int:
    """Run a collection from parsed arguments; prints the summary. Exit status 1 when the run cannot
    finish (too many expert failures: rerun to resume; output exists without --overwrite)."""
    try:
        result = collect(args.task, args.episodes, args.seed, args.out, cameras=args.cameras,
                         image_size=args.image_size, arm=args.arm, variation=args.variation,
                         max_attempts=args.max_attempts, overwrite=args.overwrite, progress=not args.no_progress)
    except (RuntimeError, OSError) as error:  # FileExistsError, disk full, read-only folder: one line
        print(f"energyaction collect: error: {' '.join(str(error).split())}", file=sys.stderr)
        return 1
    print(f"{args.task}: kept {result.episodes} demos of {result.attempts} attempts "
          f"(expert success rate {result.success_rate:.1%}); {result.episodes_per_minute:.1f} episodes/min "
          f"({'cameras ' + ','.join(args.cameras) if args.cameras else 'no cameras'}) -> {result.path}")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = add_arguments(argparse.ArgumentParser(prog="energyaction collect", description=__doc__.split("\n")[0]))
    return run_from_args(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
