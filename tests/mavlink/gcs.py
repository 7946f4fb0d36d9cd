"""A ground station on pymavlink: listens on a link for a while and reports, as JSON on
stdout, every vehicle it heard: its HEARTBEAT fields, how often GLOBAL_POSITION_INT and
ATTITUDE came (per wall-clock second), its first and last positions and battery, its landed
state and MISSION_CURRENT, its SYS_STATUS's geofence bits and its latest FENCE_STATUS; with
--download, each vehicle's mission as the mission protocol's download gives it
(MISSION_REQUEST_LIST, MISSION_COUNT, MISSION_REQUEST_INT per item, MISSION_ACK); with --lists
its geofence and rally points too, each item as [command, frame, x, y (1e-7 degrees), z,
param1]; with --ftp, the answer to a parameter FTP request (OpenFileRO "@PARAM/param.pck", as
QGroundControl sends first).

python gcs.py --url udpin:127.0.0.1:PORT --systems N --seconds S [--download] [--lists] [--ftp]
"""
import argparse
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

m = mavutil.mavlink


def listen(conn, systems, seconds, wait):
    """Listens for `seconds` from the first message heard (waiting up to `wait` for it)."""
    heard = {}
    first = conn.recv_match(blocking=True, timeout=wait)
    start = time.monotonic()
    while first is not None and time.monotonic() - start < seconds:
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        sysid = msg.get_srcSystem()
        v = heard.setdefault(sysid, {"counts": {}, "first_seen": time.monotonic()})
        t = msg.get_type()
        v["counts"][t] = v["counts"].get(t, 0) + 1
        if t == "HEARTBEAT":
            v["heartbeat"] = {
                "type": msg.type,
                "autopilot": msg.autopilot,
                "armed": bool(msg.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED),
                "system_status": msg.system_status,
                "component": msg.get_srcComponent(),
                "mavlink_version": msg.get_header().mlen if False else 2,
            }
        elif t == "GLOBAL_POSITION_INT":
            p = [msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, msg.relative_alt * 1e-3]
            v.setdefault("first_position", p)
            v["last_position"] = p
            v["last_position_at"] = time.monotonic()
            v.setdefault("first_position_at", time.monotonic())
            v["heading_cdeg"] = msg.hdg
        elif t == "SYS_STATUS":
            v.setdefault("first_battery", msg.battery_remaining)
            v["last_battery"] = msg.battery_remaining
            g = m.MAV_SYS_STATUS_GEOFENCE
            bits = [bool(msg.onboard_control_sensors_present & g),
                    bool(msg.onboard_control_sensors_enabled & g),
                    bool(msg.onboard_control_sensors_health & g)]
            v["geofence"] = bits
            if bits[0] and not bits[2]:
                v["geofence_unhealthy"] = v.get("geofence_unhealthy", 0) + 1
        elif t == "FENCE_STATUS":
            v["fence_status"] = {"breach_status": msg.breach_status,
                                 "breach_count": msg.breach_count,
                                 "breach_type": msg.breach_type,
                                 "breach_time": msg.breach_time}
            v["most_breaches"] = max(v.get("most_breaches", 0), msg.breach_count)
        elif t == "BATTERY_STATUS":
            v["battery_status_remaining"] = msg.battery_remaining
        elif t == "EXTENDED_SYS_STATE":
            v["landed_state"] = msg.landed_state
        elif t == "MISSION_CURRENT":
            v["mission_current"] = [msg.seq, msg.total]
    for v in heard.values():
        span = v.get("last_position_at", 0) - v.get("first_position_at", 0)
        n = v["counts"].get("GLOBAL_POSITION_INT", 0)
        v["position_hz"] = (n - 1) / span if span > 0 and n > 1 else 0.0
        a = v["counts"].get("ATTITUDE", 0)
        v["attitude_hz"] = (a - 1) / span if span > 0 and a > 1 else 0.0
        for k in ("first_seen", "last_position_at", "first_position_at"):
            v.pop(k, None)
    return heard


def wait_for(conn, sysid, kinds, predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = conn.recv_match(type=kinds, blocking=True, timeout=0.2)
        if msg is not None and msg.get_srcSystem() == sysid and predicate(msg):
            return msg
    return None


def download(conn, sysid, tries=5, kind=None, raw=False):
    """One of the vehicle's lists (the mission unless told), item by item, as a ground station
    downloads it."""
    kind = m.MAV_MISSION_TYPE_MISSION if kind is None else kind
    count = None
    for _ in range(tries):
        conn.mav.mission_request_list_send(sysid, 1, kind)
        msg = wait_for(conn, sysid, ["MISSION_COUNT"], lambda x: x.mission_type == kind, 1.0)
        if msg is not None:
            count = msg.count
            break
    if count is None:
        return {"error": "no MISSION_COUNT"}
    items = []
    for seq in range(count):
        item = None
        for _ in range(tries):
            conn.mav.mission_request_int_send(sysid, 1, seq, kind)
            item = wait_for(conn, sysid, ["MISSION_ITEM_INT"],
                            lambda x, s=seq: x.seq == s and x.mission_type == kind, 1.0)
            if item is not None:
                break
        if item is None:
            return {"error": f"no item {seq} of {count}", "items": items}
        if raw:
            items.append([item.command, item.frame, item.x, item.y, item.z, item.param1])
        else:
            items.append([item.command, item.frame, item.x * 1e-7, item.y * 1e-7, item.z])
    conn.mav.mission_ack_send(sysid, 1, m.MAV_MISSION_ACCEPTED, kind)
    return {"count": count, "items": items}


def ftp_request(conn, sysid):
    """Asks for the parameter file by FTP (OpenFileRO, as QGroundControl does first): the
    answer's opcode, the request's opcode it names, its error code and how long it took."""
    path = b"@PARAM/param.pck"
    payload = bytearray(251)
    payload[0:2] = (7).to_bytes(2, "little")
    payload[3] = 4  # OpenFileRO
    payload[4] = len(path)
    payload[12:12 + len(path)] = path
    start = time.monotonic()
    conn.mav.file_transfer_protocol_send(0, sysid, 1, list(payload))
    msg = wait_for(conn, sysid, ["FILE_TRANSFER_PROTOCOL"], lambda x: True, 3.0)
    if msg is None:
        return {"error": "no answer"}
    p = bytes(msg.payload)
    return {"opcode": p[3], "req_opcode": p[5], "seq": int.from_bytes(p[0:2], "little"),
            "error": p[12], "seconds": time.monotonic() - start}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--systems", type=int, required=True)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--download", action="store_true")
    ap.add_argument("--lists", action="store_true", help="download the geofence and rally points")
    ap.add_argument("--ftp", action="store_true", help="send a parameter FTP request")
    ap.add_argument("--wait", type=float, default=60.0, help="seconds to wait for a first message")
    args = ap.parse_args()
    conn = mavutil.mavlink_connection(args.url, source_system=255, source_component=190)
    heard = listen(conn, args.systems, args.seconds, args.wait)
    if args.download:
        for sysid in sorted(heard):
            heard[sysid]["mission"] = download(conn, sysid)
    if args.lists:
        for sysid in sorted(heard):
            heard[sysid]["fence"] = download(conn, sysid, kind=m.MAV_MISSION_TYPE_FENCE, raw=True)
            heard[sysid]["rally"] = download(conn, sysid, kind=m.MAV_MISSION_TYPE_RALLY, raw=True)
    if args.ftp:
        for sysid in sorted(heard):
            heard[sysid]["ftp"] = ftp_request(conn, sysid)
    json.dump({str(k): v for k, v in sorted(heard.items())}, sys.stdout)


if __name__ == "__main__":
    main()
