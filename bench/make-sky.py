#!/usr/bin/env python3
"""Write examples/sky-sun.hdr: a 512 x 256 latitude-longitude sky with a small bright sun, for
examples/rgl-envmap.toml (pure Python 3, no numpy).

Units are linear RGB radiance. The sky is a gradient from a bright, nearly white horizon to a
blue zenith (about [0.35, 0.55, 0.95]) with a faint glow around the sun; below the horizon a
neutral ground of about 0.1-0.16. The sun is a disc of 1.5 degrees angular radius and radiance
about 4000 (warm white), 35 degrees above the horizon: it gives about two thirds of the light
on a horizontal surface. Pixels crossed by the disc's edge are supersampled, so that the sun's
power does not depend on where its edge falls.

The pixel directions follow gonio's envmap convention (Mitsuba 3's `envmap` emitter, see
crates/render/src/envmap.rs): pixel (i, j) of a W x H map lies at u = (i + 1/2) / W,
v = j / (H - 1); with phi = 2 pi u and theta = pi v its direction in the map's frame
(x', y' = up, z' = center) is (sin phi sin theta, cos theta, -cos phi sin theta). The example
scene's frame is up = +z, center = +y, so x' = up x center = -x. With the camera at
(0, -6, 1.9) looking towards +y, the sun stands behind the camera and to its left (azimuth 40
degrees from straight behind), so the spheres' shadows fall back and to the right, in view.

Scanlines are written with the new-style run-length encoding (rows of the ground and of the
sky away from the sun repeat), as Radiance does.

Usage: python3 bench/make-sky.py [output.hdr]
"""

import math
import os
import sys

WIDTH, HEIGHT = 512, 256
SUN_ELEVATION = math.radians(35.0)
# Horizontal direction towards the sun, measured from straight behind the camera (-y)
# towards its left (-x).
SUN_AZIMUTH = math.radians(40.0)
SUN_RADIUS = math.radians(1.5)
SUN_RADIANCE = (4000.0, 3800.0, 3400.0)
ZENITH = (0.35, 0.55, 0.95)
HORIZON = (0.95, 1.0, 1.05)
GROUND = (0.16, 0.16, 0.16)
GROUND_FAR = (0.10, 0.10, 0.10)
# Subsamples per pixel side where the sun's edge crosses a pixel.
SUPERSAMPLE = 8


def sun_direction():
    c = math.cos(SUN_ELEVATION)
    return (-math.sin(SUN_AZIMUTH) * c, -math.cos(SUN_AZIMUTH) * c, math.sin(SUN_ELEVATION))


def direction(u, v):
    """World direction of map coordinates (u, v) in the scene's frame (up +z, center +y)."""
    phi, theta = 2.0 * math.pi * u, math.pi * v
    lx = math.sin(phi) * math.sin(theta)
    ly = math.cos(theta)
    lz = -math.cos(phi) * math.sin(theta)
    # x' = -x, y' = +z, z' = +y.
    return (-lx, lz, ly)


def mix(a, b, t):
    return tuple(x + (y - x) * t for x, y in zip(a, b))


def angle(a, b):
    d = sum(x * y for x, y in zip(a, b))
    return math.acos(max(-1.0, min(1.0, d)))


def background(d, sun):
    """Sky and ground, without the sun's disc."""
    elevation = math.asin(max(-1.0, min(1.0, d[2])))
    if elevation >= 0.0:
        t = math.sqrt(elevation / (0.5 * math.pi))
        sky = mix(HORIZON, ZENITH, t)
        # A glow around the sun, stronger near it.
        g = 1.2 * math.exp(-angle(d, sun) / 0.2)
        return tuple(s + g * w for s, w in zip(sky, (1.0, 0.9, 0.7)))
    depression = -elevation / (0.5 * math.pi)
    ground = mix(GROUND, GROUND_FAR, depression)
    # A soft horizon (over about a degree), so that the map has no aliased edge.
    t = min(1.0, -elevation / math.radians(1.0))
    return mix(HORIZON, ground, t)


def pixel(i, j, sun):
    u, v = (i + 0.5) / WIDTH, j / (HEIGHT - 1)
    d = direction(u, v)
    base = background(d, sun)
    # The pixel spans about one pixel of angle around its lattice point: supersample the disc
    # there when the edge may cross it.
    step = math.pi / (HEIGHT - 1)
    if angle(d, sun) > SUN_RADIUS + 2.0 * step:
        return base
    inside = 0
    n = SUPERSAMPLE
    for a in range(n):
        for b in range(n):
            du = ((a + 0.5) / n - 0.5) / WIDTH
            dv = ((b + 0.5) / n - 0.5) / (HEIGHT - 1)
            if angle(direction(u + du, v + dv), sun) <= SUN_RADIUS:
                inside += 1
    f = inside / (n * n)
    return tuple(x + f * s for x, s in zip(base, SUN_RADIANCE))


def rgbe(p):
    """RGBE bytes: the largest channel's exponent, mantissas truncated (exact ldexp)."""
    m = max(p)
    if m < 1e-32:
        return (0, 0, 0, 0)
    _, e = math.frexp(m)
    return tuple(min(255, int(math.ldexp(c, 8 - e))) for c in p) + (e + 128,)


def rle_channel(ch):
    """New-style RLE of one channel of a scanline: runs of 3 or more repeat, else literals."""
    out = bytearray()
    x, w = 0, len(ch)
    while x < w:
        run = 1
        while x + run < w and run < 127 and ch[x + run] == ch[x]:
            run += 1
        if run >= 3:
            out += bytes((128 + run, ch[x]))
            x += run
            continue
        n = 0
        while x + n < w and n < 128:
            if x + n + 2 < w and ch[x + n] == ch[x + n + 1] == ch[x + n + 2]:
                break
            n += 1
        out.append(n)
        out += bytes(ch[x:x + n])
        x += n
    return out


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(os.path.abspath(__file__)), os.pardir, "examples", "sky-sun.hdr")
    path = os.path.normpath(path)
    sun = sun_direction()
    out = bytearray(b"#?RADIANCE\n# made by bench/make-sky.py\nFORMAT=32-bit_rle_rgbe\n\n")
    out += b"-Y %d +X %d\n" % (HEIGHT, WIDTH)
    total = [0.0, 0.0]  # irradiance on a horizontal surface: sun, everything
    for j in range(HEIGHT):
        row = [pixel(i, j, sun) for i in range(WIDTH)]
        px = [rgbe(p) for p in row]
        out += bytes((2, 2, WIDTH >> 8, WIDTH & 0xFF))
        for c in range(4):
            out += rle_channel([p[c] for p in px])
        # Solid angle of a pixel, for the summary.
        theta = math.pi * j / (HEIGHT - 1)
        dw = (2.0 * math.pi / WIDTH) * (math.pi / (HEIGHT - 1)) * math.sin(theta)
        for i, p in enumerate(row):
            d = direction((i + 0.5) / WIDTH, j / (HEIGHT - 1))
            if d[2] > 0.0:
                y = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
                total[1] += y * d[2] * dw
                if angle(d, sun) <= SUN_RADIUS + 2.0 * math.pi / (HEIGHT - 1):
                    total[0] += (y - 1.0) * d[2] * dw
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(out)
    os.replace(tmp, path)
    print("%s: %dx%d, %d bytes; horizontal irradiance (luminance) %.2f, the sun about %.0f%%"
          % (path, WIDTH, HEIGHT, len(out), total[1], 100.0 * total[0] / total[1]))


if __name__ == "__main__":
    main()
