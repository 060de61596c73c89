"""Fig. 4 analogue plot: success at 20 demos (mean ± std over 3 seeds, average of the 3 demo tasks)
against the number of unimanual pre-training tasks, from the committed reports:
fig4_pretraining_tasks/tasks_{0,4,8}/results.json and study_demo_tasks/results.json (14 tasks, and
the joint policy, which needs no pre-training). Writes fig4_pretraining_tasks/success_vs_pretraining.png
and prints the table. Run: python docs/results/plot_fig4.py"""
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCES = {0: HERE / "fig4_pretraining_tasks/tasks_0/results.json", 4: HERE / "fig4_pretraining_tasks/tasks_4/results.json",
           8: HERE / "fig4_pretraining_tasks/tasks_8/results.json", 14: HERE / "study_demo_tasks/results.json"}
LABELS = {"full": "EnergyAction (fixed steps)", "independent": "Independent unimanual", "joint": "Joint policy (scratch)"}


def seed_means(path, method, demos=20):
    per_seed = defaultdict(list)
    for r in json.loads(path.read_text())["records"]:
        if r["method"] == method and r["demos"] == demos:
            per_seed[r["seed"]].append(100.0 * r["successes"] / r["episodes"])
    return np.array([np.mean(v) for _, v in sorted(per_seed.items())])


def main():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = {m: {k: seed_means(p, m) for k, p in SOURCES.items()} for m in ("full", "independent")}
    joint = seed_means(SOURCES[14], "joint")
    print("| pre-training tasks | " + " | ".join(str(k) for k in SOURCES) + " |")
    print("|---|" + "---|" * len(SOURCES))
    for m, by in rows.items():
        print(f"| {LABELS[m]} | " + " | ".join(f"{v.mean():.1f} ± {v.std():.1f}" for v in by.values()) + " |")
    print(f"| {LABELS['joint']} (no pre-training) | " + " | ".join(f"{joint.mean():.1f} ± {joint.std():.1f}"
                                                                  for _ in SOURCES) + " |")
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ks = list(SOURCES)
    for m, by in rows.items():
        ax.errorbar(ks, [by[k].mean() for k in ks], yerr=[by[k].std() for k in ks], marker="o", capsize=3,
                    label=LABELS[m])
    ax.axhspan(joint.mean() - joint.std(), joint.mean() + joint.std(), color="grey", alpha=0.2)
    ax.axhline(joint.mean(), color="grey", label=LABELS["joint"])
    ax.set_xlabel("unimanual pre-training tasks")
    ax.set_ylabel("success at 20 demos (%), 3 seeds")
    ax.set_xticks(ks)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    out = HERE / "fig4_pretraining_tasks/success_vs_pretraining.png"
    fig.savefig(out, dpi=130)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
