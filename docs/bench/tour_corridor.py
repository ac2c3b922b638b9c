#!/usr/bin/env python3
# Usage: python3 docs/bench/tour_corridor.py OUT_DIR  (an eval-plan --split validation output folder)
"""Corridor choice on validation runs: per world and mask, for each corridor, the fitted q,
leave-one-city-out coverage, the worst city's, and how far below the flown minimum the
statement sits (median and mean of flown − stated, dB): the smaller at equal coverage, the
more the statement says."""
import json, sys, math, re, statistics
run = sys.argv[1]; floor = 2.0; conf = 0.95
ms = json.load(open(f"{run}/missions.json"))
def city(m):
    r = re.match(r"(city_\d+)", m); return r.group(1) if r else m
tours = []
for m in ms:
    w = "procedural" if m["map_set"].startswith("procedural") else "ray-traced"
    for t in m["tours"]:
        if t["method"] not in ("Proposed", "Replanned"): continue
        mask = "after-flight" if t["method"] == "Replanned" else "survey"
        tours.append((w, mask, city(m["map"]), t))
def q_of(scores):
    s = sorted(scores); n = len(s); r = math.ceil((n + 1) * conf)
    return s[r - 1] if r <= n else math.inf
for c in [0.0, 0.5, 1.0, 2.0, 3.0, 4.0]:
    for key in [("procedural","survey"),("procedural","after-flight"),("ray-traced","survey"),("ray-traced","after-flight")]:
        sel = [(ci, t) for (w, mk, ci, t) in tours if (w, mk) == key]
        def cells(t):
            off = t.get("cells_off_path_m") or [0.0]*len(t["cells_mean_dbm"])
            return [(mu, hw) for mu, hw, d in zip(t["cells_mean_dbm"], t["cells_half_width_db"], off) if d <= c]
        sc = [(ci, min((mu - t["flown_min_dbm"]) / max(hw, floor) for mu, hw in cells(t)), t) for ci, t in sel]
        q = q_of([s for _, s, _ in sc])
        gaps = [t["flown_min_dbm"] - min(mu - q*max(hw, floor) for mu, hw in cells(t)) for _, _, t in sc]
        cities = sorted(set(ci for ci, _, _ in sc)); held = 0; worst = 1.0
        for cc in cities:
            qq = q_of([s for ci, s, _ in sc if ci != cc]); own = [s for ci, s, _ in sc if ci == cc]
            h = sum(s <= qq for s in own); held += h; worst = min(worst, h/len(own))
        print(f"corridor {c:3.1f} {key[0]:10} {key[1]:12} tours {len(sc):3} q {q:5.2f} LOCO {100*held/len(sc):5.1f} % (worst {100*worst:3.0f} %) gap median {statistics.median(gaps):5.2f} mean {statistics.mean(gaps):5.2f}")
