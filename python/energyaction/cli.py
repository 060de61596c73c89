"""Command line: ``energyaction <command>`` (or ``python -m energyaction.cli <command>``)."""
from __future__ import annotations

import argparse
import sys
from typing import List, Optional


def _int_at_least(minimum: int, what: str):
    """argparse type: an integer >= ``minimum`` (``what`` names it in the error)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {value}")
        return value
    return parse


_positive_int = _int_at_least(1, "positive")
_non_negative_int = _int_at_least(0, "non-negative")


def _cmd_demo_analytic(args: argparse.Namespace) -> int:
    """``energyaction demo-analytic``: the analytic 2-D composition demo (``make demo`` runs ``demo``)."""
    from . import demo_analytic

    demo_analytic.run(num_samples=args.samples, flow_steps=args.flow_steps, ddim_steps=args.ddim_steps,
                      seed=args.seed, out_dir=args.out, make_plot=not args.no_plot)
    return 0


def version_string() -> str:
    """``energyaction X.Y.Z (core X.Y.Z, EGL cameras on|off, Python X.Y)`` for ``--version``."""
    import platform

    from . import __version__, _core
    return (f"energyaction {__version__} (core {_core.__version__}, EGL cameras {'on' if _core.with_egl else 'off'}, "
            f"Python {platform.python_version()})")


def _config_defaults(argv: Optional[List[str]]):
    """The ExperimentConfig of ``energyaction experiment --config FILE`` (None without one): the
    file's values become the flags' defaults, so flags given on the command line override them."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "experiment" not in argv:
        return None
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--config", default=None)
    known, _ = pre.parse_known_args(argv[argv.index("experiment") + 1:])
    if known.config is None:
        return None
    from .experiment import load_experiment_config
    return load_experiment_config(known.config)


def build_parser(argv: Optional[List[str]] = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="energyaction",
                                     description="EnergyAction research sandbox: compose unimanual policies into "
                                                 "bimanual ones with energy-based models.")
    parser.add_argument("--version", action="version", version=version_string(),
                        help="print the package version (and the compiled core's) and exit")
    sub = parser.add_subparsers(dest="command", metavar="command")
    sub.required = True
    analytic = sub.add_parser("demo-analytic", help="analytic composition demo (two 2-D Gaussian arms + coupling prior)",
                          description="Compose two 2-D Gaussian arm fields with a coupling prior, sample with flow "
                                      "Euler, DDIM and a mixed flow + diffusion pair, print the statistics against "
                                      "the closed-form product and write <out>/composition.png.")
    analytic.add_argument("--samples", type=_positive_int, default=20000, help="number of samples (default 20000)")
    analytic.add_argument("--flow-steps", type=_positive_int, default=200, help="flow Euler steps (default 200)")
    analytic.add_argument("--ddim-steps", type=_positive_int, default=300, help="DDIM steps (default 300, <= 1000)")
    analytic.add_argument("--seed", type=_non_negative_int, default=0, help="seed of the initial noise (default 0)")
    analytic.add_argument("--out", default="runs/demo", help="output directory (default runs/demo)")
    analytic.add_argument("--no-plot", action="store_true", help="skip the PNG")
    analytic.set_defaults(func=_cmd_demo_analytic)
    from . import collect as collect_mod
    collect = sub.add_parser("collect", help="expert demonstrations of a task to HDF5 (resumable)",
                             description=(collect_mod.__doc__ or "").split("\n\n")[0])
    collect_mod.add_arguments(collect)
    collect.set_defaults(func=collect_mod.run_from_args)
    _add_learning_commands(sub, _config_defaults(argv))
    _add_viewer_commands(sub)
    return parser


def _add_viewer_commands(sub) -> None:
    """record (episode videos) and view (live web viewer): energyaction.viewer.commands."""
    import argparse as _argparse

    from .viewer import commands as viewer_commands
    doc = viewer_commands.__doc__ or ""
    for name, add, run, help_text in (
            ("record", viewer_commands.add_record_arguments, viewer_commands.run_record,
             "record one episode (expert or a trained method) as MP4/GIF with intermediate physics frames"),
            ("view", viewer_commands.add_view_arguments, viewer_commands.run_view,
             "live web viewer (viser) of an episode, its decisions and energies (127.0.0.1 by default)")):
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=doc.split("\n\n", 1)[1],
                           formatter_class=_argparse.RawDescriptionHelpFormatter)
        add(p)
        p.set_defaults(func=run)


def _add_learning_commands(sub, experiment_defaults=None) -> None:
    """demo (main job), train, eval, experiment: energyaction.{demo,train,eval,experiment}."""
    import argparse as _argparse

    from . import demo as demo_mod
    from . import experiment as experiment_mod
    from . import export as export_mod
    from .eval import commands as eval_commands
    from .train import commands as train_commands

    for name, mod, help_text in (
            ("demo", demo_mod, "main job: collect, pre-train, transfer to 3 bimanual tasks, evaluate, report"),
            ("train", train_commands, "one training stage (1: pre-train unimanual, 2: transfer)"),
            ("eval", eval_commands, "closed-loop evaluation of trained stage-2 models"),
            ("experiment", experiment_mod, "paper-style study over tasks x demos x seeds (resumable, parallel)"),
            ("export", export_mod, "demonstrations to another dataset format (LeRobot)")):
        doc = mod.__doc__ or ""
        p = sub.add_parser(name, help=help_text, description=doc.split("\n\n")[0],
                           epilog=doc.split("\n\n", 1)[1] if "\n\n" in doc else None,
                           formatter_class=_argparse.RawDescriptionHelpFormatter)
        if mod is experiment_mod:
            p.add_argument("--config", default=None, metavar="FILE",
                           help="experiment config file (.toml, or .yaml with PyYAML): ExperimentConfig fields; "
                                "flags given here override it (energyaction.config)")
            mod.add_arguments(p, defaults=experiment_defaults)
            p.set_defaults(config_base=experiment_defaults)
        else:
            mod.add_arguments(p)
        p.set_defaults(func=mod.run)


def _error_line(exc: BaseException) -> str:
    """One line for the CLI error contract (README "Errors"): the message, flattened."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, (ValueError, OSError)) else f"{type(exc).__name__}: {text}"


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point; returns the exit status. Errors (README "Errors") are one
    ``energyaction <command>: error: ...`` line on stderr, never a traceback: exit status 2 for
    bad arguments and bad files (ValueError), 1 for I/O failures (OSError) and anything else
    (``ENERGYACTION_TRACEBACK=1`` re-raises for debugging)."""
    import os

    try:
        parser = build_parser(argv)
    except (ValueError, OSError) as exc:   # e.g. an unreadable or invalid --config file
        print(f"energyaction: error: {_error_line(exc)}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"energyaction {args.command}: error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the error contract: one line, no traceback
        if os.environ.get("ENERGYACTION_TRACEBACK"):
            raise
        print(f"energyaction {args.command}: error: {_error_line(exc)}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1


if __name__ == "__main__":
    sys.exit(main())
