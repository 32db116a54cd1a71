#!/usr/bin/env bash
# The bias of `--clamp L` (README, "Fireflies"): renders CBbunny and CBspheres_lambertian as the
# references in ../shared/refs were made (480×360, `-l 1 -m 5`), unclamped and with each bound,
# at the same seed (so the difference of means is exactly the light the bound removed), and
# compares each with Mitsuba's converged EXR. CBspheres (a glass and a mirror sphere: caustics)
# has no outside reference; its reference is our own unclamped render at REF_SPP, at 240×180.
# Run from the repository root: benches/render/clamp_bias.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
S="${PATHTRACER_SCENES:-../shared/scenes}"
R="$S/../refs"
out="${1:-target/clamp_bias}"
SPP="${SPP:-64}"
REF_SPP="${REF_SPP:-1024}"
BOUNDS="${BOUNDS:-16 4 1 0.5}"
mkdir -p "$out"
PT="${PT:-./target/release/pathtracer}"
[ -n "${PT_PREBUILT:-}" ] || cargo build --release -q -p pathtracer
pt() { "$PT" "$@" >/dev/null; }
row() { # scene label image reference
  printf '%s | %s | %s\n' "$1" "$2" "$("$PT" compare "$3" "$4" | tr '\n' ' ')"
}
for scene in CBbunny CBspheres_lambertian; do
  args=(-s "$SPP" -l 1 -m 5 -r 480 360 --seed 1 "$S/cs184/sky/$scene.dae")
  pt "${args[@]}" -f "$out/$scene.exr"
  row "$scene" "unclamped" "$out/$scene.exr" "$R/${scene}_m5.exr"
  for l in $BOUNDS; do
    pt "${args[@]}" --clamp "$l" -f "$out/${scene}_c$l.exr"
    row "$scene" "--clamp $l" "$out/${scene}_c$l.exr" "$R/${scene}_m5.exr"
    row "$scene" "--clamp $l vs unclamped" "$out/${scene}_c$l.exr" "$out/$scene.exr"
  done
done
args=(-l 1 -m 8 -r 240 180 "$S/cs184/sky/CBspheres.dae")
[ -s "$out/CBspheres_ref.exr" ] || pt "${args[@]}" -s "$REF_SPP" --seed 99 -f "$out/CBspheres_ref.exr"
pt "${args[@]}" -s "$SPP" --seed 1 -f "$out/CBspheres.exr"
row CBspheres "unclamped" "$out/CBspheres.exr" "$out/CBspheres_ref.exr"
for l in $BOUNDS; do
  pt "${args[@]}" -s "$SPP" --seed 1 --clamp "$l" -f "$out/CBspheres_c$l.exr"
  row CBspheres "--clamp $l" "$out/CBspheres_c$l.exr" "$out/CBspheres_ref.exr"
  row CBspheres "--clamp $l vs unclamped" "$out/CBspheres_c$l.exr" "$out/CBspheres.exr"
done
