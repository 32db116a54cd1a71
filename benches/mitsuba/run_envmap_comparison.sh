#!/usr/bin/env bash
# Environment-map lighting against Mitsuba 3 and Blender Cycles: renders a CS184 scene (default
# bunny_unlit.dae) under lat-long maps with our path tracer, with Mitsuba llvm_ad_rgb and (where
# `blender` is installed) with Cycles at the same settings,
# and measures both against a converged reference that Mitsuba renders itself (cached), on the
# pixels whose camera rays all hit a surface (a coverage mask Mitsuba renders, cached).
#
#   benches/mitsuba/run_envmap_comparison.sh [WORK_DIR]
#
# WORK_DIR (default $PATHTRACER_MITSUBA_WORK or /tmp/pathtracer-mitsuba-env) keeps refs/ (the
# references and the mask: delete them to re-render), images/, logs/, results.jsonl,
# metrics.jsonl and comparison.md. See README.md beside this file. A manual benchmark.
set -euo pipefail

if [[ -n "${CI:-}" ]]; then
    echo "run_envmap_comparison.sh: a manual benchmark, not for CI (CI is set); nothing done" >&2
    exit 0
fi

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
WORK=${1:-${PATHTRACER_MITSUBA_WORK:-/tmp/pathtracer-mitsuba-env}}
VENV=${PATHTRACER_MITSUBA_VENV:-$HOME/.cache/pathtracer-mitsuba-venv}
SHARED=${PATHTRACER_SHARED:-$REPO/../shared}
SCENE=${PATHTRACER_MITSUBA_SCENE:-$SHARED/scenes/cs184/sky/bunny_unlit.dae}
MAPS=${PATHTRACER_ENVMAPS:-"$SHARED/envmaps/city.exr $SHARED/envmaps/studio.exr"}
SPP=${SPP:-64}
REF_SPP=${REF_SPP:-4096}
REF_SEED=${REF_SEED:-1000}
MAX_DEPTH=${MAX_DEPTH:-5} # CS184's -m; Mitsuba's max_depth is this + 1
THREADS=${THREADS:-2}
SEED=${SEED:-0}
# Mitsuba's sampler for its 64-spp render: its best at this count in run_comparison.sh (ours
# runs with its default, cmj). The references use Mitsuba's independent sampler.
MITSUBA_SAMPLER=${MITSUBA_SAMPLER:-multijitter}
CYCLES_BLENDER=${CYCLES_BLENDER:-blender}          # Blender Cycles (Debian: apt-get install blender)
CYCLES_SAMPLERS=${CYCLES_SAMPLERS-"sobol pmj"}     # empty: no Cycles rows
WIDTH=480
HEIGHT=360

log() { printf '== %s\n' "$*" >&2; }
now() { echo "${EPOCHREALTIME/,/.}"; }
elapsed() { "$PY" -c 'import sys; print(f"{float(sys.argv[2]) - float(sys.argv[1]):.3f}")' "$1" "$2"; }

[[ "$SPP" -ge 2 ]] || { echo "run_envmap_comparison.sh: SPP must be at least 2" >&2; exit 1; }
[[ -f "$SCENE" ]] || { echo "run_envmap_comparison.sh: no scene $SCENE" >&2; exit 1; }
for m in $MAPS; do [[ -f "$m" ]] || { echo "run_envmap_comparison.sh: no map $m" >&2; exit 1; }; done

if ! "$VENV/bin/python" -c 'import mitsuba, numpy' 2>/dev/null; then
    log "setting up the venv $VENV"
    [[ -x "$VENV/bin/python" ]] || "${PYTHON:-python3}" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$HERE/requirements.txt"
fi
PY=$VENV/bin/python
CONVERT=$HERE/cs184_to_mitsuba.py
mkdir -p "$WORK/logs" "$WORK/images" "$WORK/refs" "$WORK/meshes"
name=$(basename "${SCENE%.*}")

# llvm_ad_rgb needs a libLLVM whose backend compiles Dr.Jit's kernels (see run_comparison.sh):
# the default one, else the others newest first.
probe_llvm() {
    timeout -s KILL 300 env ${1:+DRJIT_LIBLLVM_PATH=$1} "$PY" "$CONVERT" render "$SCENE" -r 16 12 -s 2 \
        --variant llvm_ad_rgb -t 1 --mesh-dir "$WORK/meshes/probe" -o "$WORK/logs/llvm_probe.exr" \
        >"$WORK/logs/llvm_probe.log" 2>&1
}
if ! probe_llvm "${DRJIT_LIBLLVM_PATH:-}"; then
    found=""
    for lib in $( (ldconfig -p 2>/dev/null | awk '/libLLVM/ {print $NF}'; ls /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null) |
        sort -u | while read -r l; do echo "$(basename "$l" | grep -o '[0-9][0-9]*' | head -n 1) $l"; done |
        sort -k1,1nr | awk '{print $2}'); do
        if probe_llvm "$lib"; then found=$lib; break; fi
    done
    [[ -n "$found" ]] || { echo "run_envmap_comparison.sh: llvm_ad_rgb does not work (see $WORK/logs/llvm_probe.log)" >&2; exit 1; }
    export DRJIT_LIBLLVM_PATH=$found
fi
log "llvm_ad_rgb works${DRJIT_LIBLLVM_PATH:+ with $DRJIT_LIBLLVM_PATH}"

if [[ -n "${PATHTRACER_BIN:-}" ]]; then
    BIN=$PATHTRACER_BIN
else
    log "building pathtracer (release)"
    (cd "$REPO" && cargo build --release --quiet -p pathtracer)
    BIN=$(cd "$REPO" && cargo metadata --format-version 1 --no-deps |
        "$PY" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')/release/pathtracer
fi
# Optionally a second build of ours, e.g. the code before a change: its rows are labelled so.
BASELINE_BIN=${PATHTRACER_BASELINE_BIN:-}

mitsuba() { # OUT SPP SEED [extra args]
    local out=$1 spp=$2 seed=$3
    shift 3
    "$PY" "$CONVERT" render "$SCENE" -o "$out" --variant llvm_ad_rgb -s "$spp" -m "$MAX_DEPTH" \
        -r $WIDTH $HEIGHT -t "$THREADS" --seed "$seed" --mesh-dir "$WORK/meshes/$name" --json "$@"
}

# Blender Cycles (see run_comparison.sh): the scene translated once, the map given per render.
CYCLES_NOTE="not run"
if [[ -n "$CYCLES_SAMPLERS" ]]; then
    if ! command -v "$CYCLES_BLENDER" >/dev/null 2>&1; then
        log "no $CYCLES_BLENDER on PATH: Cycles skipped (Debian: apt-get install blender; or set CYCLES_BLENDER)"
        CYCLES_SAMPLERS="" CYCLES_NOTE="not available"
    elif ! "$PY" "$HERE/cs184_to_cycles.py" prepare "$SCENE" "$WORK/cycles/$name" -r $WIDTH $HEIGHT \
        >"$WORK/logs/cycles_prepare.log" 2>&1; then
        log "$name: not translated for Cycles ($(tail -n 1 "$WORK/logs/cycles_prepare.log")); no Cycles rows"
        CYCLES_SAMPLERS="" CYCLES_NOTE="scene not translated"
    else
        CYCLES_NOTE="$("$CYCLES_BLENDER" --version 2>/dev/null | head -n 1), samplers $CYCLES_SAMPLERS, $THREADS threads"
        log "Cycles: $CYCLES_NOTE"
    fi
fi

MASK=$WORK/refs/${name}_mask.exr
if [[ ! -f "$MASK" ]]; then
    log "$name: surface mask (Mitsuba, 256 spp)"
    mitsuba "$MASK.tmp.exr" 256 0 --mask >"$WORK/logs/mask.json" 2>"$WORK/logs/mask.log"
    mv "$MASK.tmp.exr" "$MASK"
fi

RESULTS=$WORK/results.jsonl
: >"$RESULTS"
LOAD_START=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')
for map in $MAPS; do
    m=$(basename "${map%.*}")
    scene="$name/$m"
    ref=$WORK/refs/${name}_${m}_m${MAX_DEPTH}_${REF_SPP}spp.exr
    if [[ ! -f "$ref" ]]; then
        log "$scene: converged reference (Mitsuba llvm_ad_rgb, $REF_SPP spp, seed $REF_SEED; minutes)"
        mitsuba "$ref.tmp.exr" "$REF_SPP" "$REF_SEED" --envmap "$map" >"$WORK/logs/ref_$m.json" 2>"$WORK/logs/ref_$m.log"
        mv "$ref.tmp.exr" "$ref"
    fi
    for which in ours baseline; do
        bin=$BIN label="ours"
        if [[ $which == baseline ]]; then
            [[ -n "$BASELINE_BIN" ]] || continue
            bin=$BASELINE_BIN label="ours (baseline)"
        fi
        img=$WORK/images/${name}_${m}_$which.exr
        logf=$WORK/logs/${name}_${m}_$which.log
        log "$scene: $label, $SPP spp"
        t0=$(now)
        "$bin" "$SCENE" -e "$map" -s "$SPP" -l 1 -m "$MAX_DEPTH" -r $WIDTH $HEIGHT -t "$THREADS" --seed "$SEED" \
            -f "$img" >"$logf" 2>&1 || { cat "$logf" >&2; exit 1; }
        t1=$(now)
        render_s=$(sed -n 's/.*render \([0-9.]*\) s.*/\1/p' "$logf" | head -n 1)
        "$PY" -c 'import json, sys; k = ["scene", "renderer", "spp", "width", "height", "threads", "wall_s", "render_s", "image", "reference", "mask"]
v = sys.argv[1:]; o = dict(zip(k, v))
for f in ("spp", "width", "height", "threads"): o[f] = int(o[f])
for f in ("wall_s", "render_s"): o[f] = float(o[f] or 0)
print(json.dumps(o))' "$scene" "$label" "$SPP" $WIDTH $HEIGHT "$THREADS" "$(elapsed "$t0" "$t1")" "${render_s:-0}" \
            "$img" "$ref" "$MASK" >>"$RESULTS"
    done
    img=$WORK/images/${name}_${m}_mitsuba.exr
    log "$scene: mitsuba llvm_ad_rgb, $SPP spp"
    t0=$(now)
    mitsuba "$img" "$SPP" "$SEED" --envmap "$map" --sampler "$MITSUBA_SAMPLER" >"$WORK/logs/${m}_mitsuba.json" 2>"$WORK/logs/${m}_mitsuba.log"
    t1=$(now)
    "$PY" -c 'import json, sys
o = json.loads(open(sys.argv[1]).read().splitlines()[-1])
print(json.dumps({"scene": sys.argv[2], "renderer": "mitsuba llvm_ad_rgb " + sys.argv[8], "spp": int(sys.argv[3]), "width": o["width"],
    "height": o["height"], "threads": o["threads"], "wall_s": float(sys.argv[4]), "render_s": o["render_s"],
    "image": sys.argv[5], "reference": sys.argv[6], "mask": sys.argv[7]}))' \
        "$WORK/logs/${m}_mitsuba.json" "$scene" "$SPP" "$(elapsed "$t0" "$t1")" "$img" "$ref" "$MASK" "$MITSUBA_SAMPLER" >>"$RESULTS"
    for csmp in $CYCLES_SAMPLERS; do
        img=$WORK/images/${name}_${m}_cycles_$csmp.exr
        logf=$WORK/logs/${m}_cycles_$csmp.log
        log "$scene: cycles $csmp, $SPP spp"
        t0=$(now)
        "$CYCLES_BLENDER" -b --factory-startup --python-exit-code 1 --python "$HERE/cs184_to_cycles.py" -- \
            render "$WORK/cycles/$name/scene.json" -o "$img" -s "$SPP" -m "$MAX_DEPTH" --seed "$SEED" \
            -t "$THREADS" --sampler "$csmp" --envmap "$map" --json >"$logf" 2>&1 || { tail -n 20 "$logf" >&2; exit 1; }
        t1=$(now)
        "$PY" -c 'import json, sys
o = json.loads([l for l in open(sys.argv[1]).read().splitlines() if l.startswith("{")][-1])
print(json.dumps({"scene": sys.argv[2], "renderer": "cycles " + sys.argv[7], "spp": o["spp"], "width": o["width"],
    "height": o["height"], "threads": o["threads"], "wall_s": float(sys.argv[3]), "render_s": o["render_s"],
    "image": sys.argv[4], "reference": sys.argv[5], "mask": sys.argv[6]}))' \
            "$logf" "$scene" "$(elapsed "$t0" "$t1")" "$img" "$ref" "$MASK" "$csmp" >>"$RESULTS"
    done
done

LOAD_END=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')
HEADER="Run $(date -u '+%Y-%m-%d %H:%M UTC') on $(nproc) cores; load average $LOAD_START at the start, $LOAD_END at the end.
Ours: $BIN${BASELINE_BIN:+ (baseline: $BASELINE_BIN)}, -t $THREADS. Mitsuba llvm_ad_rgb, sampler $MITSUBA_SAMPLER, $THREADS threads, envmap rotated 180 deg about +Y. Cycles: $CYCLES_NOTE (the map looked up at (-z, -x, y) of the scene's direction, benches/mitsuba/cs184_to_cycles.py).
$SPP spp, CS184 -m $MAX_DEPTH (Mitsuba max_depth $((MAX_DEPTH + 1))), ${WIDTH}x$HEIGHT; references: Mitsuba, $REF_SPP spp, seed $REF_SEED.
Errors and lum ratio on the surface pixels only (every camera ray of the pixel hits the scene); block relMSE on the 8x8 blocks made only of them.

"
log "comparing"
printf '\n%s' "$HEADER"
"$PY" "$HERE/compare.py" table "$RESULTS" --refs "$WORK/refs" --out "$WORK/comparison.md" \
    --metrics-out "$WORK/metrics.jsonl" --header "$HEADER"
# Ours / Mitsuba, the figures the goal is stated in.
"$PY" - "$WORK/metrics.jsonl" <<'PYEOF' | tee -a "$WORK/comparison.md"
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
print("\n| scene | renderer | relMSE / Mitsuba's | block relMSE / Mitsuba's | surface lum / reference's |")
print("|---|---|---:|---:|---:|")
for r in rows:
    if r["renderer"].startswith("mitsuba"):
        continue
    m = next(x for x in rows if x["scene"] == r["scene"] and x["renderer"].startswith("mitsuba"))
    print(f"| {r['scene']} | {r['renderer']} | {r['relmse'] / m['relmse']:.3f} | "
          f"{r['block_relmse'] / m['block_relmse']:.3f} | {r['lum_ratio']:.4f} |")
PYEOF
log "table in $WORK/comparison.md, images in $WORK/images, logs in $WORK/logs"
