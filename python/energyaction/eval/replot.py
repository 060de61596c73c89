"""``python -m energyaction.eval.replot FOLDER...``: redraw the plots of written report folders
(``success_vs_demos.png``, ``denoising_steps.png``) from their ``results.json`` with the current
figure style (:func:`energyaction.eval.report.replot`)."""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from .report import replot


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m energyaction.eval.replot", description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="+", help="report folders holding results.json")
    args = p.parse_args(argv)
    try:
        for f in args.folders:
            for path in replot(f):
                print(f"wrote {path}")
    except (OSError, ValueError) as e:
        print(f"replot: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
