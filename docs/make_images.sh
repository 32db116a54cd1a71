#!/usr/bin/env bash
# Re-renders every image the README shows (into docs/images/), with the commands the README
# quotes. Needs the shared scenes: PATHTRACER_SCENES (default ../shared/scenes) and
# ../shared/envmaps. Takes a while on 2 cores; run it from the repository root.
set -euo pipefail
cd "$(dirname "$0")/.."
S="${PATHTRACER_SCENES:-../shared/scenes}"
E="$S/../envmaps"
cargo build --release -q
pt() { ./target/release/pathtracer "$@"; }
out=docs/images
mkdir -p "$out"

# The README's opening image: its quick-start command (scenes/cornell.toml, 512×512 by the
# file's hint; plain --denoise is OIDN where it is installed, see the README's "Denoising").
pt scenes/cornell.toml -s 32 --clamp 1 --denoise --tonemap aces -f "$out/cornell.png"

# Part 1: normal shading.
for f in sky/CBgems sky/CBcoil sky/CBbunny meshedit/cow sky/CBspheres; do
  pt --integrator normals -s 4 -r 480 360 -f "$out/normals_$(basename $f).png" "$S/cs184/$f.dae"
done

# Part 3: direct lighting, light sampling with 1, 4 and 32 light samples, and hemisphere sampling.
for l in 1 4 32; do
  pt --integrator direct --direct lights -s 16 -l $l -r 480 360 -f "$out/direct_bunny_l$l.png" "$S/cs184/sky/CBbunny.dae"
done
pt --integrator direct -H -s 16 -l 4 -r 480 360 -f "$out/direct_bunny_H.png" "$S/cs184/sky/CBbunny.dae"
pt --integrator direct --direct mis -s 16 -l 4 -r 480 360 -f "$out/direct_bunny_mis.png" "$S/cs184/sky/CBbunny.dae"

# Part 4: global illumination, bounce by bounce, and cumulative.
for k in 0 1 2 3 4; do
  pt -s 64 -m 5 --only-bounce $k -r 480 360 -f "$out/bounce_only_$k.png" "$S/cs184/sky/CBspheres_lambertian.dae"
done
for k in 1 2 3 5; do
  pt -s 64 -m $k -r 480 360 -f "$out/bounce_upto_$k.png" "$S/cs184/sky/CBspheres_lambertian.dae"
done
pt -s 256 -l 4 -m 5 -r 480 360 -f "$out/gi_spheres_lambertian.png" "$S/cs184/sky/CBspheres_lambertian.dae"

# Adaptive sampling and its rate map.
pt -s 256 -a 64 0.05 -m 5 -r 480 360 -f "$out/adaptive_bunny.png" "$S/cs184/sky/CBbunny.dae"

# Part 5: materials and environment light.
pt -s 128 -m 8 -r 480 360 -f "$out/mat_spheres.png" "$S/cs184/sky/CBspheres.dae"
pt -s 128 -m 8 -r 480 360 -f "$out/mat_spheres_refract.png" "$S/cs184/sky/CBspheres_refract.dae"
pt -s 128 -m 8 -r 480 360 -f "$out/mat_gems.png" "$S/cs184/sky/CBgems.dae"
pt -s 64 -m 5 -r 480 360 -f "$out/mat_al_ag.png" "$S/cs184/sky/CBspheres_microfacet_al_ag.dae"
pt -s 64 -m 5 -r 480 360 -f "$out/mat_bunny_cu.png" "$S/cs184/sky/CBbunny_microfacet_cu.dae"
pt -s 64 -m 5 -r 480 360 -f "$out/mat_dragon_gold.png" "$S/cs184/sky/CBdragon_mirror_gold.dae"
for m in 1 2 3 4 5 8; do
  pt -s 64 -m $m -r 480 360 -f "$out/spheres_m$m.png" "$S/cs184/sky/CBspheres.dae"
done
for env in city studio; do
  pt -s 64 -m 5 -e "$E/$env.exr" -r 480 360 -f "$out/env_bunny_$env.png" "$S/cs184/sky/bunny_unlit.dae"
done

# Part 6: depth of field and aperture shapes.
for b in 0.05 0.15 0.25; do
  pt -s 64 -m 5 -b $b -r 480 360 -f "$out/dof_b$b.png" "$S/cs184/sky/CBdragon.dae"
done
for a in circle square polygon:6; do
  pt -s 64 -m 5 -b 0.2 -d 3.2 --aperture $a -r 480 360 -f "$out/aperture_${a%%:*}.png" "$S/cs184/sky/CBspheres.dae"
done

# Denoising at 16 spp: no denoising, the à-trous filter, Intel Open Image Denoise (needs the
# library: see the README's "Denoising" section), and the converged reference (Mitsuba's EXR
# from ../shared/refs, sRGB-encoded like our PNGs by Mitsuba's Bitmap, in the Mitsuba venv).
bunny=(-s 16 -l 1 -m 5 -r 480 360 "$S/cs184/sky/CBbunny.dae")
pt "${bunny[@]}" -f "$out/denoise_none.png"
pt "${bunny[@]}" --denoise atrous -f "$out/denoise_atrous.png"
pt "${bunny[@]}" --denoise oidn -f "$out/denoise_oidn.png"
"${MITSUBA_PYTHON:-$HOME/.cache/pathtracer-mitsuba-venv/bin/python}" - "$S/../refs/CBbunny_m5.exr" "$out/denoise_reference.png" <<'PY'
import sys, mitsuba as mi
mi.set_variant("scalar_rgb")
mi.Bitmap(sys.argv[1]).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True).write(sys.argv[2])
PY

# Part 7: the "art" scene (scenes/art.dae), with fireflies clamped, bloom, vignette and denoising.
pt -s 128 -m 8 --clamp 1 --bloom 1,0.3,6 --vignette 0.4 --denoise -r 480 360 -f "$out/art.png" scenes/art.dae
echo "done: $out"
