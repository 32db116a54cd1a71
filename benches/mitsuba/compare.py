#!/usr/bin/env python3
"""Image metrics against a converged reference, and the comparison table.

  compare.py metrics IMAGE.exr REFERENCE.exr [--mask MASK.exr]   one image: JSON on stdout
  compare.py table RESULTS.jsonl --refs DIR [--out comparison.md]

Images are read with Mitsuba's own EXR reader (mi.Bitmap, scalar_rgb variant), as float32 RGB,
row 0 at the top. Metrics, with a the image and b the reference:

  relMSE        mean over pixels and channels of (a - b)^2 / (b^2 + 0.01)
  block relMSE  the same on the means of 8x8 pixel blocks (hides noise, shows bias)
  lum ratio     mean luminance (0.2126 R + 0.7152 G + 0.0722 B) of a / that of b
  mirrored      block relMSE of a flipped left-right (much lower than block relMSE = mirrored image)
  half-shifts   block relMSE of a shifted by +-1 pixel in x and y (the lowest one should be 0,0)

With a mask (an image whose first channel is the fraction of each pixel's camera rays that hit
a surface, from `cs184_to_mitsuba.py render --mask`), only the pixels whose every ray hit a
surface count: relMSE is the mean over them, block relMSE the mean over the 8x8 blocks made
only of them, and lum ratio is taken over them.

RESULTS.jsonl has one JSON object per render with at least: scene (name), renderer, spp, image,
wall_s (whole process), render_s (the render alone); rays when known; optionally reference (the
reference image, instead of DIR/SCENE_m5.exr) and mask (see above). The first row of each scene
whose renderer is `ours` is the baseline of the ratio columns.
"""

import argparse
import json
import os
import sys

import numpy as np

_MI = None


def _mi():
    global _MI
    if _MI is None:
        import mitsuba as mi

        mi.set_variant("scalar_rgb")
        _MI = mi
    return _MI


def read_exr(path):
    mi = _mi()
    bmp = mi.Bitmap(path)
    if bmp.pixel_format() == mi.Bitmap.PixelFormat.MultiChannel:
        # Our EXR files carry the film state beside R, G, B (film.count, film.lum.*): the
        # root layer is the image.
        bmp = dict(bmp.split())["<root>"]
    if bmp.pixel_format() != mi.Bitmap.PixelFormat.RGB or bmp.component_format() != mi.Struct.Type.Float32:
        bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    a = np.array(bmp, copy=True).astype(np.float64)
    if a.ndim == 2:
        a = a[:, :, None].repeat(3, axis=2)
    return a[:, :, :3]


def rel_mse(a, b):
    return float(np.mean((a - b) ** 2 / (b * b + 0.01)))


def block_means(a, k=8):
    h, w = a.shape[0] // k * k, a.shape[1] // k * k
    a = a[:h, :w]
    return a.reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))


def luminance(a):
    return float(np.mean(0.2126 * a[..., 0] + 0.7152 * a[..., 1] + 0.0722 * a[..., 2]))


def surface_mask(path):
    """Pixels whose every camera ray hit a surface (coverage image from --mask)."""
    return read_exr(path)[:, :, 0] >= 0.999


def masked_metrics(img, ref, mask):
    if img.shape != ref.shape or mask.shape != img.shape[:2]:
        raise ValueError(f"image is {img.shape[1]}x{img.shape[0]}, reference {ref.shape[1]}x{ref.shape[0]}, "
                         f"mask {mask.shape[1]}x{mask.shape[0]}")
    full = block_means(mask[:, :, None].astype(np.float64))[:, :, 0] == 1.0
    out = {
        "relmse": float(np.mean(((img - ref) ** 2 / (ref * ref + 0.01))[mask])),
        "block_relmse": float(np.mean(((block_means(img) - block_means(ref)) ** 2
                                       / (block_means(ref) ** 2 + 0.01))[full])),
        "lum": luminance(img[mask][None]),
        "ref_lum": luminance(ref[mask][None]),
        "surface_pixels": int(mask.sum()),
        "surface_blocks": int(full.sum()),
        "nan_or_inf": int(np.count_nonzero(~np.isfinite(img))),
    }
    out["lum_ratio"] = out["lum"] / out["ref_lum"]
    # The mirror and shift checks on the whole image (the background shows the map).
    whole = metrics(img, ref)
    for k in ("mirrored_block_relmse", "upside_down_block_relmse", "best_shift"):
        out[k] = whole[k]
    out["whole_block_relmse"] = whole["block_relmse"]
    return out


def metrics(img, ref, mask=None):
    if mask is not None:
        return masked_metrics(img, ref, mask)
    if img.shape != ref.shape:
        raise ValueError(f"image is {img.shape[1]}x{img.shape[0]}, reference {ref.shape[1]}x{ref.shape[0]}")
    rb = block_means(ref)
    out = {
        "relmse": rel_mse(img, ref),
        "block_relmse": rel_mse(block_means(img), rb),
        "lum": luminance(img),
        "ref_lum": luminance(ref),
        "mirrored_block_relmse": rel_mse(block_means(img[:, ::-1]), rb),
        "upside_down_block_relmse": rel_mse(block_means(img[::-1]), rb),
        "nan_or_inf": int(np.count_nonzero(~np.isfinite(img))),
    }
    out["lum_ratio"] = out["lum"] / out["ref_lum"]
    # One-pixel shifts (compared on the interior): the best should be no shift.
    best = None
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            s = np.roll(img, (dy, dx), axis=(0, 1))[8:-8, 8:-8]
            e = rel_mse(block_means(s), block_means(ref[8:-8, 8:-8]))
            if best is None or e < best[0]:
                best = (e, dx, dy)
    out["best_shift"] = [best[1], best[2]]
    return out


def _fmt(x, digits=3):
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if x == 0:
        return "0"
    if abs(x) >= 1e4 or abs(x) < 1e-2:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}" if abs(x) < 100 else f"{x:.0f}"


def table(rows):
    head = ("| scene | renderer | spp | time (s) | render (s) | samples/s | relMSE | block relMSE "
            "| lum ratio | render × relMSE | time ratio vs ours | error ratio vs ours |")
    lines = [head, "|" + "---|" * 3 + "---:|" * 9]
    base = {}
    for r in rows:
        if r["renderer"].startswith("ours") and r["scene"] not in base:
            base[r["scene"]] = r
    for r in rows:
        b = base.get(r["scene"])
        t_ratio = r["wall_s"] / b["wall_s"] if b and r.get("wall_s") and b.get("wall_s") else None
        e_ratio = r["relmse"] / b["relmse"] if b else None
        sps = r.get("samples_per_s")
        lines.append(
            "| " + " | ".join([
                r["scene"], r["renderer"], str(r["spp"]), _fmt(r.get("wall_s")), _fmt(r.get("render_s")),
                _fmt(sps) if sps is None else f"{sps / 1e6:.3f} M",
                _fmt(r["relmse"]), _fmt(r["block_relmse"]), f"{r['lum_ratio']:.4f}",
                _fmt(r["render_s"] * r["relmse"] if r.get("render_s") else None),
                _fmt(t_ratio), _fmt(e_ratio),
            ]) + " |"
        )
    return "\n".join(lines)


def checks(rows, yardstick_factor=1.3):
    """Warnings: mirrored or shifted images, a brightness off by more than 2 %, bias."""
    notes = []
    ystick = {r["scene"]: r for r in rows if r["renderer"].startswith("reference")}
    for r in rows:
        tag = f"{r['scene']} / {r['renderer']}"
        if r["nan_or_inf"]:
            notes.append(f"{tag}: {r['nan_or_inf']} NaN/inf values")
        if r["mirrored_block_relmse"] < r.get("whole_block_relmse", r["block_relmse"]):
            notes.append(f"{tag}: the left-right mirrored image matches the reference better "
                         f"({r['mirrored_block_relmse']:.3g} < {r['block_relmse']:.3g}): mirrored?")
        if r["best_shift"] != [0, 0]:
            notes.append(f"{tag}: shifted by {r['best_shift']} pixels it matches the reference better")
        if abs(r["lum_ratio"] - 1) > 0.02:
            notes.append(f"{tag}: mean luminance {r['lum_ratio']:.4f} x the reference's (more than 2 % off)")
        y = ystick.get(r["scene"])
        if y and r is not y and r["spp"] >= y["spp"] and r["block_relmse"] > yardstick_factor * y["block_relmse"]:
            notes.append(f"{tag}: block relMSE {r['block_relmse']:.3g} is {r['block_relmse'] / y['block_relmse']:.2f}x "
                         f"the 64-spp reference render's {y['block_relmse']:.3g} (> {yardstick_factor}x: bias?)")
    return notes


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("metrics")
    m.add_argument("image")
    m.add_argument("reference")
    m.add_argument("--mask", help="coverage image: measure only the pixels that see a surface")
    t = sub.add_parser("table")
    t.add_argument("results")
    t.add_argument("--refs", required=True, help="directory with SCENE_m5.exr references")
    t.add_argument("--ref-suffix", default="_m5")
    t.add_argument("--out", help="write the Markdown here too")
    t.add_argument("--metrics-out", help="write the rows with their metrics as JSON lines here")
    t.add_argument("--header", default="", help="text put above the table in --out")
    args = ap.parse_args(argv)

    if args.cmd == "metrics":
        mask = surface_mask(args.mask) if args.mask else None
        print(json.dumps(metrics(read_exr(args.image), read_exr(args.reference), mask)))
        return 0

    rows = [json.loads(line) for line in open(args.results) if line.strip()]
    refs = {}
    out_rows = []
    for r in rows:
        ref_path = r.get("reference") or os.path.join(args.refs, f"{r['scene']}{args.ref_suffix}.exr")
        if ref_path not in refs:
            refs[ref_path] = read_exr(ref_path)
        mask = None
        if r.get("mask"):
            if r["mask"] not in refs:
                refs[r["mask"]] = surface_mask(r["mask"])
            mask = refs[r["mask"]]
        r = dict(r)
        r.update(metrics(read_exr(r["image"]), refs[ref_path], mask))
        if r.get("render_s") and r.get("width"):
            r["samples_per_s"] = r["width"] * r["height"] * r["spp"] / r["render_s"]
        out_rows.append(r)
    md = table(out_rows)
    notes = checks(out_rows)
    text = md + "\n"
    jit = [r for r in out_rows if r.get("jit")]
    if jit:
        text += "\nDr.Jit kernels inside the render time (compile = codegen + LLVM backend; cache hits skip the backend):\n"
        for r in jit:
            j = r["jit"]
            text += (f"- {r['scene']} / {r['renderer']}: {j['kernels']} kernels, {j['cache_hits']} cache hits, "
                     f"compile {j['compile_s']:.2f} s, execute {j['execute_s']:.2f} s\n")
    if notes:
        text += "\nChecks:\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    else:
        text += "\nChecks: no image is mirrored or shifted, every mean luminance is within 2 % of the reference's.\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w") as f:
            f.write(args.header + text)
    if args.metrics_out:
        with open(args.metrics_out, "w") as f:
            for r in out_rows:
                f.write(json.dumps(r) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
