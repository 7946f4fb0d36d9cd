#!/usr/bin/env python3
"""The learned pilots against the lawnmower and the frontier planner (issue 28's protocol).

Reads `terrasweep eval --json` reports: one per trained seed of each design (in a folder, files
`seed-*.json`), and one of the frontier planner over the same episodes (the same --tiles or
--terrain, --episodes and --seed). Every report holds the lawnmower on the same episodes.
Writes a markdown table: per design, the mean over its seeds (each seed the mean of its
episodes) with a 95 % percentile bootstrap interval over the seeds (10,000 resamples, seeded,
so a table made twice is the same), paired to the lawnmower and to the frontier planner on the
same episodes (per episode pilot minus reference, averaged per seed, then over seeds), the
energy per UAV, the episodes that reached the coverage threshold and the collisions.

    python3 scripts/pilots-table.py --frontier FRONTIER.json --design map-dqn DIR \
        [--design NAME DIR]... [--without-loss FOLDER] [--json OUT.json] > table.md

With --without-loss (the reports of the same episodes flown with no UAV lost, FOLDER/frontier.json
and FOLDER/NAME/seed-*.json) the table also gives the time each pilot lost to the loss: per
episode its completion minus its own without the loss, averaged as above.
"""

import argparse
import glob
import json
import os
import random
import sys


def episodes(summaries, end_s):
    """(terrain, seed) -> (completion s, energy per UAV J, reached, collisions, s in zones)."""
    out = {}
    for tile in summaries:
        for run in tile.get("runs", []):
            t = run.get("completion_time_s")
            energy = run.get("energy_j", [])
            out[(tile["terrain"], run["seed"])] = (
                end_s if t is None else t,
                sum(energy) / max(len(energy), 1),
                t is not None,
                run.get("collisions", 0),
                run.get("nofly_violations_s", 0.0),
            )
    return out


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def interval(xs, resamples=10_000, seed=0):
    """Mean and 95 % percentile bootstrap interval of the mean."""
    if len(xs) < 2:
        return (mean(xs), mean(xs), mean(xs))
    rng = random.Random(seed)
    means = sorted(mean([rng.choice(xs) for _ in xs]) for _ in range(resamples))
    return (mean(xs), means[int(0.025 * resamples)], means[int(0.975 * resamples) - 1])


def fmt(iv, digits=0):
    m, lo, hi = iv
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frontier", required=True)
    p.add_argument("--design", nargs=2, action="append", metavar=("NAME", "DIR"), default=[])
    p.add_argument("--end-s", type=float, default=2000.0)
    p.add_argument("--without-loss")
    p.add_argument("--json")
    a = p.parse_args()

    frontier_report = json.load(open(a.frontier))
    frontier = episodes(frontier_report["tiles"], a.end_s)
    lawnmower = episodes(frontier_report["lawnmower"]["tiles"], a.end_s)
    keys = sorted(frontier)

    base = None
    if a.without_loss:
        base_report = json.load(open(os.path.join(a.without_loss, "frontier.json")))
        base = {
            "frontier": episodes(base_report["tiles"], a.end_s),
            "lawnmower": episodes(base_report["lawnmower"]["tiles"], a.end_s),
        }

    def lost(mine, without):
        return mean([mine[k][0] - without[k][0] for k in keys])

    rows = []
    summary = {}
    for name, ref in (("lawnmower", lawnmower), ("frontier", frontier)):
        t = [ref[k][0] for k in keys]
        e = [ref[k][1] / 1000 for k in keys]
        lost_s = f" {lost(ref, base[name]):.0f} |" if base else ""
        rows.append(
            f"| {name} | - | {len(keys)} | {sum(ref[k][2] for k in keys)}/{len(keys)} | "
            f"{mean(t):.0f} | - | - | {mean(e):.1f} | {sum(ref[k][3] for k in keys)} | "
            f"{sum(ref[k][4] for k in keys):.0f} |{lost_s}"
        )
        summary[name] = {"completion_s": mean(t), "energy_kj": mean(e)}
        if base:
            summary[name]["lost_s"] = lost(ref, base[name])
    for name, folder in a.design:
        files = sorted(glob.glob(os.path.join(folder, "seed-*.json")))
        if not files:
            sys.exit(f"error: {folder} holds no seed-*.json eval reports")
        per_seed = {"t": [], "vs_l": [], "vs_f": [], "e": []}
        if base:
            per_seed["lost"] = []
        reached = collisions = count = 0
        zone_s = 0.0
        for f in files:
            mine = episodes(json.load(open(f))["tiles"], a.end_s)
            missing = [k for k in keys if k not in mine]
            if missing:
                sys.exit(f"error: {f} did not fly the frontier report's episodes {missing[:3]}")
            per_seed["t"].append(mean([mine[k][0] for k in keys]))
            per_seed["vs_l"].append(mean([mine[k][0] - lawnmower[k][0] for k in keys]))
            per_seed["vs_f"].append(mean([mine[k][0] - frontier[k][0] for k in keys]))
            per_seed["e"].append(mean([mine[k][1] / 1000 for k in keys]))
            if base:
                without_file = os.path.join(a.without_loss, name, os.path.basename(f))
                without = episodes(json.load(open(without_file))["tiles"], a.end_s)
                per_seed["lost"].append(lost(mine, without))
            zone_s += sum(mine[k][4] for k in keys)
            reached += sum(mine[k][2] for k in keys)
            collisions += sum(mine[k][3] for k in keys)
            count += len(keys)
        ivs = {k: interval(v) for k, v in per_seed.items()}
        rows.append(
            f"| {name} | {len(files)} | {len(keys)} | {reached}/{count} | {fmt(ivs['t'])} | "
            f"{fmt(ivs['vs_l'])} | {fmt(ivs['vs_f'])} | {fmt(ivs['e'], 1)} | {collisions} | "
            f"{zone_s:.0f} |" + (f" {fmt(ivs['lost'])} |" if base else "")
        )
        summary[name] = {
            "seeds": len(files),
            "completion_s": ivs["t"],
            "minus_lawnmower_s": ivs["vs_l"],
            "minus_frontier_s": ivs["vs_f"],
            "energy_kj": ivs["e"],
            "reached": [reached, count],
            "collisions": collisions,
            "nofly_s": zone_s,
            "per_seed": per_seed,
        }
    print(
        "| pilot | seeds | episodes each | reached 0.85 | completion (s) | minus lawnmower, "
        "paired (s) | minus frontier, paired (s) | energy per UAV (kJ) | collisions | "
        "s in no-fly zones |" + (" time lost to the loss (s) |" if base else "")
    )
    print("|---|---|---|---|---|---|---|---|---|---|" + ("---|" if base else ""))
    for r in rows:
        print(r)
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump(summary, f, indent=1)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
