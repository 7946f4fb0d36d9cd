"""MAVSDK's QGroundControl mission import: connects to a link as a ground station, waits for a
vehicle (MissionRaw needs a system), imports each plan file with
MissionRaw.import_qgroundcontrol_mission, and reports, as JSON on stdout, the mission items
MAVSDK makes of each (its own view of the MAVLink items).

python mavsdk_import.py --url udpout://127.0.0.1:PORT PLAN [PLAN...]
"""
import argparse
import json
import sys
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw import MissionRaw

from jsonsafe import plain


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--wait", type=float, default=20.0)
    ap.add_argument("plans", nargs="+")
    args = ap.parse_args()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(args.url)
    end = time.monotonic() + args.wait
    while sdk.system_count() < 1 and time.monotonic() < end:
        time.sleep(0.1)
    if sdk.system_count() < 1:
        print("no vehicle heard", file=sys.stderr)
        sys.exit(1)
    mission_raw = MissionRaw(sdk.get_systems()[0])
    out = {}
    for plan in args.plans:
        data = mission_raw.import_qgroundcontrol_mission(plan)
        out[plan] = {
            "mission": [[i.seq, i.frame, i.command, i.param1, i.param2, i.param3, i.param4,
                         i.x, i.y, i.z] for i in data.mission_items],
            "geofence": len(data.geofence_items),
            "rally": len(data.rally_items),
        }
    print(json.dumps(plain(out)))
    sys.stdout.flush()
    import os
    os._exit(0)


if __name__ == "__main__":
    main()
