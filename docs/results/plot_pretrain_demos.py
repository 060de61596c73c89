"""Pre-training budget plot: success at 20 bimanual demos (mean ± std over 3 training seeds, average
of the 3 demo tasks) against unimanual demonstrations per pre-training task, from the committed
reports pretrain_demos/p<P>/results.json (run_pretrain_demos.sh). Prints the table (success and
arm-arm collisions, %) and writes pretrain_demos/success_vs_pretrain_demos.png.
Run: python docs/results/plot_pretrain_demos.py"""
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from energyaction import methods

HERE = Path(__file__).resolve().parent / "pretrain_demos"
METHODS = ("joint", "independent", "full")


def seed_means(records, method, key):
    per_seed = defaultdict(list)
    for r in records:
        if r["method"] == method and r["demos"] == 20:
            per_seed[r["seed"]].append(100.0 * r[key] / r["episodes"])
    return np.array([np.mean(v) for _, v in sorted(per_seed.items())])


def main():
    points = sorted((int(re.fullmatch(r"p(\d+)", d.name).group(1)), d) for d in HERE.iterdir()
                    if d.is_dir() and re.fullmatch(r"p\d+", d.name))
    data = {p: json.loads((d / "results.json").read_text())["records"] for p, d in points}
    ps = [p for p, _ in points]
    for key, what in (("successes", "success"), ("collisions", "arm-arm collision")):
        print(f"\n{what} % at 20 demos (mean ± std over seeds; 3 tasks x 25 episodes per seed)\n")
        print("| unimanual demos per task | " + " | ".join(str(p) for p in ps) + " |")
        print("|---|" + "---|" * len(ps))
        for m in METHODS:
            cells = []
            for p in ps:
                v = seed_means(data[p], m, key)
                cells.append(f"{v.mean():.1f} ± {v.std():.1f} (n={len(v)})")
            print(f"| {methods.label(m)} | " + " | ".join(cells) + " |")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for m in METHODS:
        v = [seed_means(data[p], m, "successes") for p in ps]
        ax.errorbar(ps, [x.mean() for x in v], yerr=[x.std() for x in v], marker="o", capsize=3, label=methods.label(m))
    ax.set_xscale("log")
    ax.set_xticks(ps)
    ax.set_xticklabels([str(p) for p in ps])
    ax.set_xlabel("unimanual demonstrations per pre-training task (14 tasks)")
    ax.set_ylabel("success at 20 demos (%), 3 seeds")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    out = HERE / "success_vs_pretrain_demos.png"
    fig.savefig(out, dpi=130)
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
