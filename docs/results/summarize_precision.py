"""How precise is a 25-episode cell? A study evaluated with more episodes per task and seed
(the evaluation seeds are a prefix-stable stream: the first 25 are the main table's) summarised
per demo count and method: success % (mean ± std over training seeds of each seed's task average)
over all episodes, over the first 25 (the main table's protocol) and over the rest, the paired
difference to the joint policy over all episodes with two standard errors: over episodes (the
same task seeds for both methods; SE of the mean per-episode difference over seeds x tasks x
episodes: the precision for these trained models) and over training seeds (the per-seed
differences of the task averages; SE = std / sqrt(seeds): what another training run may give),
the per-seed differences themselves, and the share of episodes with an arm-arm collision.

    python docs/results/summarize_precision.py runs/precision/results.json
"""
import json
import sys
from collections import defaultdict

import numpy as np

from energyaction import methods


def main(path: str, first: int = 25) -> None:
    records = json.loads(open(path).read())["records"]
    outcome = defaultdict(dict)  # (method, demos) -> {(seed, task): success array}
    collided = defaultdict(lambda: [0, 0])  # (method, demos) -> [episodes with arm-arm contact, episodes]
    for r in records:
        outcome[(r["method"], r["demos"])][(r["seed"], r["task"])] = np.asarray(r["episode_success"], float)
        collided[(r["method"], r["demos"])][0] += r["collisions"]
        collided[(r["method"], r["demos"])][1] += r["episodes"]
    demos = sorted({r["demos"] for r in records})
    names = [m for m in methods.names() if any(r["method"] == m for r in records)]
    n_ep = {len(v) for cells in outcome.values() for v in cells.values()}
    print(f"episodes per task and seed: {sorted(n_ep)}; training seeds: {sorted({r['seed'] for r in records})}")
    print()
    print(f"| demos | method | all episodes | first {first} | the rest | - joint (all; ± SE episodes; ± SE seeds) | "
          "per-seed - joint | arm-arm collisions (all) |")
    print("|---|---|---|---|---|---|---|---|")

    def per_seed(cells, sl):
        seeds = sorted({s for s, _ in cells})
        return np.array([np.mean([100.0 * cells[(s, t)][sl].mean() for (ss, t) in cells if ss == s]) for s in seeds])

    for n in demos:
        for m in names:
            cells = outcome[(m, n)]
            cols = []
            for sl in (slice(None), slice(0, first), slice(first, None)):
                v = per_seed(cells, sl)
                cols.append(f"{v.mean():.1f} ± {v.std():.1f}")
            diff = per_seed_diff = ""
            if m != "joint" and ("joint", n) in outcome:
                ref = outcome[("joint", n)]
                d = np.concatenate([cells[k] - ref[k] for k in sorted(cells) if k in ref])
                seeds_d = per_seed(cells, slice(None)) - per_seed(ref, slice(None))
                se_seeds = seeds_d.std(ddof=1) / np.sqrt(len(seeds_d)) if len(seeds_d) > 1 else float("nan")
                diff = f"{100 * d.mean():+.1f} ± {100 * d.std(ddof=1) / np.sqrt(len(d)):.1f} ± {se_seeds:.1f}"
                per_seed_diff = " / ".join(f"{v:+.1f}" for v in seeds_d)
            c, e = collided[(m, n)]
            print(f"| {n} | {methods.label(m)} | " + " | ".join(cols) + f" | {diff} | {per_seed_diff} | "
                  f"{100 * c / e:.1f} % ({c} of {e}) |")


if __name__ == "__main__":
    main(sys.argv[1])
