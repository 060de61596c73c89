"""``energyaction train``: run one training stage from the command line.

Stage 1 (pre-train the unimanual policy on unimanual demos)::

    energyaction train --stage 1 --demos a.h5 b.h5 --kind flow --steps 3000 --out runs/uni_flow.pt

Stage 2 (transfer: fine-tune left/right, prior, joint baseline, coordination weights, thresholds)::

    energyaction train --stage 2 --pretrained runs/uni_flow.pt --demos bi1.h5 bi2.h5 --n 20 --out runs/n20

Both resume an interrupted run from its checkpoints (``--no-resume`` starts over).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Optional, Sequence


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--stage", type=int, choices=[1, 2], required=True, help="1: pre-train, 2: transfer")
    p.add_argument("--demos", nargs="+", required=True, help="demonstration files (energyaction collect)")
    p.add_argument("--out", required=True, help="stage 1: checkpoint file; stage 2: output folder")
    p.add_argument("--kind", default="flow", choices=["flow", "ddpm", "ddim"], help="stage 1 policy kind")
    p.add_argument("--pretrained", nargs="+", default=None,
                   help="stage 2: stage-1 checkpoint(s), one per arm kind to fine-tune")
    p.add_argument("--n", type=int, default=None, help="stage 2: demonstrations per task (default: all)")
    p.add_argument("--steps", type=int, default=3000, help="stage 1 steps (default 3000)")
    p.add_argument("--finetune-steps", type=int, default=1000)
    p.add_argument("--prior-steps", type=int, default=1500)
    p.add_argument("--joint-steps", type=int, default=2500)
    p.add_argument("--coord-steps", type=int, default=600)
    p.add_argument("--no-joint", action="store_true", help="stage 2: skip the joint baseline")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--depth", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto", help="auto (CUDA when available, else CPU) | cpu | cuda")
    p.add_argument("--no-resume", action="store_true", help="ignore existing checkpoints")
    p.add_argument("--no-progress", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from .. import tasks
    from ..policies.features import ObservationLayout
    from .data import first_demos_per_task, load_samples
    from .loop import TrainConfig
    samples = load_samples(args.demos)
    layout = ObservationLayout.from_observation(samples, num_tasks=len(tasks.names()))
    fields = {"network": {"hidden": args.hidden, "depth": args.depth}, "init_seed": args.seed}
    if args.stage == 1:
        from .stages import pretrain_unimanual
        out = Path(args.out)
        if args.no_resume and out.exists():
            out.unlink()
        cfg = TrainConfig(steps=args.steps, batch_size=args.batch_size, lr=args.lr, seed=args.seed, device=args.device,
                          progress=not args.no_progress, desc=f"pretrain {args.kind}")
        tp = pretrain_unimanual(samples, layout, args.kind, fields, cfg, checkpoint=out)
        print(json.dumps({"checkpoint": str(out), "rows": int(len(samples["target"])), "step": tp.result.step,
                          "final_loss": tp.result.final_loss, "seconds": tp.result.seconds}))
        return 0
    if not args.pretrained:
        raise ValueError("--pretrained: stage 2 needs the stage-1 checkpoint(s)")
    from ..policies.trained import load_policy
    from .transfer import Stage2Config, run_stage2
    from .coordination import CoordinationTrainConfig
    pretrained = {}
    for path in args.pretrained:
        tp = load_policy(path)
        pretrained[tp.policy.kind] = tp
    if args.n is not None:
        samples = first_demos_per_task(samples, args.n)
    out = Path(args.out)
    if args.no_resume and out.exists():
        shutil.rmtree(out)
    kinds = tuple(pretrained)
    cfg = Stage2Config(finetune_steps=args.finetune_steps, prior_steps=args.prior_steps, joint_steps=args.joint_steps,
                       batch_size=args.batch_size, lr=args.lr, seed=args.seed, device=args.device,
                       progress=not args.no_progress, arm_kinds=kinds, joint_kind=kinds[0], joint=not args.no_joint,
                       policy_fields=fields, coord=CoordinationTrainConfig(steps=args.coord_steps, seed=args.seed))
    summary = run_stage2(pretrained, samples, layout, out, cfg)
    print(json.dumps({k: v for k, v in summary.items() if k != "config"}, indent=1))
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = add_arguments(argparse.ArgumentParser(prog="energyaction train", description=__doc__.split("\n")[0],
                                              epilog=__doc__.split("\n", 1)[1],
                                              formatter_class=argparse.RawDescriptionHelpFormatter))
    return run(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
