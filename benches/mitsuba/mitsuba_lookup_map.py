#!/usr/bin/env python3
"""Writes a lat-long map that our lookup reads as Mitsuba 3 reads the original.

    mitsuba_lookup_map.py SRC.exr DST.exr [K]

A diagnostic for benches/mitsuba/run_envmap_comparison.sh, not part of the renderer. Our
lookup puts texel row j at v = (j + 1/2)/H (texel centres, y = v*H - 1/2); Mitsuba's envmap
puts it at v = j/(H - 1) (y = v*(H - 1)); columns agree. DST has K*H rows (default K = 4):
row k holds Mitsuba's vertical interpolation of SRC at v = (k + 1/2)/(K*H), so that our
bilinear lookup of DST differs from Mitsuba's lookup of SRC only by the re-interpolation
between DST's rows. Rendering ours with DST and Mitsuba with SRC compares the two renderers
with the lookup convention taken out. Needs the benchmark venv (mitsuba, numpy).
"""
import sys

import mitsuba as mi
import numpy as np


def main(argv):
    if len(argv) not in (2, 3):
        sys.exit(__doc__)
    src, dst = argv[0], argv[1]
    k = int(argv[2]) if len(argv) == 3 else 4
    if k < 1:
        sys.exit("K must be at least 1")
    mi.set_variant("scalar_rgb")
    a = np.array(mi.Bitmap(src).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False))
    h = a.shape[0]
    if h < 2:
        sys.exit(f"{src}: needs at least 2 rows")
    y = (np.arange(k * h) + 0.5) / (k * h) * (h - 1)
    y0 = np.minimum(np.floor(y).astype(int), h - 2)
    f = (y - y0)[:, None, None]
    out = (1 - f) * a[y0] + f * a[y0 + 1]
    mi.Bitmap(out.astype(np.float32)).write(dst)
    print(f"{src} {a.shape[1]}x{h} -> {dst} {a.shape[1]}x{k * h}")


if __name__ == "__main__":
    main(sys.argv[1:])
