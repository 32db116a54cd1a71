#!/usr/bin/env bash
# Compares two builds of `pathtracer` on the ray sets that run_comparison.sh made, in a way
# that the wandering speed of a shared host does not decide:
#
#   benches/embree/compare_builds.sh time      BIN_A BIN_B [ROUNDS] [MESH:SET ...]
#   benches/embree/compare_builds.sh callgrind BIN_A BIN_B [SLICE]  [MESH:SET ...]
#   benches/embree/compare_builds.sh build     BIN_A BIN_B [ROUNDS] [MESH:SET ...]
#   benches/embree/compare_builds.sh peers     BIN   WORK  [ROUNDS] [MESH:SET ...]
#   benches/embree/compare_builds.sh peer-instructions BIN WORK [SLICE] [MESH:SET ...]
#
# `time` alternates the two binaries ROUNDS times (default 5) per set, one tracing thread
# pinned to CPU 0, and prints the median CPU-time throughput of each and their ratio.
# `callgrind` runs both under valgrind on the middle SLICE rays (default 60,000) of each set,
# counting only the queries (`Bvh::intersect` / `Bvh::occluded`), and prints instructions,
# mispredicted conditional branches, L1 data read misses and a rough cost estimate
# (Ir + 15·Bcm + 10·D1m + 60·LLm) of B relative to A: deterministic, so small differences
# show. `build` times the BVH build of each set's mesh (a one-ray query, `build_ms` of
# `bench --json`, ROUNDS alternations, default 8; RAYON_NUM_THREADS=1 for one thread) and
# counts the instructions of the whole one-ray process (load + build) under callgrind.
# `peers` alternates BIN with the peers' harnesses that run_comparison.sh built in WORK
# (`embree_native`, `tinybvh_bench`; either may be missing) ROUNDS times (default 7) per set,
# the same pinned thread, on the sets in WORK/sets (or $SETS), and prints each one's median
# CPU-time throughput and the ratios:
# run_comparison.sh times each engine once, minutes apart, while this host's speed drifts by
# tens of per cent over minutes, so its ratios move by as much between runs.
# `peer-instructions` counts, under callgrind, the instructions per ray of BIN's queries and
# of tinybvh's `BVH8_CPU::Intersect` / `IsOccluded` on the middle SLICE rays (default 60,000)
# of each set, both on AVX2 kernels: valgrind cannot run AVX-512, so the tinybvh harness is
# compiled again from WORK/tinybvh/tiny_bvh.h with `-mavx2 -mfma -mbmi -mbmi2 -mlzcnt -mpopcnt`
# instead of `-march=native` (into WORK/tinybvh_bench_avx2).
# Sets default to all nine (for `build`: the three meshes); the ray sets come from $SETS (default
# /tmp/pathtracer-bench/sets, as run_comparison.sh leaves them). $A_ARGS and $B_ARGS are extra
# `bench` arguments for each side (split on spaces), so that one binary can be compared with
# itself under two settings, e.g. `A_ARGS="--bvh sah" B_ARGS="--bvh sbvh" … callgrind BIN BIN`.
# A manual benchmark.
set -euo pipefail

if [[ -n "${CI:-}" ]]; then
    echo "compare_builds.sh: a manual benchmark, not for CI (CI is set); nothing done" >&2
    exit 0
fi
[[ $# -ge 3 ]] || { sed -n '2,25p' "$0" >&2; exit 2; }
MODE=$1 A=$2 B=$3
shift 3
N=${1:-}
[[ $N =~ ^[0-9]+$ ]] && shift || N=""
SETS_DIR=${SETS:-/tmp/pathtracer-bench/sets}
[[ $MODE == peers || $MODE == peer-instructions ]] && SETS_DIR=${SETS:-$B/sets}
if [[ $MODE == peer-instructions ]]; then
    HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
    TINY_AVX2=$B/tinybvh_bench_avx2
    [[ -f $B/tinybvh/tiny_bvh.h ]] || { echo "compare_builds.sh: no $B/tinybvh/tiny_bvh.h (run run_comparison.sh first)" >&2; exit 1; }
    if [[ ! -x $TINY_AVX2 || $TINY_AVX2 -ot $B/tinybvh/tiny_bvh.h || $TINY_AVX2 -ot $HERE/tinybvh_bench.cpp ]]; then
        ${CXX:-c++} -O3 -mavx2 -mfma -mbmi -mbmi2 -mlzcnt -mpopcnt -std=c++17 -pthread -w -I "$B/tinybvh" \
            "$HERE/tinybvh_bench.cpp" -o "$TINY_AVX2"
    fi
fi
PYTHON=${PYTHON:-python3}
ALL="CBbunny:primary CBbunny:diffuse CBbunny:shadow stanford_dragon_100k:primary stanford_dragon_100k:diffuse stanford_dragon_100k:shadow building:primary building:diffuse building:shadow"
[[ $MODE == build ]] && ALL="CBbunny:primary stanford_dragon_100k:primary building:primary"
LIST=${*:-$ALL}
read -r -a A_EXTRA <<<"${A_ARGS:-}"
read -r -a B_EXTRA <<<"${B_ARGS:-}"
# The extra arguments of side A or B (by binary position 0 or 1).
extra() { if [[ $1 == A ]]; then echo "${A_EXTRA[@]}"; else echo "${B_EXTRA[@]}"; fi; }
TMP=$(mktemp -d)
# middle_rays IN OUT: the middle N (default 60,000) rays of the ray file IN, as a ray file OUT.
middle_rays() {
    "$PYTHON" - "$1" "$2" "${N:-60000}" <<'EOF'
import struct, sys
d = open(sys.argv[1], "rb").read()
n = struct.unpack("<Q", d[8:16])[0]; c = min(n, int(sys.argv[3])); a = (n - c) // 2
open(sys.argv[2], "wb").write(d[:8] + struct.pack("<Q", c) + d[16 + 32 * a:16 + 32 * (a + c)])
EOF
}
trap 'rm -rf "$TMP"' EXIT

for ms in $LIST; do
    m=${ms%%:*} s=${ms##*:}
    occ=()
    [[ $s == shadow ]] && occ=(--occlusion)
    tris=$SETS_DIR/$m/$m.tris rays=$SETS_DIR/$m/$s.rays
    [[ -f $tris && -f $rays ]] || { echo "compare_builds.sh: no $tris or $rays (run run_comparison.sh first)" >&2; exit 1; }
    case $MODE in
    time)
        ra=() rb=()
        for _ in $(seq "${N:-5}"); do
            for w in A B; do
                bin=$A
                [[ $w == B ]] && bin=$B
                read -r -a ex <<<"$(extra "$w")"
                v=$(taskset -c 0 "$bin" bench --mesh "$tris" --rays "$rays" "${occ[@]}" "${ex[@]}" -t 1 --passes 3 --json 2>/dev/null |
                    tail -n 1 | "$PYTHON" -c 'import json, sys; o = json.load(sys.stdin); print(o.get("cpu_mrays_per_s", o["mrays_per_s"]))')
                if [[ $w == A ]]; then ra+=("$v"); else rb+=("$v"); fi
            done
        done
        "$PYTHON" - "$ms" "${ra[*]}" "${rb[*]}" <<'EOF'
import statistics as st, sys
a = [float(x) for x in sys.argv[2].split()]; b = [float(x) for x in sys.argv[3].split()]
print(f"{sys.argv[1]:32s} A {st.median(a):7.2f}  B {st.median(b):7.2f} Mrays/s (CPU time)  B/A {st.median(b) / st.median(a):.3f}")
EOF
        ;;
    callgrind)
        slice=$TMP/$m-$s.rays
        middle_rays "$rays" "$slice"
        out=()
        for w in A B; do
            bin=$A
            [[ $w == B ]] && bin=$B
            read -r -a ex <<<"$(extra "$w")"
            f=$TMP/cg.out
            valgrind --tool=callgrind --branch-sim=yes --cache-sim=yes --callgrind-out-file="$f" \
                --toggle-collect='*Bvh::intersect*' --toggle-collect='*Bvh::occluded*' \
                "$bin" bench --mesh "$tris" --rays "$slice" "${occ[@]}" "${ex[@]}" -t 1 --passes 1 >/dev/null 2>&1
            out+=("$(callgrind_annotate "$f" 2>/dev/null | awk '/PROGRAM TOTALS/ && !done { print; done = 1 }')")
        done
        "$PYTHON" - "$ms" "${out[0]}" "${out[1]}" <<'EOF'
import sys
def parse(t):
    v = [int(x.replace(",", "")) if x != "." else 0 for x in t.replace("PROGRAM TOTALS", "").split() if not x.startswith("(")]
    ir, _dr, _dw, _i1, d1r, d1w, _il, dlr, dlw, _bc, bcm = v[:11]
    return ir, bcm, d1r, ir + 15 * bcm + 10 * (d1r + d1w) + 60 * (dlr + dlw)
a, b = parse(sys.argv[2]), parse(sys.argv[3])
print(f"{sys.argv[1]:32s} Ir {a[0] / 1e6:7.1f}M -> {b[0] / 1e6:7.1f}M ({b[0] / a[0]:.3f})  "
      f"Bcm {a[1] / 1e3:6.0f}k -> {b[1] / 1e3:6.0f}k  D1mr {a[2] / 1e3:6.0f}k -> {b[2] / 1e3:6.0f}k  est {b[3] / a[3]:.3f}")
EOF
        ;;
    build)
        one=$TMP/$m-one.rays
        "$PYTHON" -c 'import struct, sys; d = open(sys.argv[1], "rb").read(); open(sys.argv[2], "wb").write(d[:8] + struct.pack("<Q", 1) + d[16:48])' "$rays" "$one"
        ra=() rb=()
        for _ in $(seq "${N:-8}"); do
            for w in A B; do
                bin=$A
                [[ $w == B ]] && bin=$B
                read -r -a ex <<<"$(extra "$w")"
                v=$("$bin" bench --mesh "$tris" --rays "$one" "${ex[@]}" -t 1 --passes 1 --json 2>/dev/null |
                    tail -n 1 | "$PYTHON" -c 'import json, sys; print(json.load(sys.stdin)["build_ms"])')
                if [[ $w == A ]]; then ra+=("$v"); else rb+=("$v"); fi
            done
        done
        ir=()
        for w in A B; do
            bin=$A
            [[ $w == B ]] && bin=$B
            read -r -a ex <<<"$(extra "$w")"
            valgrind --tool=callgrind --callgrind-out-file="$TMP/cg.out" "$bin" bench --mesh "$tris" --rays "$one" "${ex[@]}" -t 1 --passes 1 >/dev/null 2>&1
            ir+=("$(callgrind_annotate "$TMP/cg.out" 2>/dev/null | awk '/PROGRAM TOTALS/ && !done { gsub(",", "", $1); print $1; done = 1 }')")
        done
        "$PYTHON" - "$m" "${ra[*]}" "${rb[*]}" "${ir[0]}" "${ir[1]}" <<'EOF'
import statistics as st, sys
a = [float(x) for x in sys.argv[2].split()]; b = [float(x) for x in sys.argv[3].split()]
ia, ib = int(sys.argv[4]), int(sys.argv[5])
print(f"{sys.argv[1]:24s} build ms A {st.median(a):6.1f}  B {st.median(b):6.1f} (medians)  "
      f"load+build instructions A {ia / 1e6:6.1f}M  B {ib / 1e6:6.1f}M ({ib / ia:.3f})")
EOF
        ;;
    peers)
        # Columns: ours, Embree, tinybvh (a peer without a harness in WORK is left out).
        runs=("" "" "")
        for _ in $(seq "${N:-7}"); do
            v=$(taskset -c 0 "$A" bench --mesh "$tris" --rays "$rays" "${occ[@]}" -t 1 --passes 3 --json 2>/dev/null |
                tail -n 1 | "$PYTHON" -c 'import json, sys; o = json.load(sys.stdin); print(o.get("cpu_mrays_per_s", o["mrays_per_s"]))')
            runs[0]+=" $v"
            for k in 1 2; do
                h=$B/embree_native
                [[ $k == 2 ]] && h=$B/tinybvh_bench
                [[ -x $h ]] || continue
                v=$(taskset -c 0 "$h" "$tris" "$rays" "${occ[@]}" --passes 3 2>/dev/null |
                    tail -n 1 | "$PYTHON" -c 'import json, sys; o = json.load(sys.stdin); print(o.get("cpu_mrays_per_s", o["mrays_per_s"]))')
                runs[k]+=" $v"
            done
        done
        "$PYTHON" - "$ms" "${runs[0]}" "${runs[1]}" "${runs[2]}" <<'EOF'
import statistics as st, sys
ours, emb, tiny = ([float(x) for x in a.split()] for a in sys.argv[2:5])
m = st.median(ours)
col = lambda name, v: f"{name} {st.median(v):7.2f} (ours/{name} {m / st.median(v):.3f})" if v else f"{name} -"
print(f"{sys.argv[1]:32s} ours {m:7.2f}  {col('Embree', emb)}  {col('tinybvh', tiny)}  Mrays/s (CPU time, medians)")
EOF
        ;;
    peer-instructions)
        slice=$TMP/$m-$s.rays
        middle_rays "$rays" "$slice"
        # Instructions inside the toggled functions (each harness traces the slice once). Only
        # tinybvh's per-octant kernels are toggled: its dispatcher calls them, and a toggle
        # inside a toggled function would switch the collection off again.
        count() {
            valgrind --tool=callgrind --callgrind-out-file="$TMP/cg.out" "$@" >/dev/null 2>&1
            callgrind_annotate "$TMP/cg.out" 2>/dev/null | awk '/PROGRAM TOTALS/ && !done { gsub(",", "", $1); print $1; done = 1 }'
        }
        ours=$(count --toggle-collect='*Bvh::intersect*' --toggle-collect='*Bvh::occluded*' \
            "$A" bench --mesh "$tris" --rays "$slice" "${occ[@]}" -t 1 --passes 1)
        tiny=$(count --toggle-collect='*BVH8_CPU::Intersect<*' --toggle-collect='*BVH8_CPU::IsOccluded<*' \
            "$TINY_AVX2" "$tris" "$slice" "${occ[@]}" --passes 1)
        "$PYTHON" - "$ms" "$slice" "$ours" "$tiny" <<'EOF'
import struct, sys
n = struct.unpack("<Q", open(sys.argv[2], "rb").read()[8:16])[0]
o, t = int(sys.argv[3]), int(sys.argv[4])
print(f"{sys.argv[1]:32s} instructions per ray: ours {o / n:7.0f}  tinybvh {t / n:7.0f}  ours/tinybvh {o / t:.2f}  ({n} rays)")
EOF
        ;;
    *)
        echo "compare_builds.sh: MODE is time, callgrind, build, peers or peer-instructions" >&2
        exit 2
        ;;
    esac
done
