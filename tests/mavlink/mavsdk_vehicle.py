"""MAVSDK as the autopilot: a MissionRawServer (system 1, component 1) on a link, which takes
missions uploaded to it. Writes each mission it receives (MAVSDK's own view of the MAVLink
items) as JSON to --out, then waits to be stopped (or --seconds).

python mavsdk_vehicle.py --url udpin://127.0.0.1:PORT --out received.json --seconds S
"""
import argparse
import json
import os
import tempfile
import threading
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw_server import MissionRawServer

from jsonsafe import plain



def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    sdk.add_any_connection(args.url)
    server = MissionRawServer(sdk.server_component())
    lock = threading.Lock()
    received = []

    def on_mission(result, plan, _ud=None):
        items = [[i.seq, i.frame, i.command, i.param1, i.param2, i.param3, i.param4,
                  i.x, i.y, i.z, i.autocontinue, i.mission_type] for i in plan.mission_items]
        with lock:
            received.append({"result": str(result), "items": items})
            fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)))
            with os.fdopen(fd, "w") as f:
                json.dump(plain(received), f)
            os.replace(tmp, args.out)

    server.subscribe_incoming_mission(on_mission)
    time.sleep(args.seconds)
    os._exit(0)


if __name__ == "__main__":
    main()
