#!/usr/bin/env python3
"""Issue 37: what `scripts/profile-sim` found, as JSON: the instructions callgrind counted
inside `Env::step` (collection toggled on there only) per UAV-step, the simulator's own
functions by their inclusive share (the models that are not inlined into the step), and the
functions that execute the most instructions themselves.

usage: profile-sim.py INCLUSIVE.txt SELF.txt UAV_STEPS COMMAND > profile.json
"""
import json
import re
import sys

LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*)$")


def rows(path, section):
    """The cost lines of callgrind_annotate's section whose header ends in `section`
    ("file:function" for costs by where the code came from, inlined code too), as (cost,
    function, file)."""
    out = []
    inside = False
    for line in open(path, errors="replace"):
        if line.startswith("Ir "):
            inside = line.rstrip().endswith(section)
            continue
        m = LINE.match(line)
        if not inside or not m:
            continue
        cost = int(m.group(1).replace(",", ""))
        name = re.sub(r"\s+\[[^\]]*\]$", "", m.group(2).strip())
        name = re.sub(r"\s+\([\d,]+x\)$", "", name)
        file, _, function = name.rpartition(".rs:") if ".rs:" in name else ("", "", name)
        if name.startswith("./") or name.startswith("???"):
            file, _, function = name.partition(":")
        out.append((cost, function, file + (".rs" if file and not file.endswith(".S") else "")))
    return out


def main():
    inclusive, own, uav_steps, command = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    total = 0
    for line in open(own, errors="replace"):
        if "PROGRAM TOTALS" in line:
            total = int(line.split()[0].replace(",", ""))
    by_name = {}
    for cost, name, _ in rows(inclusive, "file:function"):
        by_name[name] = max(cost, by_name.get(name, 0))
    sim = sorted(
        ((c, n) for n, c in by_name.items()
         if n.startswith("terrasweep_core::sim::") and c >= 0.01 * total),
        reverse=True)
    own_by_name = {}
    for cost, name, _ in rows(own, "file:function"):
        own_by_name[name] = own_by_name.get(name, 0) + cost
    top = sorted(((c, n) for n, c in own_by_name.items()), reverse=True)[:15]
    print(json.dumps({
        "command": command,
        "instructions_in_env_step": total,
        "uav_steps": uav_steps,
        "instructions_per_uav_step": round(total / uav_steps),
        "simulator_functions_inclusive": [
            {"function": n, "per_uav_step": round(c / uav_steps), "share": round(c / total, 4)}
            for c, n in sim],
        "most_instructions_of_their_own": [
            {"function": n, "per_uav_step": round(c / uav_steps), "share": round(c / total, 4)}
            for c, n in top],
    }, indent=1))


if __name__ == "__main__":
    main()
