#!/usr/bin/env python3
"""Compares `drumcal targets` output (the .json beside each targets file) with the DEM's own
Eulerian targets (targets_summary.csv, profile_*rpm.csv). Standard library only.
Usage: compare_dem.py OUTDIR DEMDIR"""
import csv, json, os, sys

out, dem = sys.argv[1], sys.argv[2]
summary = {int(float(r["rpm"])): r for r in csv.DictReader(open(os.path.join(dem, "targets_summary.csv")))}
profiles = {}
for rpm in summary:
    profiles[rpm] = [(float(r["r_over_R"]), float(r["u_t_m_s"]))
                     for r in csv.DictReader(open(os.path.join(dem, "profile_%drpm.csv" % rpm)))]

def interp(prof, x):
    for (x0, y0), (x1, y1) in zip(prof, prof[1:]):
        if x0 <= x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return None

print("| data | used | rpm | angle (deg) | DEM angle | diff | active layer (mm) | DEM | profile: rms(u_t - DEM) m/s | median sigma m/s | points |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for s in ["noisy", "exact", "40"]:
    for frac in ["0.25", "0.5", "1"]:
        path = os.path.join(out, "targets_%s_f%s.json" % (s, frac))
        if not os.path.exists(path):
            continue
        doc = json.load(open(path))
        for sp in doc["speeds"]:
            rpm = int(round(sp["rpm"]))
            d = summary[rpm]
            a = sp["angle_of_repose_deg"]
            astr = "failed" if a is None else "%.2f +- %.2f" % (a, sp["angle_sigma_deg"])
            diff = "" if a is None else "%+.2f" % (a - float(d["angle_of_repose_deg"]))
            l = sp["active_layer_m"]
            lstr = "none" if l is None else "%.1f +- %.1f" % (1e3 * l, 1e3 * sp["active_layer_sigma_m"])
            res, sig = [], []
            for p in sp["profile"]:
                u = interp(profiles[rpm], p["r_over_R"])
                if u is not None:
                    res.append(p["u_t"] - u)
                    sig.append(p["sigma"])
            rms = (sum(r * r for r in res) / len(res)) ** 0.5 if res else float("nan")
            med = sorted(sig)[len(sig) // 2] if sig else float("nan")
            name = {"noisy": "3 tracers, noisy", "exact": "3 tracers, exact", "40": "40 tracers"}[s]
            print("| %s | %d %% | %d | %s | %.2f | %s | %s | %.1f | %.4f | %.4f | %d |" % (
                name, int(float(frac) * 100), rpm, astr, float(d["angle_of_repose_deg"]), diff, lstr,
                1e3 * float(d["active_layer_m"]), rms, med, len(res)))

# How the bootstrap interval shrinks with recording length.
print()
print("| data | rpm | angle sigma 25 % | 50 % | 100 % | ratio 25/100 (sqrt(4) = 2) | layer sigma (mm) 25 % | 50 % | 100 % |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for s in ["noisy", "40"]:
    docs = {}
    for frac in ["0.25", "0.5", "1"]:
        path = os.path.join(out, "targets_%s_f%s.json" % (s, frac))
        if os.path.exists(path):
            docs[frac] = {int(round(sp["rpm"])): sp for sp in json.load(open(path))["speeds"]}
    if len(docs) < 3:
        continue
    for rpm in sorted(summary):
        a = [docs[f][rpm]["angle_sigma_deg"] for f in ["0.25", "0.5", "1"]]
        l = [1e3 * docs[f][rpm]["active_layer_sigma_m"] for f in ["0.25", "0.5", "1"]]
        name = {"noisy": "3 tracers, noisy", "40": "40 tracers"}[s]
        print("| %s | %d | %.2f | %.2f | %.2f | %.1f | %.2f | %.2f | %.2f |" % (
            name, rpm, a[0], a[1], a[2], a[0] / a[2] if a[2] > 0 else float("nan"), l[0], l[1], l[2]))

# Profile point by point at full length.
for s in ["noisy", "40"]:
    path = os.path.join(out, "targets_%s_f1.json" % s)
    if not os.path.exists(path):
        continue
    for sp in json.load(open(path))["speeds"]:
        rpm = int(round(sp["rpm"]))
        print()
        print("%s, %d rpm, 100 %%: r/R, u_t +- sigma (m/s), DEM u_t (interpolated), (u_t - DEM)/sigma" % (
            {"noisy": "3 tracers, noisy", "40": "40 tracers"}[s], rpm))
        print()
        print("| r/R | u_t | sigma | DEM | z |")
        print("| --- | --- | --- | --- | --- |")
        for p in sp["profile"]:
            u = interp(profiles[rpm], p["r_over_R"])
            z = "" if u is None or p["sigma"] <= 0 else "%+.1f" % ((p["u_t"] - u) / p["sigma"])
            print("| %.2f | %+.4f | %.4f | %s | %s |" % (p["r_over_R"], p["u_t"], p["sigma"],
                  "" if u is None else "%+.4f" % u, z))
