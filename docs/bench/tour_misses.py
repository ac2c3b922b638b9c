#!/usr/bin/env python3
# Usage: python3 docs/bench/tour_misses.py OUT_DIR...  (eval-plan output folders, missions.json)
"""Where stated tour bounds fail: per missed tour, the cell of lowest truth along the tour,
whether it was measured (half-width 0), the map's error there, and whether the flown minimum
sits below every crossed cell's truth (the aircraft met cells off the planned tour)."""
import json, sys, collections
runs = sys.argv[1:]
rows = []
for run in runs:
    for m in json.load(open(f"{run}/missions.json")):
        for t in m.get("tours", []):
            if t["method"] not in ("Proposed", "Replanned") or t.get("stated_dbm") is None:
                continue
            if not t.get("cells_truth_dbm"):
                continue
            rows.append((m["map_set"], m["map"], m["seed"], t))
n = len(rows); miss = [r for r in rows if r[3]["flown_min_dbm"] < r[3]["stated_dbm"]]
print(f"{n} stated tours, {len(miss)} missed ({100*len(miss)/max(n,1):.1f} %)")
cls = collections.Counter()
for ms, mp, seed, t in rows:
    mean, hw, tr = t["cells_mean_dbm"], t["cells_half_width_db"], t["cells_truth_dbm"]
    # per-cell violation of the stated bound's per-cell form is not known; use truth min cell
    vals = [(x if x is not None else 1e9, i) for i, x in enumerate(tr)]
    tmin, i = min(vals)
    missed = t["flown_min_dbm"] < t["stated_dbm"]
    kind = "measured" if hw[i] == 0 else "unmeasured"
    off = t["flown_min_dbm"] < tmin - 1.0
    err = mean[i] - tmin
    cls[(missed, kind)] += 1
    if missed:
        print(f"{ms[:22]:22} {mp[:28]:28} {seed:>8} uav{t['method'][0]}{t['uav']} stated {t['stated_dbm']:7.1f} flown {t['flown_min_dbm']:7.1f} "
              f"truthmin {tmin:7.1f} at cell {i:3}/{len(tr)} {kind:10} mean {mean[i]:7.1f} err {err:+6.1f} hw {hw[i]:4.1f} off-tour {off}")
print(cls)
# measured-cell error distribution along all tours
import statistics
errs_meas = []; errs_un = []
for ms, mp, seed, t in rows:
    for m_, h, x in zip(t["cells_mean_dbm"], t["cells_half_width_db"], t["cells_truth_dbm"]):
        if x is None: continue
        (errs_meas if h == 0 else errs_un).append(m_ - x)
for name, e in (("measured", errs_meas), ("unmeasured", errs_un)):
    if not e: continue
    e.sort(); k = len(e)
    q = lambda p: e[min(k-1, int(p*k))]
    print(f"{name}: {k} cells, mean {statistics.mean(e):+.2f}, q50 {q(.5):+.2f} q95 {q(.95):+.2f} q99 {q(.99):+.2f} max {e[-1]:+.1f}; share > +6 dB {sum(x>6 for x in e)/k*100:.2f} %")
