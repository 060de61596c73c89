"""``energyaction record`` and ``energyaction view``: episode videos and the live web viewer.

record: runs one episode (the scripted expert, or a method over trained stage-2 models) and writes
an MP4 or GIF with frames rendered during keypose execution at a steady rate, from one named
camera or a tiled view of all six.

    energyaction record --task dual_push_buttons --method expert --out ep.mp4
    energyaction record --task coordinated_lift_ball --method full --models runs/demo/stage2/seed0_n20 \\
        --out ep.gif --camera tiled --fps 15 --seed 3

view: serves the live viewer (viser) on http://127.0.0.1:PORT/ until Ctrl-C; without --models the
arms are untrained and the expert drives the episode.

    energyaction view --task dual_push_buttons --models runs/demo/stage2/seed0_n20 --port 8080
"""
from __future__ import annotations

import argparse
import sys
import time


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _non_negative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return v


def _kinds(text: str):
    parts = text.split("+")
    if len(parts) != 2 or any(p not in ("flow", "ddpm", "ddim") for p in parts):
        raise argparse.ArgumentTypeError(f"expected LEFT+RIGHT kinds of flow, ddpm, ddim (e.g. flow+ddpm), got {text!r}")
    return tuple(parts)


def add_record_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--task", required=True, help="Bullet task name (energyaction.tasks.names())")
    p.add_argument("--method", default="expert", help="expert (default, no models) or an evaluation method "
                   "(joint, independent, full, full_alg1, full[ddpm+flow], ...)")
    p.add_argument("--models", default=None, help="stage-2 models folder (needed unless --method expert)")
    p.add_argument("--kinds", type=_kinds, default=("flow", "flow"), help="arm kinds LEFT+RIGHT (default flow+flow)")
    p.add_argument("--out", required=True, help="output video, .mp4 or .gif")
    p.add_argument("--camera", default="front", help="camera name (front, overhead, left_shoulder, right_shoulder, "
                   "wrist_left, wrist_right) or 'tiled' (default front)")
    p.add_argument("--fps", type=_positive_float, default=30.0, help="frames per simulated second (default 30)")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="task seed of the episode (default 0)")
    p.add_argument("--size", default="320x240", help="WIDTHxHEIGHT of each camera image (default 320x240)")
    return p


def _size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"size: expected WIDTHxHEIGHT (e.g. 320x240), got {text!r}") from None
    return w, h


def run_record(args: argparse.Namespace) -> int:
    from .recording import record_episode
    w, h = _size(args.size)
    t0 = time.perf_counter()
    try:
        res = record_episode(args.task, args.out, method=args.method, models=args.models, kinds=args.kinds,
                             camera=args.camera, fps=args.fps, seed=args.seed, width=w, height=h)
    except OSError as e:
        print(f"energyaction record: error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {res.path}: {res.num_frames} frames at {res.fps:g} fps ({res.duration:.2f} s simulated, "
          f"{res.keyposes} keyposes, {'success' if res.success else 'no success'}) in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def add_view_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--task", default="dual_push_buttons", help="Bullet task name (default dual_push_buttons)")
    p.add_argument("--models", default=None, help="stage-2 models folder (default: untrained arms, expert drives)")
    p.add_argument("--seed", type=_non_negative_int, default=0, help="first episode seed (default 0)")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1; the viewer has "
                   "no authentication, so anything else exposes it to the network)")
    p.add_argument("--port", type=_non_negative_int, default=8080, help="TCP port (default 8080; 0 = a free one)")
    p.add_argument("--method", default="full", help="initial method (full, ecompose, independent, joint)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = simulated real time (default 1)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)")
    return p


def run_view(args: argparse.Namespace) -> int:
    from .server import Viewer
    from .session import DecisionSettings
    if args.port > 65535:
        raise ValueError(f"port: expected an integer in [0, 65535], got {args.port}")
    try:
        v = Viewer(args.task, args.models, seed=args.seed, host=args.host, port=args.port, speed=args.speed,
                   settings=DecisionSettings(method=args.method))
    except OSError as e:
        print(f"energyaction view: error: {e}", file=sys.stderr)
        return 1
    print(f"energyaction viewer: {v.url} (Ctrl-C to stop)", flush=True)
    try:
        end = None if args.duration is None else time.monotonic() + float(args.duration)
        while end is None or time.monotonic() < end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        v.close()
    return 0


def main(argv=None) -> int:
    p = add_record_arguments(argparse.ArgumentParser(prog="energyaction record"))
    return run_record(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
