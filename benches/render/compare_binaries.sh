#!/usr/bin/env bash
# Whole-render time of two pathtracer binaries, alternating runs (so that a change in the
# machine's load hits both alike): CBbunny 480×360, 64 spp, -l 1 -m 5, 2 threads.
#
#   benches/render/compare_binaries.sh OLD_BINARY NEW_BINARY [ROUNDS] [extra flags for NEW…]
#
# Prints wall and CPU (user) seconds per run and the mean of each. A manual benchmark, not
# for CI. Used for the render job issue's "speed unchanged" check (old: before the change).
set -euo pipefail
old=$1 new=$2 rounds=${3:-3}
shift $(( $# >= 3 ? 3 : $# ))
here=$(cd "$(dirname "$0")" && pwd)
scene=${PATHTRACER_SCENE:-$here/../../../shared/scenes/cs184/sky/CBbunny.dae}
out=$(mktemp -d)
declare -A wall cpu
for i in $(seq 1 "$rounds"); do
  for v in old new; do
    bin=$old; extra=(); [ "$v" = new ] && { bin=$new; extra=("$@"); }
    /usr/bin/time -o "$out/time" -f "%e %U" "$bin" "$scene" -s 64 -l 1 -m 5 -r 480 360 -t 2 "${extra[@]}" \
      -f "$out/$v.exr" >/dev/null 2>&1
    read -r w u <"$out/time"
    echo "$v round $i: wall $w s, cpu $u s (load $(cut -d' ' -f1 /proc/loadavg))"
    wall[$v]=$(echo "${wall[$v]:-0} + $w" | bc); cpu[$v]=$(echo "${cpu[$v]:-0} + $u" | bc)
  done
done
for v in old new; do
  echo "$v mean: wall $(echo "scale=3; ${wall[$v]} / $rounds" | bc) s, cpu $(echo "scale=3; ${cpu[$v]} / $rounds" | bc) s"
done
rm -rf "$out"
