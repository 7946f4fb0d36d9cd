"""Issue 19's UAV-loss table from the flights scripts/losses wrote (OUT/runs/*.json)."""
import csv, glob, json, os, random, sys

out = sys.argv[1]
runs = {os.path.basename(p)[:-5]: json.load(open(p)) for p in glob.glob(f"{out}/runs/*.json")}

def interval(values, resamples=10_000):
    """The mean and its 95 % percentile bootstrap interval (seeded, as terrasweep's stats)."""
    mean = sum(values) / len(values)
    if len(values) < 2:
        return mean, mean, mean
    rng = random.Random(1)
    means = sorted(sum(rng.choice(values) for _ in values) / len(values) for _ in range(resamples))
    return mean, means[int(0.025 * resamples)], means[int(0.975 * resamples) - 1]

rows = []
for mission, label in [("paper", "paper mission, Fuji 8-9, 2 x 25 episodes, UAV 1 of 4 lost at 300 s"),
                       ("survey", "scenarios/survey-fuji.toml, UAV 1 of 4 lost at 600 s")]:
    for pilot in ["lawnmower", "random", "maddpg", "fa-eimarl"]:
        cells = {}
        for case in ["whole", "lost"]:
            names = [n for n in runs if n.startswith(f"{mission}-{pilot}") and n.endswith(f"-{case}")]
            if not names:
                continue
            overall = [runs[n]["overall"] for n in sorted(names)]
            cov = interval([o["coverage"] for o in overall])
            time = interval([o["completion_time_s"] for o in overall])
            done = sum(o["completed"] for o in overall)
            episodes = sum(o["episodes"] for o in overall)
            nofly = sum(o["nofly_violations_s"] for o in overall)
            collisions = sum(o["collisions"] for o in overall)
            cells[case] = (cov, time, done, episodes, len(names), nofly, collisions)
        if len(cells) < 2:
            continue
        (cw, tw, dw, ew, seeds, nw, kw), (cl, tl, dl, el, _, nl, kl) = cells["whole"], cells["lost"]
        rows.append([label, pilot, seeds, f"{cw[0]:.3f}", f"{dw}/{ew}", f"{tw[0]:.0f} [{tw[1]:.0f}, {tw[2]:.0f}]",
                     f"{cl[0]:.3f}", f"{dl}/{el}", f"{tl[0]:.0f} [{tl[1]:.0f}, {tl[2]:.0f}]", f"{tl[0] - tw[0]:+.0f}",
                     f"{nw + nl:.0f}", f"{kw + kl}"])

header = ["mission", "pilot", "seeds", "coverage", "reached M_th", "completion s [95 %]",
          "coverage with a loss", "reached M_th with a loss", "completion s with a loss [95 %]", "loss costs s",
          "s in no-fly zones", "collisions"]
with open(f"{out}/table.csv.tmp", "w", newline="") as f:
    csv.writer(f).writerows([header] + rows)
os.replace(f"{out}/table.csv.tmp", f"{out}/table.csv")
lines = ["# UAV losses: area covered and time, with and without a loss, for each pilot", "",
         "Made by `bash scripts/losses` (issue 19). Completion time counts T_end (2,000 s on the paper",
         "mission, 6,000 s on the survey) for an episode that never reached M_th; on the survey mission",
         "it runs from the takeoff to the last landing. Intervals: 95 % percentile bootstrap over the",
         "policies' seeds (the lawnmower and random pilots fly one configuration: a single value).",
         "The survey mission's starts are the pads, so its episodes repeat exactly; random flies 5.",
         "The last two columns sum both cases' episodes (a policy flies with its safety stop).", "",
         "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
with open(f"{out}/table.md.tmp", "w") as f:
    f.write("\n".join(lines) + "\n")
os.replace(f"{out}/table.md.tmp", f"{out}/table.md")
print("\n".join(lines))
