#!/usr/bin/python3
"""Writes crates/core/src/terrain/datum/shifts.rs: for each common datum, the Helmert
transformations to WGS 84 that PROJ chooses between without grid files, in PROJ's order, with
their EPSG codes, names, accuracies, areas of use (bounding boxes, as PROJ tests them) and
parameters as PROJ's +towgs84 takes them (position vector rotations, arc-seconds, ppm).

Run once, from the repository root, with Debian's PROJ (apt install proj-bin):

    /usr/bin/python3 terrain/make-datum-shifts.py
    /usr/bin/python3 terrain/make-datum-shifts.py --check 40   # and compare with cs2cs

`--check N` then draws N seeded points in each datum's areas and compares the transformation
the table and `DatumShifts::choose`'s rule (repeated here) pick with the one `cs2cs` uses
there without grid files (`PROJ_DEBUG=2`, PROJ_DATA holding proj.db alone); it last found
960 of 960 alike.

PROJ's candidates and their order come from `projinfo -s EPSG:G -t EPSG:4326 --spatial-test
intersects --summary`; a candidate that needs a grid file (missing or not), a concatenated
operation, PROJ's ballpark and a method +towgs84 cannot express (Molodensky-Badekas) is left
out, as PROJ leaves out a candidate whose grid is missing. The parameters come from PROJ's
database, proj.db.
"""

import os
import re
import sqlite3
import subprocess

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "crates", "core", "src", "terrain", "datum", "shifts.rs")
DB = "/usr/share/proj/proj.db"

# The geographic CRSs of the common datums that PROJ shifts by region without grids.
GEOGRAPHIC = [
    4267,  # NAD27
    4230,  # ED50
    4301,  # Tokyo
    4277,  # OSGB36
    4284,  # Pulkovo 1942
    4618,  # SAD69
    4202,  # AGD66
    4203,  # AGD84
    4265,  # Monte Mario
    4289,  # Amersfoort
    4314,  # DHDN
    4156,  # S-JTSK
    4272,  # NZGD49
    4210,  # Arc 1960
    4240,  # Indian 1975
    4214,  # Beijing 1954
]

GEOCENTRIC_TRANSLATIONS = 9603
POSITION_VECTOR = 9606
COORDINATE_FRAME = 9607
ARC_SECOND_RAD = 4.848136811095355e-06


def candidates(code):
    """PROJ's candidate operations, in its order: (code, name, accuracy, area) per line."""
    out = subprocess.run(
        ["projinfo", "-s", f"EPSG:{code}", "-t", "EPSG:4326", "--spatial-test", "intersects",
         "--summary"],
        check=True, capture_output=True, text=True,
    ).stdout
    for line in out.splitlines()[1:]:
        m = re.match(r"^EPSG:(\d+), (.*?), ([\d.]+) m, (.*)$", line)
        if m is None or "grid missing" in line:
            continue
        yield int(m.group(1)), m.group(2)


def unit(db, code):
    return db.execute("select conv_factor from unit_of_measure where auth_name='EPSG' and "
                      "code=?", (str(code),)).fetchone()[0]


def main():
    db = sqlite3.connect(DB)
    said = subprocess.run(["projinfo"], capture_output=True, text=True)
    release = next((l for l in (said.stdout + said.stderr).splitlines() if l.startswith("Rel.")),
                   "")
    version = "PROJ " + release.split(",")[0].removeprefix("Rel. ")
    datums = []
    for g in GEOGRAPHIC:
        name, datum = db.execute(
            "select name, datum_code from geodetic_crs where auth_name='EPSG' and code=?",
            (str(g),)).fetchone()
        datum_name, ellipsoid = db.execute(
            "select name, ellipsoid_code from geodetic_datum where auth_name='EPSG' and code=?",
            (str(datum),)).fetchone()
        a, uom, rf, b = db.execute(
            "select semi_major_axis, uom_code, inv_flattening, semi_minor_axis from ellipsoid "
            "where auth_name='EPSG' and code=?", (str(ellipsoid),)).fetchone()
        scale = unit(db, uom)
        shape = f"+a={a * scale!r} +rf={rf!r}" if rf else f"+a={a * scale!r} +b={b * scale!r}"
        aliases = [datum_name, name] + [r[0] for r in db.execute(
            "select alt_name from alias_name where table_name='geodetic_datum' and "
            "auth_name='EPSG' and code=?", (str(datum),))]
        aliases = list(dict.fromkeys(aliases))
        shifts = []
        for code, op_name in candidates(g):
            row = db.execute(
                "select method_code, accuracy, tx, ty, tz, translation_uom_code, rx, ry, rz, "
                "rotation_uom_code, scale_difference, scale_difference_uom_code, deprecated "
                "from helmert_transformation_table where auth_name='EPSG' and code=?",
                (str(code),)).fetchone()
            if row is None:
                continue  # a grid, a concatenation: not a Helmert shift
            method, accuracy, tx, ty, tz, t_uom, rx, ry, rz, r_uom, s, s_uom, deprecated = row
            if deprecated or int(method) not in (
                    GEOCENTRIC_TRANSLATIONS, POSITION_VECTOR, COORDINATE_FRAME):
                continue
            t = unit(db, t_uom)
            params = [tx * t, ty * t, tz * t]
            if int(method) != GEOCENTRIC_TRANSLATIONS:
                r = unit(db, r_uom) / ARC_SECOND_RAD
                rot = [rx * r, ry * r, rz * r]
                if int(method) == COORDINATE_FRAME:
                    rot = [-x for x in rot]
                params += rot + [s * unit(db, s_uom) / 1e-6]
            else:
                params += [0.0, 0.0, 0.0, 0.0]
            extents = db.execute(
                "select e.description, e.west_lon, e.south_lat, e.east_lon, e.north_lat from usage u "
                "join extent e on e.auth_name=u.extent_auth_name and e.code=u.extent_code "
                "where u.object_table_name='helmert_transformation' and u.object_auth_name="
                "'EPSG' and u.object_code=?", (str(code),)).fetchall()
            area_name, w, s_, e, n = extents[0]
            shifts.append((code, op_name, accuracy, [w, s_, e, n],
                           "- offshore" in area_name, params))
        datums.append((name, datum, g, shape, aliases, shifts))

    def f(x):
        return repr(float(x))

    lines = [
        "//! Generated by terrain/make-datum-shifts.py from " + version + "'s database: do not",
        "//! edit. For each common datum, the Helmert transformations to WGS 84 that PROJ",
        "//! chooses between without grid files, in PROJ's order (see `DatumShifts::choose`).",
        "",
        "use super::{DatumShifts, Shift};",
        "",
        "pub const DATUMS: &[DatumShifts] = &[",
    ]
    for name, datum, g, shape, aliases, shifts in datums:
        lines += [
            "    DatumShifts {",
            f"        name: {name!r},".replace("'", '"'),
            f"        datum_epsg: {datum},",
            f"        geographic_epsg: {g},",
            f'        ellipsoid: "{shape}",',
            "        names: &[" + ", ".join(f'"{a}"' for a in aliases) + "],",
            "        shifts: &[",
        ]
        for code, op_name, accuracy, area, offshore, params in shifts:
            lines += [
                "            Shift {",
                f"                epsg: {code},",
                f'                name: "{op_name}",',
                f"                accuracy_m: {f(accuracy)},",
                "                area: [" + ", ".join(f(v) for v in area) + "],",
                f"                offshore: {'true' if offshore else 'false'},",
                "                towgs84: [" + ", ".join(f(v) for v in params) + "],",
                "            },",
            ]
        lines += ["        ],", "    },"]
    lines += ["];", ""]
    with open(OUT, "w") as out:
        out.write("\n".join(lines))
    # As `cargo fmt` leaves it.
    subprocess.run(["rustfmt", "--edition", "2024", OUT], check=True)
    print(f"{OUT}: {len(datums)} datums, {sum(len(d[5]) for d in datums)} shifts")


def check(points):
    """Compares the table's choice with cs2cs's at `points` seeded points per datum."""
    import random
    import shutil
    import sys
    import tempfile
    bare = tempfile.mkdtemp()
    for f in ("proj.db", "proj.ini"):
        shutil.copyfile(os.path.join("/usr/share/proj", f), os.path.join(bare, f))
    env = dict(os.environ, PROJ_DEBUG="2", PROJ_DATA=bare, PROJ_NETWORK="OFF")
    text = open(OUT).read()
    rng = random.Random(7)
    agree = total = 0
    for block in text.split("DatumShifts {")[1:]:
        g = int(re.search(r"geographic_epsg: (\d+)", block).group(1))
        shifts = []
        for sb in block.split("Shift {")[1:]:
            area = [float(v) for v in re.search(r"area: \[([^\]]+)\]", sb).group(1).split(",")]
            shifts.append((re.search(r'name: "([^"]+)"', sb).group(1),
                           float(re.search(r"accuracy_m: ([-\d.e]+)", sb).group(1)), area,
                           "offshore: true" in sb))

        def covers(a, lon, lat):
            w, s, e, n = a
            return ((w <= lon <= e) if w <= e else (lon >= w or lon <= e)) and s <= lat <= n

        def better(a, b):
            inside = a[2][0] > b[2][0] and a[2][1] > b[2][1] and a[2][2] < b[2][2] and \
                a[2][3] < b[2][3]
            return a[1] < b[1] or (a[1] == b[1] and inside)

        for _ in range(points):
            w, s, e, n = rng.choice(shifts)[2]
            e = e + 360 if w > e else e
            lon, lat = rng.uniform(w, e), rng.uniform(s, n)
            lon = lon - 360 if lon > 180 else lon
            best = None
            for sh in shifts:
                if covers(sh[2], lon, lat) and (best is None or (not sh[3] and better(sh, best))):
                    best = sh
            out = subprocess.run(["cs2cs", f"EPSG:{g}", "EPSG:4326"], input=f"{lat} {lon}\n",
                                 capture_output=True, text=True, env=env)
            used = re.findall(r"Using coordinate operation (.*?)(?: as a fallback.*)?$",
                              out.stderr, re.M)
            total += 1
            if best is not None and used and used[-1].strip() == best[0]:
                agree += 1
            else:
                print(f"EPSG:{g} at {lon:.3f}, {lat:.3f}: cs2cs {used[-1:]}, the table "
                      f"{best and best[0]}")
    print(f"{agree} of {total} alike")


if __name__ == "__main__":
    import sys
    if len(sys.argv) == 3 and sys.argv[1] == "--check":
        check(int(sys.argv[2]))
    else:
        main()
