#!/usr/bin/env python3
# Usage: python3 docs/bench/tour_coverage.py OUT_DIR...  (eval-plan output folders)
"""Held-out coverage of the stated tour bounds, per map set and mask: share held (95 % interval
by a bootstrap over cities), mean and median flown − stated (dB), per-city spread."""
import json, sys, re, random, statistics
def city(m):
    r = re.match(r"(city_\d+)", m); return r.group(1) if r else m
for run in sys.argv[1:]:
    ms = json.load(open(f"{run}/missions.json"))
    groups = {}
    for m in ms:
        for t in m["tours"]:
            if t["method"] not in ("Proposed", "Replanned") or t.get("stated_dbm") is None: continue
            key = (m["map_set"], "after-flight" if t["method"] == "Replanned" else "survey")
            groups.setdefault(key, []).append((city(m["map"]), t["flown_min_dbm"] >= t["stated_dbm"], t["flown_min_dbm"] - t["stated_dbm"]))
    for key, rows in sorted(groups.items()):
        cities = sorted(set(c for c, _, _ in rows))
        by = {c: [(h, g) for cc, h, g in rows if cc == c] for c in cities}
        rng = random.Random(1); boots = []
        for _ in range(2000):
            pick = [by[rng.choice(cities)] for _ in cities]
            n = sum(len(p) for p in pick); boots.append(sum(h for p in pick for h, _ in p) / n)
        boots.sort()
        cov = sum(h for _, h, _ in rows) / len(rows)
        gaps = [g for _, _, g in rows]
        per_city = sorted(sum(h for h, _ in v) / len(v) for v in by.values())
        print(f"{run:6} {key[0][:28]:28} {key[1]:12} tours {len(rows):3} held {100*cov:5.1f} % ({100*boots[50]:4.1f}–{100*boots[1949]:4.1f}) "
              f"gap mean {statistics.mean(gaps):5.2f} median {statistics.median(gaps):5.2f}  cities {len(cities)} worst {100*per_city[0]:3.0f} %")
