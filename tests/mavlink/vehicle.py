"""Vehicles on pymavlink: each system id heartbeats at 1 Hz as a PX4 quadrotor and takes the
mission protocol as an autopilot does (an upload of the mission, geofence or rally points:
MISSION_COUNT, a MISSION_REQUEST_INT per item, MISSION_ACK; a download of what it holds).
With --fly, each also flies a circle of 150 m about LAT,LON at ALT metres above the datum and
sends GLOBAL_POSITION_INT at 5 Hz and SYS_STATUS with a battery that falls.

Faults, for the uploader's tests: --drop-every K (every K-th message it would send is not
sent), --duplicate (every message is sent twice), --nack (refuses every upload with
MAV_MISSION_ERROR), --silent (heartbeats only: never answers the protocol).

Whenever an upload completes, and on exit (after --seconds), it writes what it holds, per
system id and list, as JSON to --out (atomically).

python vehicle.py --url udpin:127.0.0.1:PORT --sysids 1,2 --seconds S --out held.json
"""
import argparse
import json
import math
import os
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from jsonsafe import plain  # noqa: E402

m = mavutil.mavlink



class Radio:
    """Sends as one system id at a time, with the faults asked for."""

    def __init__(self, conn, drop_every, duplicate):
        self.conn = conn
        self.drop_every = drop_every
        self.duplicate = duplicate
        self.sent = 0
        self.dropped = 0

    def send(self, sysid, build):
        self.conn.mav.srcSystem = sysid
        self.conn.mav.srcComponent = 1
        for _ in range(2 if self.duplicate else 1):
            self.sent += 1
            if self.drop_every and self.sent % self.drop_every == 0:
                self.dropped += 1
                continue
            build(self.conn.mav)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--sysids", default="1")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--out")
    ap.add_argument("--drop-every", type=int, default=0)
    ap.add_argument("--duplicate", action="store_true")
    ap.add_argument("--nack", action="store_true")
    ap.add_argument("--silent", action="store_true")
    ap.add_argument("--fly", help="LAT,LON,ALT")
    args = ap.parse_args()
    sysids = [int(s) for s in args.sysids.split(",")]
    conn = mavutil.mavlink_connection(args.url, source_system=sysids[0], source_component=1)
    radio = Radio(conn, args.drop_every, args.duplicate)
    held = {s: {0: [], 1: [], 2: []} for s in sysids}
    # (sysid, mission_type) -> [count, items, requester (system, component), last request time]
    incoming = {}
    finished = {}  # (sysid, mission_type) -> count of the last upload taken
    fly = [float(x) for x in args.fly.split(",")] if args.fly else None

    def save():
        if not args.out:
            return
        tmp = args.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(plain({"held": {str(s): {str(k): v for k, v in lists.items()} for s, lists in held.items()},
                       "unfinished": [list(k) for k in incoming],
                       "sent": radio.sent, "dropped": radio.dropped}), f)
        os.replace(tmp, args.out)

    start = time.monotonic()
    next_beat = 0.0
    next_position = 0.0
    while time.monotonic() - start < args.seconds:
        now = time.monotonic() - start
        if now >= next_beat:
            next_beat = now + 1.0
            for s in sysids:
                radio.send(s, lambda mav: mav.heartbeat_send(
                    m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4,
                    m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_SAFETY_ARMED,
                    (4 << 16) | (4 << 24), m.MAV_STATE_ACTIVE))
                if fly:
                    battery = max(0, 100 - int(now))
                    radio.send(s, lambda mav, b=battery: mav.sys_status_send(
                        0, 0, 0, 500, 15000, -1, b, 0, 0, 0, 0, 0, 0))
        if fly and now >= next_position:
            next_position = now + 0.2
            for k, s in enumerate(sysids):
                a = 0.1 * now + k * 2 * math.pi / len(sysids)
                lat = fly[0] + 150 * math.sin(a) / 111320.0
                lon = fly[1] + 150 * math.cos(a) / (111320.0 * math.cos(math.radians(fly[0])))
                radio.send(s, lambda mav, la=lat, lo=lon: mav.global_position_int_send(
                    int(now * 1000), int(la * 1e7), int(lo * 1e7), int(fly[2] * 1000),
                    50000, 0, 0, 0, 0))
        # As an autopilot does, ask again for the first missing item when the ground station
        # has been quiet a while (its item, or our request, was lost).
        for (s, mt), entry in incoming.items():
            if now - entry[3] > 0.25:
                entry[3] = now
                first = next(k for k, it in enumerate(entry[1]) if it is None)
                radio.send(s, lambda mav, q=first, e=entry, mt=mt: mav.mission_request_int_send(
                    e[2][0], e[2][1], q, mt))
        msg = conn.recv_match(blocking=True, timeout=0.05)
        if msg is None or msg.get_type() == "BAD_DATA" or args.silent:
            continue
        target = getattr(msg, "target_system", None)
        if target not in held:
            continue
        t = msg.get_type()
        mtype = getattr(msg, "mission_type", 0)
        if t == "MISSION_COUNT":
            if args.nack:
                radio.send(target, lambda mav: mav.mission_ack_send(
                    msg.get_srcSystem(), msg.get_srcComponent(), m.MAV_MISSION_ERROR, mtype))
                continue
            incoming[(target, mtype)] = [msg.count, [None] * msg.count,
                                         (msg.get_srcSystem(), msg.get_srcComponent()), now]
            finished.pop((target, mtype), None)
            if msg.count == 0:
                held[target][mtype] = []
                radio.send(target, lambda mav: mav.mission_ack_send(
                    msg.get_srcSystem(), msg.get_srcComponent(), m.MAV_MISSION_ACCEPTED, mtype))
            else:
                radio.send(target, lambda mav: mav.mission_request_int_send(
                    msg.get_srcSystem(), msg.get_srcComponent(), 0, mtype))
        elif t == "MISSION_ITEM_INT" and finished.get((target, mtype)) == msg.seq + 1:
            # The last item again: our ACK was lost; say it again.
            radio.send(target, lambda mav: mav.mission_ack_send(
                msg.get_srcSystem(), msg.get_srcComponent(), m.MAV_MISSION_ACCEPTED, mtype))
        elif t == "MISSION_ITEM_INT" and (target, mtype) in incoming:
            entry = incoming[(target, mtype)]
            count, items = entry[0], entry[1]
            if msg.seq >= count or items[msg.seq] is not None:
                continue  # a duplicate or stray item: ignored, as an autopilot does
            items[msg.seq] = [msg.frame, msg.command, msg.param1, msg.param2, msg.param3,
                              msg.param4, msg.x, msg.y, msg.z, msg.autocontinue]
            entry[3] = now
            missing = [k for k, it in enumerate(items) if it is None]
            if missing:
                radio.send(target, lambda mav, q=missing[0]: mav.mission_request_int_send(
                    msg.get_srcSystem(), msg.get_srcComponent(), q, mtype))
            else:
                held[target][mtype] = items
                finished[(target, mtype)] = count
                del incoming[(target, mtype)]
                save()
                radio.send(target, lambda mav: mav.mission_ack_send(
                    msg.get_srcSystem(), msg.get_srcComponent(), m.MAV_MISSION_ACCEPTED, mtype))
        elif t == "MISSION_REQUEST_LIST":
            radio.send(target, lambda mav: mav.mission_count_send(
                msg.get_srcSystem(), msg.get_srcComponent(), len(held[target][mtype]), mtype))
        elif t == "MISSION_REQUEST_INT":
            items = held[target][mtype]
            if msg.seq < len(items):
                f, c, p1, p2, p3, p4, x, y, z, ac = items[msg.seq]
                radio.send(target, lambda mav: mav.mission_item_int_send(
                    msg.get_srcSystem(), msg.get_srcComponent(), msg.seq, f, c, 0, ac,
                    p1, p2, p3, p4, x, y, z, mtype))
    save()


if __name__ == "__main__":
    main()
