"""MAVSDK as the ground station: connects to a link, waits for N systems, and reports, as
JSON on stdout, each system's id, whether MAVSDK takes it for an autopilot, and its first and
last position and battery from MAVSDK's telemetry plugin over a few seconds.

python mavsdk_telemetry.py --url udpin://127.0.0.1:PORT --systems N --seconds S
"""
import argparse
import json
import sys
import threading
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.telemetry import Telemetry


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--systems", type=int, required=True)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--wait", type=float, default=20.0)
    args = ap.parse_args()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    result = sdk.add_any_connection(args.url)
    end = time.monotonic() + args.wait
    while sdk.system_count() < args.systems and time.monotonic() < end:
        time.sleep(0.1)
    systems = sdk.get_systems()
    lock = threading.Lock()
    seen = {}
    plugins = []
    for system in systems:
        sysid = system.get_system_id()
        entry = seen.setdefault(sysid, {"autopilot": system.has_autopilot(), "positions": [], "batteries": []})
        telemetry = Telemetry(system)
        plugins.append(telemetry)

        def on_position(p, _ud=None, e=entry):
            with lock:
                e["positions"].append([p.latitude_deg, p.longitude_deg, p.absolute_altitude_m, p.relative_altitude_m])

        def on_battery(b, _ud=None, e=entry):
            with lock:
                e["batteries"].append(b.remaining_percent)

        telemetry.subscribe_position(on_position)
        telemetry.subscribe_battery(on_battery)
    time.sleep(args.seconds)
    with lock:
        out = {}
        for sysid, e in sorted(seen.items()):
            out[str(sysid)] = {
                "autopilot": e["autopilot"],
                "positions": len(e["positions"]),
                "first_position": e["positions"][0] if e["positions"] else None,
                "last_position": e["positions"][-1] if e["positions"] else None,
                "first_battery": e["batteries"][0] if e["batteries"] else None,
                "last_battery": e["batteries"][-1] if e["batteries"] else None,
            }
    json.dump({"connection": str(result), "systems": out}, sys.stdout)
    sys.stdout.flush()
    # MAVSDK's threads may outlive a tidy shutdown; the report is out.
    import os
    os._exit(0)


if __name__ == "__main__":
    main()
