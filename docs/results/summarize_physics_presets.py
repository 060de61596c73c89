"""Physics presets compared on the same models and evaluation episodes: for each experiment folder
given, the evaluated cells of the default preset (eval/seed<s>_n<N>/*.json) and of every other
preset (eval/seed<s>_n<N>/physics-<name>/*.json) are summarised per method: success % (mean ± std
over training seeds of each seed's task average), arm-arm collisions % of episodes, the share of
episodes with the same outcome as under the default preset, and evaluated episodes per minute of
the cells (their "seconds": loading the models + the episodes, one worker each).

    python docs/results/summarize_physics_presets.py runs/physics_presets/A runs/physics_presets/B
"""
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from energyaction import methods


def load_cells(folder: Path):
    """{(preset, method, task, seed): record} of one experiment folder."""
    cells = {}
    for path in sorted(folder.glob("eval/seed*_n*/**/*.json")):
        rel = path.relative_to(folder / "eval").parts
        preset = rel[1][len("physics-"):] if len(rel) == 3 else "default"
        r = json.loads(path.read_text())
        cells[(preset, r["method"], r["task"], r["seed"])] = r
    return cells


def main(folders) -> None:
    print("| eval seeds | method | preset | success % | collisions % | same outcome as default | episodes/min (cells) |")
    print("|---|---|---|---|---|---|---|")
    totals = defaultdict(lambda: [0, 0.0])
    for folder in map(Path, folders):
        cells = load_cells(folder)
        presets = sorted({k[0] for k in cells}, key=lambda p: (p != "default", p))
        names = [m for m in methods.names() if any(k[1] == m for k in cells)]
        for m in names:
            for p in presets:
                keys = [k for k in cells if k[0] == p and k[1] == m]
                seeds = sorted({k[3] for k in keys})
                per_seed = [np.mean([100.0 * cells[k]["successes"] / cells[k]["episodes"] for k in keys if k[3] == s])
                            for s in seeds]
                episodes = sum(cells[k]["episodes"] for k in keys)
                collisions = 100.0 * sum(cells[k]["collisions"] for k in keys) / episodes
                seconds = sum(cells[k]["seconds"] for k in keys)
                same = [a == b for k in keys if ("default",) + k[1:] in cells
                        for a, b in zip(cells[k]["episode_success"], cells[("default",) + k[1:]]["episode_success"])]
                totals[p][0] += episodes
                totals[p][1] += seconds
                print(f"| {folder.name} | {methods.label(m)} | {p} | {np.mean(per_seed):.1f} ± {np.std(per_seed):.1f} "
                      f"({len(seeds)} seeds) | {collisions:.1f} | {100.0 * np.mean(same):.1f} % of {len(same)} | "
                      f"{60.0 * episodes / seconds:.0f} |")
    base = totals.get("default")
    for p, (episodes, seconds) in totals.items():
        ratio = f"; {(episodes / seconds) / (base[0] / base[1]):.2f}x default" if base and p != "default" else ""
        print(f"\n{p}: {episodes} episodes in {seconds:.1f} s of cells = {60.0 * episodes / seconds:.0f} per minute{ratio}")


if __name__ == "__main__":
    main(sys.argv[1:])
