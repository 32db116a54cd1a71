#!/usr/bin/env bash
# Renders CS184 scenes with our path tracer, with Mitsuba 3 (scalar_rgb and llvm_ad_rgb) and
# with Blender Cycles (where `blender` is installed) at the same settings, compares every image
# with the converged Mitsuba references in shared/refs, and prints a Markdown table (time,
# samples/s, relMSE, block relMSE, ratios).
#
#   benches/mitsuba/run_comparison.sh [WORK_DIR]
#
# WORK_DIR (default $PATHTRACER_MITSUBA_WORK or /tmp/pathtracer-mitsuba) gets the images,
# the logs, results.jsonl, metrics.jsonl and comparison.md. See README.md beside this file
# for the environment variables. A manual benchmark: never run it in CI.
set -euo pipefail

if [[ -n "${CI:-}" ]]; then
    echo "run_comparison.sh: a manual benchmark, not for CI (CI is set); nothing done" >&2
    exit 0
fi

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
WORK=${1:-${PATHTRACER_MITSUBA_WORK:-/tmp/pathtracer-mitsuba}}
VENV=${PATHTRACER_MITSUBA_VENV:-$HOME/.cache/pathtracer-mitsuba-venv}
PYTHON=${PYTHON:-python3}
SHARED=${PATHTRACER_SHARED:-$REPO/../shared}
REFS=${PATHTRACER_REFS:-$SHARED/refs}
SCENES=${PATHTRACER_MITSUBA_SCENES:-"$SHARED/scenes/cs184/sky/CBbunny.dae $SHARED/scenes/cs184/sky/CBspheres_lambertian.dae"}
SPP=${SPP:-64}
MAX_DEPTH=${MAX_DEPTH:-5} # CS184's -m; Mitsuba's max_depth is this + 1
THREADS=${THREADS:-2}
SEED=${SEED:-0}
WIDTH=480
HEIGHT=360
MITSUBA_VARIANTS=${MITSUBA_VARIANTS:-"llvm_ad_rgb"}
OURS_VARIANTS=${OURS_VARIANTS:-"rr"}
OURS_SAMPLERS=${OURS_SAMPLERS:-"cmj sobol zsobol stratified independent"}
MITSUBA_SAMPLERS=${MITSUBA_SAMPLERS:-"independent multijitter ldsampler orthogonal"}
WARMUP=${WARMUP:-1} # 1: the JIT variants render once untimed first (Dr.Jit kernel cache hot)
CYCLES_BLENDER=${CYCLES_BLENDER:-blender}          # Blender Cycles (Debian: apt-get install blender)
CYCLES_SAMPLERS=${CYCLES_SAMPLERS-"sobol pmj"}     # empty: no Cycles rows

log() { printf '== %s\n' "$*" >&2; }
now() { echo "${EPOCHREALTIME/,/.}"; }
elapsed() { "$PY" -c 'import sys; print(f"{float(sys.argv[2]) - float(sys.argv[1]):.3f}")' "$1" "$2"; }

if [[ "$SPP" -lt 2 ]]; then
    # With -s 1 ours shoots through the pixel centre (CS184), Mitsuba through a random point.
    echo "run_comparison.sh: SPP must be at least 2 (ours renders -s 1 through the pixel centres)" >&2
    exit 1
fi
for s in $SCENES; do [[ -f "$s" ]] || { echo "run_comparison.sh: no scene $s" >&2; exit 1; }; done

# --- Python environment with Mitsuba (outside the repository) ---------------------------
if ! "$VENV/bin/python" -c 'import mitsuba, numpy' 2>/dev/null; then
    log "setting up the venv $VENV"
    [[ -x "$VENV/bin/python" ]] || "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$HERE/requirements.txt"
fi
PY=$VENV/bin/python
CONVERT=$HERE/cs184_to_mitsuba.py
mkdir -p "$WORK/logs" "$WORK/images" "$WORK/meshes"

# --- llvm_ad_rgb: find a libLLVM whose backend compiles Dr.Jit's kernels ------------------
# The Dr.Jit 1.5 wheel loads a system libLLVM; LLVM 15 aborts on its kernels ("Cannot select:
# fminimum"), LLVM 19 (Debian 12: apt-get install libllvm19) works. A tiny render is the probe.
probe_llvm() { # [LIBLLVM]
    local first_scene=${SCENES%% *}
    timeout -s KILL 300 env ${1:+DRJIT_LIBLLVM_PATH=$1} "$PY" "$CONVERT" render "$first_scene" -r 16 12 -s 2 \
        --variant llvm_ad_rgb -t 1 --mesh-dir "$WORK/meshes/probe" -o "$WORK/logs/llvm_probe.exr" \
        --json >"$WORK/logs/llvm_probe.json" 2>"$WORK/logs/llvm_probe.log"
}
probed_lib() { "$PY" -c 'import json, sys; print(json.loads(open(sys.argv[1]).read().splitlines()[-1])["libllvm"])' "$WORK/logs/llvm_probe.json"; }
LLVM_NOTE=""
if [[ " $MITSUBA_VARIANTS " == *" llvm_ad_rgb "* ]]; then
    if probe_llvm "${DRJIT_LIBLLVM_PATH:-}"; then
        LLVM_NOTE="$(probed_lib) (${DRJIT_LIBLLVM_PATH:+from DRJIT_LIBLLVM_PATH}${DRJIT_LIBLLVM_PATH:-found by Dr.Jit itself})"
    else
        found=""
        # candidates, newest version first
        for lib in $( (ldconfig -p 2>/dev/null | awk '/libLLVM/ {print $NF}'; ls /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null) |
            sort -u | while read -r l; do
                echo "$(basename "$l" | grep -o '[0-9][0-9]*' | head -n 1) $l"
            done | sort -k1,1nr | awk '{print $2}'); do
            if probe_llvm "$lib"; then found=$lib; break; fi
        done
        if [[ -n "$found" ]]; then
            export DRJIT_LIBLLVM_PATH=$found
            LLVM_NOTE="$(probed_lib) (DRJIT_LIBLLVM_PATH=$found, found by this script)"
        else
            log "llvm_ad_rgb does not work here (see $WORK/logs/llvm_probe.log); skipped." \
                "Install a newer libLLVM (Debian 12: apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH"
            MITSUBA_VARIANTS=${MITSUBA_VARIANTS//llvm_ad_rgb/}
            LLVM_NOTE="not available"
        fi
    fi
    [[ "$LLVM_NOTE" == "not available" ]] || log "llvm_ad_rgb works with $LLVM_NOTE"
fi

# --- Blender Cycles ----------------------------------------------------------------------------
CYCLES_NOTE="not run"
if [[ -n "$CYCLES_SAMPLERS" ]]; then
    if command -v "$CYCLES_BLENDER" >/dev/null 2>&1; then
        CYCLES_NOTE="$("$CYCLES_BLENDER" --version 2>/dev/null | head -n 1) ($(command -v "$CYCLES_BLENDER")), samplers $CYCLES_SAMPLERS"
        log "Cycles: $CYCLES_NOTE"
    else
        log "no $CYCLES_BLENDER on PATH: Cycles skipped (Debian: apt-get install blender; or set CYCLES_BLENDER)"
        CYCLES_SAMPLERS=""
        CYCLES_NOTE="not available"
    fi
fi

# --- our binary ----------------------------------------------------------------------------
target_dir() { # the cargo target directory of the workspace at $1
    (cd "$1" && cargo metadata --format-version 1 --no-deps |
        "$PY" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
}
BUILT_FROM=""
REV=$(git -C "$REPO" rev-parse --short HEAD 2>/dev/null || echo '?')
if [[ -n "${PATHTRACER_BIN:-}" ]]; then
    BIN=$PATHTRACER_BIN
    BUILT_FROM="PATHTRACER_BIN"
else
    log "building pathtracer (release)"
    if (cd "$REPO" && cargo build --release --quiet -p pathtracer) 2>"$WORK/logs/build.log"; then
        BIN=$(target_dir "$REPO")/release/pathtracer
        BUILT_FROM="working tree at $REV"
    else
        # Someone is mid-edit: build the last commit instead (git archive only reads).
        log "the working tree does not build (see $WORK/logs/build.log); building HEAD in $WORK/src-head"
        rm -rf "$WORK/src-head"
        mkdir -p "$WORK/src-head"
        git -C "$REPO" archive HEAD | tar -x -C "$WORK/src-head"
        (cd "$WORK/src-head" && CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$WORK/target-head} \
            cargo build --release --quiet -p pathtracer) 2>>"$WORK/logs/build.log" ||
            { cat "$WORK/logs/build.log" >&2; exit 1; }
        BIN=${CARGO_TARGET_DIR:-$WORK/target-head}/release/pathtracer
        BUILT_FROM="HEAD $REV (git archive; the working tree did not build)"
    fi
fi
[[ -x "$BIN" ]] || { echo "run_comparison.sh: no binary at $BIN" >&2; exit 1; }
DIRTY=$(git --no-optional-locks -C "$REPO" status --porcelain --untracked-files=no 2>/dev/null | wc -l)
if [[ "$BUILT_FROM" == "working tree at $REV" && "$DIRTY" != 0 ]]; then
    BUILT_FROM="working tree ($DIRTY modified tracked files over $REV)"
fi

LOAD_START=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')
DATE=$(date -u '+%Y-%m-%d %H:%M UTC')
RESULTS=$WORK/results.jsonl
: >"$RESULTS"

record() { # JSON fields as key=value (numbers/strings decided by the value) → results.jsonl
    "$PY" -c '
import json, sys
o = {}
for kv in sys.argv[1:]:
    k, v = kv.split("=", 1)
    try:
        o[k] = int(v)
    except ValueError:
        try:
            o[k] = float(v)
        except ValueError:
            o[k] = v
print(json.dumps(o))' "$@" >>"$RESULTS"
}

for scene in $SCENES; do
    name=$(basename "${scene%.*}")
    for smp in $OURS_SAMPLERS; do
    for v in $OURS_VARIANTS; do
        case $v in
            rr) label="ours $smp"; extra=() ;;
            no-rr) label="ours $smp --no-rr"; extra=(--no-rr) ;;
            *) echo "run_comparison.sh: unknown OURS_VARIANTS entry $v" >&2; exit 1 ;;
        esac
        img=$WORK/images/${name}_ours_${smp}_$v.exr
        logf=$WORK/logs/${name}_ours_${smp}_$v.log
        log "$name: $label, $SPP spp"
        t0=$(now)
        "$BIN" "$scene" -s "$SPP" -l 1 -m "$MAX_DEPTH" -r $WIDTH $HEIGHT -t "$THREADS" --seed "$SEED" \
            --sampler "$smp" "${extra[@]}" -f "$img" >"$logf" 2>&1 || { cat "$logf" >&2; exit 1; }
        t1=$(now)
        render_s=$(sed -n 's/.*render \([0-9.]*\) s.*/\1/p' "$logf" | head -n 1)
        rays=$(sed -n 's/.* \([0-9]*\) rays.*/\1/p' "$logf" | head -n 1)
        record scene="$name" renderer="$label" spp="$SPP" width=$WIDTH height=$HEIGHT threads="$THREADS" \
            wall_s="$(elapsed "$t0" "$t1")" render_s="${render_s:-0}" rays="${rays:-0}" image="$img"
    done
    done
    for variant in $MITSUBA_VARIANTS; do
    for msmp in $MITSUBA_SAMPLERS; do
        img=$WORK/images/${name}_mitsuba_${variant}_$msmp.exr
        logf=$WORK/logs/${name}_mitsuba_${variant}_$msmp.log
        warm=()
        [[ "$WARMUP" == 1 && "$variant" == llvm_* ]] && warm=(--warmup)
        log "$name: mitsuba $variant $msmp, $SPP spp${warm:+ (after an untimed warm-up render)}"
        t0=$(now)
        "$PY" "$CONVERT" render "$scene" -o "$img" --variant "$variant" -s "$SPP" -m "$MAX_DEPTH" \
            -r $WIDTH $HEIGHT -t "$THREADS" --seed "$SEED" --sampler "$msmp" "${warm[@]}" \
            --mesh-dir "$WORK/meshes/$name" --json >"$logf.json" 2>"$logf" || { cat "$logf" >&2; exit 1; }
        t1=$(now)
        "$PY" -c '
import json, sys
# The last JSON line (Mitsuba writes its log to stdout too, with colour codes).
line = [l for l in open(sys.argv[1]).read().splitlines() if "{" in l][-1]
o = json.loads(line[line.index("{"):])
r = {"scene": sys.argv[2], "renderer": sys.argv[3], "spp": o.get("spp_effective", int(sys.argv[4])), "width": o["width"],
     "height": o["height"], "threads": o["threads"],
     "wall_s": float(sys.argv[5]) - o.get("warmup_s", 0.0),
     "render_s": o["render_s"], "load_s": o["load_s"], "image": sys.argv[6]}
if o.get("jit"):
    r["jit"] = o["jit"]
print(json.dumps(r))' "$logf.json" "$name" "mitsuba $variant $msmp" "$SPP" "$(elapsed "$t0" "$t1")" "$img" >>"$RESULTS"
    done
    done
    # Blender Cycles: the same translation (cs184_to_cycles.py prepare, with this venv's numpy),
    # rendered in a fresh Blender per sampler; diffuse scenes only (a scene it cannot translate
    # is skipped with a note).
    if [[ -n "$CYCLES_SAMPLERS" ]]; then
        cdir=$WORK/cycles/$name
        if "$PY" "$HERE/cs184_to_cycles.py" prepare "$scene" "$cdir" -r $WIDTH $HEIGHT \
            >"$WORK/logs/${name}_cycles_prepare.log" 2>&1; then
            for csmp in $CYCLES_SAMPLERS; do
                img=$WORK/images/${name}_cycles_$csmp.exr
                logf=$WORK/logs/${name}_cycles_$csmp.log
                log "$name: cycles $csmp, $SPP spp"
                t0=$(now)
                "$CYCLES_BLENDER" -b --factory-startup --python-exit-code 1 --python "$HERE/cs184_to_cycles.py" -- \
                    render "$cdir/scene.json" -o "$img" -s "$SPP" -m "$MAX_DEPTH" --seed "$SEED" -t "$THREADS" \
                    --sampler "$csmp" --json >"$logf" 2>&1 || { tail -n 20 "$logf" >&2; exit 1; }
                t1=$(now)
                "$PY" -c '
import json, sys
o = json.loads([l for l in open(sys.argv[1]).read().splitlines() if l.startswith("{")][-1])
print(json.dumps({"scene": sys.argv[2], "renderer": sys.argv[3], "spp": o["spp"], "width": o["width"],
                  "height": o["height"], "threads": o["threads"], "wall_s": float(sys.argv[4]),
                  "render_s": o["render_s"], "load_s": o["load_s"], "image": sys.argv[5]}))' \
                    "$logf" "$name" "cycles $csmp" "$(elapsed "$t0" "$t1")" "$img" >>"$RESULTS"
            done
        else
            log "$name: not translated for Cycles ($(tail -n 1 "$WORK/logs/${name}_cycles_prepare.log")); no Cycles rows"
        fi
    fi
    # The yardstick: the 64-spp Mitsuba render shipped with the references (no timing).
    if [[ -f "$REFS/${name}_m5_64spp.exr" ]]; then
        record scene="$name" renderer="reference 64 spp (refs/, other seed)" spp=64 width=$WIDTH \
            height=$HEIGHT image="$REFS/${name}_m5_64spp.exr"
    fi
done

LOAD_END=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')
MTS_VERSION=$("$PY" -c 'import mitsuba; print(mitsuba.__version__)')
CPU=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo 2>/dev/null | head -n 1)
HEADER="Run $DATE on $(nproc) cores (${CPU:-unknown CPU}); load average (1, 5, 15 min) $LOAD_START at the start, $LOAD_END at the end.
Ours: $BIN, built from $BUILT_FROM, -t $THREADS, samplers $OURS_SAMPLERS. Mitsuba $MTS_VERSION with $THREADS threads, samplers $MITSUBA_SAMPLERS (JIT variants warmed up: $WARMUP); llvm_ad_rgb: ${LLVM_NOTE:-not run}.
Cycles: $CYCLES_NOTE${CYCLES_SAMPLERS:+; $THREADS threads, CPU, no adaptive sampling, denoising or clamping, box filter, max_bounces $((MAX_DEPTH > 0 ? MAX_DEPTH - 1 : 0)) (benches/mitsuba/cs184_to_cycles.py)}.
$SPP spp, CS184 -m $MAX_DEPTH (Mitsuba max_depth $((MAX_DEPTH + 1))), ${WIDTH}x$HEIGHT; errors against $REFS/*_m5.exr.
time = the whole process (wall clock, less Mitsuba's warm-up render); render = the render alone (ours: its \"render\" figure; Mitsuba: mi.render; Cycles: Blender's render call, with its scene sync, BVH build and EXR write); samples/s = W·H·spp / render; render × relMSE = cost at equal error.

"
log "comparing"
printf '\n%s' "$HEADER"
"$PY" "$HERE/compare.py" table "$RESULTS" --refs "$REFS" --out "$WORK/comparison.md" \
    --metrics-out "$WORK/metrics.jsonl" --header "$HEADER"
log "table in $WORK/comparison.md, images in $WORK/images, logs in $WORK/logs"
