#!/usr/bin/env python3
"""Training curves of a design's seeds (issue 28): the completion time of the training
episodes, a running mean over 100 episodes per seed, then the mean and the range over seeds,
as a CSV and an SVG (no plotting library needed).

    python3 scripts/pilots-curves.py runs/pilots/map-ppo OUT_STEM   # OUT_STEM.csv, OUT_STEM.svg

An episode that did not reach the coverage threshold counts at its end (its completion_time_s
is empty): the curve is a fair mean of what the pilot flew, not of its successes.
"""

import csv
import glob
import os
import sys

WINDOW = 100
END_S = 2000.0


def seed_curve(path):
    times = []
    with open(path) as f:
        for row in csv.DictReader(f):
            t = row["completion_time_s"]
            times.append(float(t) if t else END_S)
    curve, total = [], 0.0
    for i, t in enumerate(times):
        total += t
        if i >= WINDOW:
            total -= times[i - WINDOW]
        curve.append(total / min(i + 1, WINDOW))
    return curve


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    folder, stem = sys.argv[1], sys.argv[2]
    curves = [seed_curve(p) for p in sorted(glob.glob(os.path.join(folder, "seed-*", "metrics.csv")))]
    if not curves:
        sys.exit(f"error: {folder} holds no seed-*/metrics.csv")
    n = min(len(c) for c in curves)
    rows = []
    for i in range(WINDOW - 1, n, 10):
        xs = [c[i] for c in curves]
        rows.append((i + 1, sum(xs) / len(xs), min(xs), max(xs)))
    with open(stem + ".csv.tmp", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode", "completion_s_mean_of_seeds", "min_seed", "max_seed"])
        for r in rows:
            w.writerow([r[0], f"{r[1]:.1f}", f"{r[2]:.1f}", f"{r[3]:.1f}"])
    os.replace(stem + ".csv.tmp", stem + ".csv")

    width, height, pad = 720, 400, 60
    lo = min(r[2] for r in rows) // 50 * 50
    hi = (max(r[3] for r in rows) // 50 + 1) * 50
    x = lambda e: pad + (width - 2 * pad) * (e - 1) / max(n - 1, 1)
    y = lambda t: height - pad - (height - 2 * pad) * (t - lo) / (hi - lo)
    band = [(x(r[0]), y(r[3])) for r in rows] + [(x(r[0]), y(r[2])) for r in reversed(rows)]
    svg = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
        f'<text x="{width / 2}" y="20" text-anchor="middle" font-size="14">{os.path.basename(folder)}: '
        f"training episodes' completion time, mean of the last {WINDOW} ({len(curves)} seeds: mean and range)</text>",
        '<polygon fill="#9ecae1" stroke="none" points="' + " ".join(f"{a:.1f},{b:.1f}" for a, b in band) + '"/>',
        '<polyline fill="none" stroke="#08519c" stroke-width="2" points="'
        + " ".join(f"{x(r[0]):.1f},{y(r[1]):.1f}" for r in rows) + '"/>',
        f'<line x1="{pad}" y1="{height - pad}" x2="{width - pad}" y2="{height - pad}" stroke="black"/>',
        f'<line x1="{pad}" y1="{pad}" x2="{pad}" y2="{height - pad}" stroke="black"/>',
        f'<text x="{width / 2}" y="{height - 20}" text-anchor="middle">episode</text>',
        f'<text x="15" y="{height / 2}" transform="rotate(-90 15 {height / 2})" text-anchor="middle">completion (s)</text>',
    ]
    t = lo
    while t <= hi:
        svg.append(f'<text x="{pad - 5}" y="{y(t) + 4:.1f}" text-anchor="end">{t:.0f}</text>')
        svg.append(f'<line x1="{pad}" y1="{y(t):.1f}" x2="{width - pad}" y2="{y(t):.1f}" stroke="#ddd"/>')
        t += 50
    for e in range(0, n + 1, 500):
        svg.append(f'<text x="{x(max(e, 1)):.1f}" y="{height - pad + 15}" text-anchor="middle">{e}</text>')
    svg.append("</svg>")
    with open(stem + ".svg.tmp", "w") as f:
        f.write("\n".join(svg) + "\n")
    os.replace(stem + ".svg.tmp", stem + ".svg")


if __name__ == "__main__":
    main()
