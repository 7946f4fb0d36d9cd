#!/usr/bin/env python3
"""Issue 34's table from results/route/*.json (scripts/route-results writes them): every pilot
on the same episodes, its mean completion time beside the mean bound and the gap to it."""
import json
import sys
from pathlib import Path

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/route")
pilots = ["route", "lawnmower", "frontier"]


def load(name):
    path = out / name
    return json.loads(path.read_text()) if path.exists() else None


def cell(summary):
    if summary is None:
        return "-"
    gap = summary.get("gap_to_bound")
    gap = f" ({100 * gap:+.1f} %)" if gap is not None else ""
    done = f", {summary['completed']}/{summary['episodes']} reach 0.85"
    return (f"{summary['completion_time_s']:.0f} s{gap}, {summary['energy_per_uav_j'] / 1000:.1f} kJ"
            f"{done}, min coverage {summary['min_coverage']:.3f}, {summary['collisions']} collisions, "
            f"{summary['nofly_violations_s']:.0f} s in zones, {summary['flyouts']} fly-outs")


rows = [("Fuji 8-9, 4 UAVs (validation)", "validation"), ("Fuji 8-9, UAV 0 lost at 300 s", "loss")]
rows += [(f"Fuji 8, {n} UAVs", f"fleet-{n}") for n in (2, 6, 8, 15)]
rows += [(f"test DEM {t}", f"test-{t}") for t in ("california", "unimak", "anatolia")]
print("| task (25 episodes each, same starts) | bound | " + " | ".join(pilots) + " | route minus lawnmower (95 % interval) |")
print("|---|---|" + "---|" * len(pilots) + "---|")
for label, stem in rows:
    evals = {p: load(f"{stem}-{p}.json") for p in pilots}
    overall = {p: (e or {}).get("overall") for p, e in evals.items()}
    bound = next((o.get("bound_s") for o in overall.values() if o and o.get("bound_s")), None)
    paired = (evals["route"] or {}).get("paired_to_lawnmower") or []
    diff = next((d for d in paired if d["terrain"] == "all"), None)
    diff = (f"{diff['completion_time_s']['mean']:+.1f} s [{diff['completion_time_s']['lo']:+.1f}, "
            f"{diff['completion_time_s']['hi']:+.1f}]") if diff else "-"
    bound = f"{bound:.0f} s" if bound else "-"
    print(f"| {label} | {bound} | " + " | ".join(cell(overall[p]) for p in pilots) + f" | {diff} |")

print()
print("| mission (one episode) | bound | " + " | ".join(pilots) + " |")
print("|---|---|" + "---|" * len(pilots))
for label, stem in [("survey-fuji (area, hut, 2 sorties)", "survey-fuji"),
                    ("fuji-10km (15 UAVs, one pad at the centre)", "fuji-10km")]:
    runs = {p: load(f"{stem}-{p}.json") for p in pilots}
    bound = next((r.get("bound_s") for r in runs.values() if r and r.get("bound_s")), None)
    cells = []
    for p in pilots:
        r = runs[p]
        if r is None:
            cells.append("-")
            continue
        wall = load(f"{stem}-{p}-wall.json")
        wall = f", {wall['wall_s']:.0f} s wall planned and flown" if wall else ""
        t = r.get("completion_time_s")
        gap = r.get("gap_to_bound")
        gap = f" ({100 * gap:+.1f} %)" if gap is not None else ""
        t = f"{t:.0f} s" if t is not None else "not reached"
        energy = sum(r["energy_j"]) / len(r["energy_j"]) / 1000
        cells.append(f"{t}{gap}, {energy:.1f} kJ, sorties {r['sorties']}, "
                     f"{r['nofly_violations_s']:.0f} s in zones{wall}")
    bound = f"{bound:.0f} s" if bound else "-"
    print(f"| {label} | {bound} | " + " | ".join(cells) + " |")
