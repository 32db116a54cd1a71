#!/usr/bin/env bash
# Whole-render time of two pathtracer binaries, alternating runs (so that a change in the
# machine's load hits both alike; the order within a round alternates too): by default CBbunny
# 480×360, 64 spp, -l 1 -m 5, 2 threads.
#
#   benches/render/compare_binaries.sh OLD_BINARY NEW_BINARY [ROUNDS] [extra flags for NEW…]
#
# Environment: PATHTRACER_SCENE (the scene), SPP (64), RES ("480 360"), THREADS (2), PIN (a CPU
# list for `taskset -c`, e.g. 1, to pin both binaries to the same core; unset: not pinned).
# Prints wall and CPU (user) seconds per run, then the mean, minimum and median of each and the
# old ÷ new ratios of the minima and medians. A manual benchmark, not for CI. Used for the
# render job issue's "speed unchanged" check (old: before the change) and for profile and
# kernel comparisons (README, Performance), e.g. one pinned thread at a small size:
#
#   PIN=1 THREADS=1 SPP=8 RES="240 180" benches/render/compare_binaries.sh OLD NEW 10
set -euo pipefail
old=$1 new=$2 rounds=${3:-3}
shift $(( $# >= 3 ? 3 : $# ))
here=$(cd "$(dirname "$0")" && pwd)
scene=${PATHTRACER_SCENE:-$here/../../../shared/scenes/cs184/sky/CBbunny.dae}
read -r -a res <<<"${RES:-480 360}"
pin=()
[ -n "${PIN:-}" ] && pin=(taskset -c "$PIN")
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
: >"$out/old.times"; : >"$out/new.times"
run() {
  local v=$1 bin=$old
  shift
  local extra=("$@")
  [ "$v" = new ] && bin=$new
  /usr/bin/time -o "$out/time" -f "%e %U" "${pin[@]}" "$bin" "$scene" -s "${SPP:-64}" -l 1 -m 5 \
    -r "${res[@]}" -t "${THREADS:-2}" "${extra[@]}" -f "$out/$v.exr" >/dev/null 2>&1
  read -r w u <"$out/time"
  echo "$v round $i: wall $w s, cpu $u s (load $(cut -d' ' -f1 /proc/loadavg))"
  echo "$w $u" >>"$out/$v.times"
}
for i in $(seq 1 "$rounds"); do
  if (( i % 2 == 1 )); then run old; run new "$@"; else run new "$@"; run old; fi
done
python3 - "$out/old.times" "$out/new.times" <<'PY'
import statistics as st, sys
rows = {}
for name, path in zip(("old", "new"), sys.argv[1:]):
    t = [tuple(map(float, l.split())) for l in open(path)]
    w = [a for a, _ in t]; u = [b for _, b in t]
    rows[name] = (min(w), st.median(w))
    print(f"{name} mean: wall {st.mean(w):.3f} s, cpu {st.mean(u):.3f} s; wall min {min(w):.3f} s, median {st.median(w):.3f} s")
(om, omed), (nm, nmed) = rows["old"], rows["new"]
print(f"old / new: minimum {om / nm:.3f}, median {omed / nmed:.3f}")
PY
