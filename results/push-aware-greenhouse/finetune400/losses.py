#!/usr/bin/env python3
"""Where a ranker's top pick gains less than oracle-exclusive's (README, "Where the models lose").

Usage: losses.py PUSH_OUT_DIR   (the folder `sgdor push` wrote: queries.csv[.gz], trials.csv)
For each ranker but oracle-exclusive and sim-oracle, over the queries where its gain@1 is below
oracle-exclusive's, counts picks with no trial (no push could be planned: gain 0), picks whose push
exclusive is below that of oracle-exclusive's pick, and picks with at least that exclusive.
"""
import csv, gzip, os, sys

d = sys.argv[1]
def rows(name):
    p = os.path.join(d, name)
    f = gzip.open(p + ".gz", "rt") if not os.path.exists(p) else open(p)
    return list(csv.DictReader(f))

trial = {(t["scene"], t["fruit"], t["direction"], t["leaf"]): t for t in rows("trials.csv")}
by = {}
for r in rows("queries.csv"):
    by.setdefault(r["ranker"], {})[(r["scene"], r["fruit"], r["direction"])] = r
oe = by["oracle-exclusive"]
top = lambda r: r["picks"].split(";")[0]
for name, m in by.items():
    if name in ("oracle-exclusive", "sim-oracle"):
        continue
    lose = [q for q in oe if float(oe[q]["gain1"]) > float(m[q]["gain1"])]
    no_trial = lower = not_lower = 0
    for q in lose:
        tm, to = trial.get(q + (top(m[q]),)), trial.get(q + (top(oe[q]),))
        if tm is None:
            no_trial += 1
        elif to is None or float(tm["exclusive"]) >= float(to["exclusive"]):
            not_lower += 1
        else:
            lower += 1
    same = sum(top(m[q]) == top(oe[q]) for q in oe)
    print(f"{name}: same top pick {same}/{len(oe)}; gains less on {len(lose)}: "
          f"no trial {no_trial}, lower exclusive {lower}, exclusive not lower {not_lower}")
