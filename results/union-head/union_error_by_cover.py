"""Where a ranker's union estimate errs: |û − U| over fruit-directions with U > 0.5, binned by
b = max(0, U − min(1, Σ_candidates potential)), a lower bound on the part of U that no candidate
leaf covers (the candidates are the labels' leaves within 0.2 m; U counts every leaf).

    python union_error_by_cover.py DATASET PER_QUERY.csv

DATASET is a dataset folder (its scenes' z-buffer labels are read from scene.json), PER_QUERY
the `--per-query` file of `sgdor eval DATASET ...` (its `union` and `union_true` columns; rows
of rankers without a union estimate are skipped). Prints, per ranker and bin, the number of
fruit-directions, the MAE and the mean signed error û − U. Standard library only.
"""
import csv
import glob
import json
import os
import sys
from collections import defaultdict

EDGES = [0.0, 0.05, 0.15, 0.3, 1.01]


def bounds(dataset):
    out = {}
    for path in sorted(glob.glob(os.path.join(dataset, "scenes", "*", "scene.json"))):
        scene = int(os.path.basename(os.path.dirname(path)))
        with open(path) as f:
            labels = json.load(f)["labels"]
        for fruit in labels["fruits"]:
            for k, u in enumerate(fruit["union"]):
                covered = sum(c["potential"][k] for c in fruit["candidates"])
                out[(scene, fruit["fruit"], k)] = max(0.0, u - min(1.0, covered))
    return out


def main(dataset, per_query):
    b_of = bounds(dataset)
    acc = defaultdict(lambda: [[0, 0.0, 0.0] for _ in EDGES[:-1]])
    with open(per_query) as f:
        for row in csv.DictReader(f):
            try:
                u, est = float(row["union_true"]), float(row["union"])
            except ValueError:
                continue
            if not u > 0.5 or est != est:
                continue
            b = b_of[(int(row["scene"]), int(row["fruit"]), int(row["direction"]))]
            i = next(i for i in range(len(EDGES) - 1) if EDGES[i] <= b < EDGES[i + 1])
            a = acc[row["ranker"]][i]
            a[0] += 1
            a[1] += abs(est - u)
            a[2] += est - u
    bins = [f"b in [{EDGES[i]}, {min(EDGES[i + 1], 1.0)}{')' if i < len(EDGES) - 2 else ']'}" for i in range(len(EDGES) - 1)]
    print("| ranker | " + " | ".join(f"{b}: n, MAE, bias" for b in bins) + " | all U > 0.5: n, MAE |")
    print("|---" * (len(bins) + 2) + "|")
    for ranker, cells in acc.items():
        n = sum(c[0] for c in cells)
        mae = sum(c[1] for c in cells) / max(n, 1)
        parts = [f"{c[0]}, {c[1] / max(c[0], 1):.3f}, {c[2] / max(c[0], 1):+.3f}" for c in cells]
        print(f"| {ranker} | " + " | ".join(parts) + f" | {n}, {mae:.3f} |")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: union_error_by_cover.py DATASET PER_QUERY.csv")
    main(sys.argv[1], sys.argv[2])
