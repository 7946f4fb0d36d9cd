#!/usr/bin/env python3
"""Regenerates terrain/fuji_utm54n_30m.tif, the project's Mt Fuji DEM, byte for byte.

Source: raster_loader/tests/fixtures/fuji.tif inside the PyPI source distribution
raster-loader==0.3.1 (BSD-3-Clause): float32, 2254 x 1449 posts of about 30 m, NAD83(MA11) / UTM
zone 54N (EPSG:8692), no-data -32767. This script crops a fixed window of posts out of it, with no
resampling, and writes it as an uncompressed, stripped float32 GeoTIFF with the same CRS, pixel
scale and no-data value and a tie point moved to the window's corner.

The window (columns 690..1495, rows 98..640 of the source) covers lon 138.57-138.83 E and
lat 35.28-35.42 N: the paper's box (138.6-138.8 E, 35.3-35.4 N) plus about 2.5 km around it, so
every task space has surrounding terrain for the app to draw. A test checks that coverage.

Usage: python3 terrain/make_fuji_dem.py [path/to/raster-loader-0.3.1.tar.gz]
Without an argument the source distribution is downloaded with pip (needs PyPI). Standard library
only.
"""

import hashlib
import os
import struct
import subprocess
import sys
import tarfile
import tempfile

SDIST = "raster-loader==0.3.1"
MEMBER = "raster-loader-0.3.1/raster_loader/tests/fixtures/fuji.tif"
SOURCE_SHA256 = "c18dea5e4143035d838b8e0625fbe89ae62aa2241380ba8f564c1401002d4f5d"
COL0, ROWS0 = 690, 98
WIDTH, HEIGHT = 805, 542
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fuji_utm54n_30m.tif")
ROWS_PER_STRIP = 16


def fetch_sdist(workdir):
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
         "--no-binary", ":all:", "-d", workdir, SDIST],
        check=True,
    )
    return os.path.join(workdir, "raster-loader-0.3.1.tar.gz")


def read_source(sdist):
    with tarfile.open(sdist) as tar:
        data = tar.extractfile(MEMBER).read()
    digest = hashlib.sha256(data).hexdigest()
    if digest != SOURCE_SHA256:
        sys.exit(f"{MEMBER}: sha256 {digest}, expected {SOURCE_SHA256}")
    return data


def parse_ifd(data):
    if data[:4] != b"II*\x00":
        sys.exit("expected a little-endian classic TIFF")
    (offset,) = struct.unpack_from("<I", data, 4)
    (count,) = struct.unpack_from("<H", data, offset)
    sizes = {1: 1, 2: 1, 3: 2, 4: 4, 12: 8}
    codes = {1: "B", 2: "s", 3: "H", 4: "I", 12: "d"}
    tags = {}
    for i in range(count):
        tag, typ, n, value = struct.unpack_from("<HHII", data, offset + 2 + 12 * i)
        size = sizes[typ] * n
        start = offset + 2 + 12 * i + 8 if size <= 4 else value
        raw = data[start:start + size]
        if typ == 2:
            tags[tag] = raw
        else:
            tags[tag] = struct.unpack("<" + codes[typ] * n, raw)
    return tags


def crop(data, tags):
    width, height = tags[256][0], tags[257][0]
    assert tags[258] == (32,) and tags[339] == (3,), "expected float32 samples"
    assert tags[259] == (1,), "expected an uncompressed source"
    assert tags[277] == (1,) and tags[284] == (1,), "expected one band"
    offsets, counts, rows_per_strip = tags[273], tags[279], tags[278][0]
    row_bytes = width * 4
    rows = []
    for r in range(ROWS0, ROWS0 + HEIGHT):
        strip, within = divmod(r, rows_per_strip)
        start = offsets[strip] + within * row_bytes
        assert within * row_bytes + row_bytes <= counts[strip]
        rows.append(data[start + COL0 * 4:start + (COL0 + WIDTH) * 4])
    assert COL0 + WIDTH <= width and ROWS0 + HEIGHT <= height
    return b"".join(rows)


def write_geotiff(pixels, tags):
    scale = tags[33550]
    tie = tags[33922]
    new_tie = (0.0, 0.0, 0.0, tie[3] + COL0 * scale[0], tie[4] - ROWS0 * scale[1], 0.0)
    geokeys = tags[34735]
    ascii_params = tags[34737]
    nodata = tags[42113]
    strips = [(r, min(ROWS_PER_STRIP, HEIGHT - r)) for r in range(0, HEIGHT, ROWS_PER_STRIP)]
    row_bytes = WIDTH * 4

    # Layout: header, pixel strips, then the IFD's out-of-line values, then the IFD.
    out = bytearray(b"II*\x00\x00\x00\x00\x00")
    strip_offsets, strip_counts = [], []
    for r, n in strips:
        strip_offsets.append(len(out))
        strip_counts.append(n * row_bytes)
        out += pixels[r * row_bytes:(r + n) * row_bytes]

    entries = []  # (tag, type, count, packed values)
    def add(tag, typ, values):
        code = {2: "s", 3: "H", 4: "I", 12: "d"}[typ]
        if typ == 2:
            packed = values
            n = len(values)
        else:
            packed = struct.pack("<" + code * len(values), *values)
            n = len(values)
        entries.append((tag, typ, n, packed))

    add(256, 3, (WIDTH,))
    add(257, 3, (HEIGHT,))
    add(258, 3, (32,))
    add(259, 3, (1,))
    add(262, 3, (1,))
    add(273, 4, strip_offsets)
    add(277, 3, (1,))
    add(278, 3, (ROWS_PER_STRIP,))
    add(279, 4, strip_counts)
    add(284, 3, (1,))
    add(339, 3, (3,))
    add(33550, 12, scale)
    add(33922, 12, new_tie)
    add(34735, 3, geokeys)
    add(34737, 2, ascii_params)
    add(42113, 2, nodata)

    values_at = {}
    for tag, typ, n, packed in entries:
        if len(packed) > 4:
            if len(out) % 2:
                out += b"\x00"
            values_at[tag] = len(out)
            out += packed
    if len(out) % 2:
        out += b"\x00"
    ifd_offset = len(out)
    out += struct.pack("<H", len(entries))
    for tag, typ, n, packed in sorted(entries):
        if len(packed) > 4:
            out += struct.pack("<HHII", tag, typ, n, values_at[tag])
        else:
            out += struct.pack("<HHI", tag, typ, n) + packed.ljust(4, b"\x00")
    out += struct.pack("<I", 0)
    struct.pack_into("<I", out, 4, ifd_offset)
    return bytes(out)


def main():
    with tempfile.TemporaryDirectory() as workdir:
        sdist = sys.argv[1] if len(sys.argv) > 1 else fetch_sdist(workdir)
        data = read_source(sdist)
    tags = parse_ifd(data)
    result = write_geotiff(crop(data, tags), tags)
    tmp = OUT + ".tmp"
    with open(tmp, "wb") as f:
        f.write(result)
    os.replace(tmp, OUT)
    print(f"{OUT}: {len(result)} bytes, sha256 {hashlib.sha256(result).hexdigest()}")


if __name__ == "__main__":
    main()
