#!/usr/bin/env python3
"""Issue 34: vrp-core (the vrp-cli 1.22.1 wheel from PyPI, which carries vrp-core 1.22)
against the route planner's own search, on the planner's own counts for one episode of the
paper's square (crates/core/examples/route_instance.rs writes them).

The question put to vrp-core is the planner's: the earliest makespan at which the fleet's
routes hold the coverage the threshold needs. vrp-core has no min-max objective with optional
jobs, so each DP is an optional job worth its gain, every job has to be served by T (a time
window), the objective maximises the value served (then the time), and T is bisected on the
10 s cycle between the bound and the planner's own makespan: the smallest T whose solution
holds the needed value is vrp-core's makespan.

usage: scripts/vrp-compare.py INSTANCE.json SECONDS_PER_SOLVE [T,T,...] > result.json
(with the horizons given, each is solved once instead of the bisection)
"""
import datetime
import json
import os
import sys
import time

import vrp_cli

EPOCH = datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)


def stamp(seconds):
    return (EPOCH + datetime.timedelta(seconds=seconds)).strftime("%Y-%m-%dT%H:%M:%SZ")


def served_value(inst, horizon_s, solve_s):
    n = len(inst["dps"])
    step_s = inst["step_s"]
    cycle_s = inst["cycle_steps"] * step_s
    uavs = len(inst["arrive_steps"])
    jobs = [
        {
            "id": f"dp{j}",
            "services": [{"places": [{"location": {"index": j}, "duration": 0,
                                      "times": [[stamp(0), stamp(horizon_s)]]}]}],
            "value": int(round(1000 * g)),
        }
        for j, g in enumerate(inst["gains"])
    ]
    vehicles = [
        {
            "typeId": f"uav{k}", "vehicleIds": [f"uav{k}"], "profile": {"matrix": "uav"},
            "costs": {"fixed": 0, "distance": 0, "time": 1},
            "shifts": [{"start": {"earliest": stamp(0), "location": {"index": n + k}}}],
            "capacity": [100000],
        }
        for k in range(uavs)
    ]
    size = n + uavs
    times = [0] * (size * size)
    for a in range(size):
        for b in range(size):
            if a < n and b < n:
                t = inst["cycles"][a][b] * cycle_s
            elif a >= n and b < n:
                t = inst["arrive_steps"][a - n][b] * step_s
            else:
                t = 0 if a == b else 10 ** 6
            times[a * size + b] = int(t)
    problem = {
        "plan": {"jobs": jobs},
        "fleet": {"vehicles": vehicles, "profiles": [{"name": "uav"}]},
        "objectives": [[{"type": "maximize-value"}], [{"type": "minimize-cost"}]],
    }
    matrix = {"profile": "uav", "travelTimes": times, "distances": times}
    config = {"termination": {"maxTime": solve_s}}
    out = json.loads(vrp_cli.solve_pragmatic(problem=json.dumps(problem),
                                             matrices=[json.dumps(matrix)],
                                             config=json.dumps(config)))
    value = 0
    for tour in out.get("tours", []):
        for stop in tour["stops"]:
            for act in stop["activities"]:
                if act["jobId"].startswith("dp"):
                    value += jobs[int(act["jobId"][2:])]["value"]
    return value


def main():
    # vrp-core logs to standard output: send that to standard error, keep ours for the result.
    result = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    inst = json.load(open(sys.argv[1]))
    solve_s = int(sys.argv[2])
    cycle_s = inst["cycle_steps"] * inst["step_s"]
    needed = int(round(1000 * inst["needed"]))
    uavs = len(inst["arrive_steps"])
    lo = int(-(-inst["needed"] // uavs)) * cycle_s  # the bound: one DP per UAV per cycle
    hi = int(inst["route_planned_makespan_s"])
    tried = []
    started = time.time()
    if len(sys.argv) > 3:
        for horizon in [int(h) for h in sys.argv[3].split(",")]:
            v = served_value(inst, horizon, solve_s)
            tried.append({"horizon_s": horizon, "value_served": v / 1000, "holds": v >= needed})
        hi = min([t["horizon_s"] for t in tried if t["holds"]], default=None)
        lo = hi
    # The smallest T on the cycle, in (lo - cycle, hi], whose solution holds the needed value.
    lo = lo - cycle_s if lo is not None else None
    while lo is not None and hi - lo > cycle_s:
        mid = lo + ((hi - lo) // (2 * cycle_s)) * cycle_s
        mid = max(mid, lo + cycle_s)
        v = served_value(inst, mid, solve_s)
        tried.append({"horizon_s": mid, "value_served": v / 1000, "holds": v >= needed})
        if v >= needed:
            hi = mid
        else:
            lo = mid
    print(json.dumps({
        "tile": inst["tile"], "seed": inst["seed"], "needed": inst["needed"],
        "route_planned_makespan_s": inst["route_planned_makespan_s"],
        "route_evaluations": inst["route_evaluations"],
        "vrp_core_makespan_s": hi if any(t["holds"] and t["horizon_s"] == hi for t in tried)
        else None,
        "vrp_seconds_per_solve": solve_s, "vrp_wall_s": round(time.time() - started, 1),
        "tried": tried,
    }, indent=1), file=result)


if __name__ == "__main__":
    main()
