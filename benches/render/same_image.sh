#!/usr/bin/env bash
# Whether two pathtracer binaries render the same pixels: the check of speed work that claims
# "the image is unchanged". Renders a set of scenes and settings (every material, both
# direct-light estimators and their variants, the integrators, every sampler, the lens, an
# environment map, several thread counts) with both binaries at a small size and compares each
# pair of EXRs with `pathtracer compare`: relMSE 0 means every pixel is equal (the comparison is
# of the colours; bounce layers and AOVs are not written).
#
#   benches/render/same_image.sh OLD_BINARY NEW_BINARY [OUT_DIR]
#
# Prints one line per case and exits non-zero if any pair differs. PATHTRACER_SCENES (default
# ../shared/scenes) and PATHTRACER_ENVMAPS_DIR (default ../shared/envmaps) say where the inputs
# are; SIZE (default "96 72") and SPP (default 8) the render. A manual check, not for CI (it
# needs two builds).
set -euo pipefail
old=$1 new=$2
out=${3:-$(mktemp -d)}
here=$(cd "$(dirname "$0")" && pwd)
scenes=${PATHTRACER_SCENES:-$here/../../../shared/scenes}
envmaps=${PATHTRACER_ENVMAPS_DIR:-$scenes/../envmaps}
read -r -a size <<<"${SIZE:-96 72}"
spp=${SPP:-8}
sky=$scenes/cs184/sky
mkdir -p "$out"

# scene | flags
cases=(
  "CBbunny|"
  "CBbunny|-t 1"
  "CBbunny|-m 1"
  "CBbunny|--integrator direct"
  "CBbunny|-H"
  "CBbunny|--direct lights"
  "CBbunny|--direct bsdf"
  "CBbunny|-l 4 -m 3"
  "CBbunny|--sampler independent"
  "CBbunny|--sampler sobol"
  "CBbunny|--sampler zsobol"
  "CBbunny|--sampler stratified"
  "CBbunny|-b 0.05 -d 3"
  "CBbunny|--integrator normals"
  "CBspheres|-m 8"
  "CBspheres_lambertian|"
  "CBspheres_refract|-m 8"
  "CBspheres_microfacet_al_ag|"
  "CBspheres_tex|"
  "CBdragon_mirror_gold|"
  "CBbunny_microfacet_cu|"
  "CBgems|-m 8"
  "CBcoil|"
  "bunny_unlit|-e $envmaps/studio.exr"
  "bunny_microfacet_cu_unlit|-e $envmaps/studio.exr"
)
fail=0
i=0
for c in "${cases[@]}"; do
  scene=${c%%|*} flags=${c#*|}
  [ -f "$sky/$scene.dae" ] || { echo "skip $scene (no $sky/$scene.dae)"; continue; }
  i=$((i + 1))
  threads=(-t 2); [[ " $flags " == *" -t "* ]] && threads=()
  for v in old new; do
    bin=$old; [ "$v" = new ] && bin=$new
    # shellcheck disable=SC2086 # the flags are words
    "$bin" "$sky/$scene.dae" "${threads[@]}" -s "$spp" -r "${size[@]}" --seed 3 $flags -f "$out/$i-$v.exr" >/dev/null 2>&1 ||
      { echo "FAIL $scene $flags: the $v binary failed"; fail=1; continue 2; }
  done
  result=$("$new" compare "$out/$i-new.exr" "$out/$i-old.exr")
  if [[ "$result" == "relMSE 0.0000e0 "* ]]; then
    echo "same  $scene $flags"
  else
    echo "DIFF  $scene $flags: $result"
    fail=1
  fi
done
[ "$fail" = 0 ] && echo "all $i cases render the same pixels" || echo "some cases differ (images in $out)"
exit "$fail"
