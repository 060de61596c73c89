"""Summary of a 13-task study report (results.json): per demo count and method, the 13-task mean
success (mean ± std over training seeds of each seed's task average), arm-arm collisions, and on
how many tasks some method's 3-seed mean is above 30 %. Success % per task and method is in the
report's table.md. Run: python docs/results/summarize_13_tasks.py docs/results/study_13_tasks_grid3x/results.json"""
import json
import sys
from collections import defaultdict

import numpy as np

from energyaction import methods


def main(path: str) -> None:
    records = json.loads(open(path).read())["records"]
    demos = sorted({r["demos"] for r in records})
    names = [m for m in methods.names() if any(r["method"] == m for r in records)]
    succ = defaultdict(list)      # (method, demos, seed) -> per-task success %
    coll = defaultdict(list)
    per_task = defaultdict(list)  # (method, demos, task) -> per-seed success %
    for r in records:
        s = 100.0 * r["successes"] / r["episodes"]
        succ[(r["method"], r["demos"], r["seed"])].append(s)
        coll[(r["method"], r["demos"], r["seed"])].append(100.0 * r["collisions"] / r["episodes"])
        per_task[(r["method"], r["demos"], r["task"])].append(s)
    tasks = sorted({r["task"] for r in records})
    print("| method | " + " | ".join(f"{n} demos" for n in demos) + " |")
    print("|---|" + "---|" * len(demos))
    for m in names:
        cells = []
        for n in demos:
            seeds = sorted(s for (mm, nn, s) in succ if mm == m and nn == n)
            means = np.array([np.mean(succ[(m, n, s)]) for s in seeds])
            cols = np.array([np.mean(coll[(m, n, s)]) for s in seeds])
            full = all(len(succ[(m, n, s)]) == len(tasks) for s in seeds)
            cells.append(f"{means.mean():.1f} ± {means.std():.1f} (coll. {cols.mean():.1f}; {len(seeds)} seeds"
                         f"{'' if full else ', incomplete'})")
        print(f"| {methods.label(m)} | " + " | ".join(cells) + " |")
    print()
    for n in demos:
        above = [t for t in tasks if max(np.mean(per_task[(m, n, t)]) for m in names if per_task[(m, n, t)]) > 30.0]
        below = [t for t in tasks if t not in above]
        print(f"{n} demos: some method above 30 % on {len(above)} of {len(tasks)} tasks; below: {', '.join(below)}")


if __name__ == "__main__":
    main(sys.argv[1])
