#!/usr/bin/env python3
"""Paired per-query difference of two per-query CSVs, with a cluster bootstrap over scenes.

    paired_delta.py CLEAN.csv STRESSED.csv RANKER [VARIANT] [RESAMPLES] [SEED] [--stressed-ranker NAME]

Both files hold per-query rows with columns ranker, scene, fruit, direction, ndcg3, r1 (a sweep
cell's headerless eval_queries.csv, whose rows of other label variants than VARIANT, default
zbuf, are skipped; or the headed CSV of `sgdor eval --per-query`, whose rows without an NDCG@3
are not ranking queries). For the ranker's queries present in both (keyed by scene, fruit,
direction), prints mean STRESSED - CLEAN of NDCG@3 and R@1 with a 95 %
percentile interval from resampling whole scenes, the method of src/metrics/paired.rs
(`cluster_bootstrap_means`; the random stream differs, so the last digit may too). Needs numpy.
With `--stressed-ranker NAME` the STRESSED side is ranker NAME's rows (two rankers compared on
the same queries: pass one file twice).
"""

import csv
import sys

import numpy as np

EVAL_QUERIES = ["cell", "ranker", "variant", "scene", "fruit", "direction", "ndcg3", "r1", "r3"]


def read(path: str, ranker: str, variant: str) -> dict:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if rows and rows[0] and not rows[0][0].isdigit():
        header, body = rows[0], rows[1:]
    else:
        header, body = EVAL_QUERIES, rows
    col = {c: i for i, c in enumerate(header)}
    for need in ("ranker", "scene", "fruit", "direction", "ndcg3", "r1"):
        if need not in col:
            sys.exit(f"error: {path}: missing column `{need}`")
    out = {}
    for r in body:
        if r[col["ranker"]] != ranker or r[col["ndcg3"]] == "":
            continue
        if "variant" in col and r[col["variant"]] != variant:
            continue
        key = (int(r[col["scene"]]), int(r[col["fruit"]]), int(r[col["direction"]]))
        if key in out:
            sys.exit(f"error: {path}: query {key} appears twice")
        r1 = r[col["r1"]]
        out[key] = (float(r[col["ndcg3"]]), 1.0 if r1 in ("1", "true") else 0.0)
    return out


def main() -> None:
    other = None
    if "--stressed-ranker" in sys.argv:
        i = sys.argv.index("--stressed-ranker")
        if i + 1 >= len(sys.argv):
            sys.exit("error: --stressed-ranker needs a ranker name")
        other = sys.argv[i + 1]
        del sys.argv[i : i + 2]
    if len(sys.argv) not in (4, 5, 6, 7):
        sys.exit(__doc__)
    variant = sys.argv[4] if len(sys.argv) > 4 else "zbuf"
    clean = read(sys.argv[1], sys.argv[3], variant)
    stressed = read(sys.argv[2], other or sys.argv[3], variant)
    resamples = int(sys.argv[5]) if len(sys.argv) > 5 else 2000
    seed = int(sys.argv[6]) if len(sys.argv) > 6 else 0
    common = sorted(set(clean) & set(stressed))
    if not common:
        sys.exit("error: no common queries")
    scenes = sorted({k[0] for k in common})
    index = {s: i for i, s in enumerate(scenes)}
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(scenes), size=(resamples, len(scenes)))
    who = f"{other} - {sys.argv[3]}" if other else f"ranker {sys.argv[3]}"
    print(f"{who}: {len(common)} common queries on {len(scenes)} scenes "
          f"(only clean {len(clean) - len(common)}, only stressed {len(stressed) - len(common)})")
    for m, name in enumerate(["NDCG@3", "R@1"]):
        sums = np.zeros(len(scenes))
        counts = np.zeros(len(scenes))
        for k in common:
            sums[index[k[0]]] += stressed[k][m] - clean[k][m]
            counts[index[k[0]]] += 1
        boot = sums[draws].sum(axis=1) / counts[draws].sum(axis=1)
        lo, hi = np.quantile(boot, [0.025, 0.975])
        clean_mean = np.mean([clean[k][m] for k in common])
        stressed_mean = np.mean([stressed[k][m] for k in common])
        print(f"  {name}: clean {clean_mean:.3f}, stressed {stressed_mean:.3f}, "
              f"delta {sums.sum() / counts.sum():+.3f} [{lo:+.3f}, {hi:+.3f}]")


if __name__ == "__main__":
    main()
