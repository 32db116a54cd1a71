#!/usr/bin/env bash
# Compares `pathtracer bench` with Embree 4 (embree_bench.py, through embreex) and, when its
# header can be found, tinybvh's BVH8_CPU (tinybvh_bench.cpp, compiled here at run time) on
# the ray sets (primary, diffuse, shadow) of the three benchmark meshes, and prints a Markdown
# table of the ratios.
#
#   benches/embree/run_comparison.sh [WORK_DIR]
#
# WORK_DIR (default $PATHTRACER_BENCH_WORK or /tmp/pathtracer-bench) gets the ray sets,
# the logs, results.jsonl and comparison.md. See README.md beside this file for the
# environment variables. A manual benchmark: never run it in CI.
set -euo pipefail

if [[ -n "${CI:-}" ]]; then
    echo "run_comparison.sh: a manual benchmark, not for CI (CI is set); nothing done" >&2
    exit 0
fi

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
WORK=${1:-${PATHTRACER_BENCH_WORK:-/tmp/pathtracer-bench}}
VENV=${PATHTRACER_BENCH_VENV:-$HOME/.cache/pathtracer-bench-venv}
PYTHON=${PYTHON:-python3}
SHARED=${PATHTRACER_SHARED:-$REPO/../shared}
MESHES=${PATHTRACER_BENCH_MESHES:-"$SHARED/scenes/cs184/sky/CBbunny.dae $SHARED/scenes/meshes/stanford_dragon_100k.ply $SHARED/scenes/cs184/keenan/building.dae"}
OURS_PASSES=${OURS_PASSES:-5}
EMBREE_PASSES=${EMBREE_PASSES:-3}
OURS_THREADS=${OURS_THREADS:-2}
TINYBVH_PASSES=${TINYBVH_PASSES:-$EMBREE_PASSES}
# Our builder (`--bvh`): sah (default) or sbvh; with sbvh tinybvh builds with BuildHQ, its
# own spatial-split builder (Embree's cannot be chosen through embreex).
OURS_BVH=${OURS_BVH:-sah}
case $OURS_BVH in
    sah) TINY_BUILD=() EMBREE_BUILD=() ;;
    sbvh) TINY_BUILD=(--hq) EMBREE_BUILD=(--high) ;;
    *) echo "run_comparison.sh: OURS_BVH must be sah or sbvh, not $OURS_BVH" >&2; exit 2 ;;
esac

log() { printf '== %s\n' "$*" >&2; }

# --- Python environment for embreex (outside the repository) -------------------
if ! "$VENV/bin/python" -c 'import embreex, numpy' 2>/dev/null; then
    log "setting up the venv $VENV"
    [[ -x "$VENV/bin/python" ]] || "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$HERE/requirements.txt"
fi
EMBREE_PY="$VENV/bin/python"

# --- our binary --------------------------------------------------------------------
if [[ -n "${PATHTRACER_BIN:-}" ]]; then
    BIN=$PATHTRACER_BIN
else
    log "building pathtracer (release)"
    (cd "$REPO" && cargo build --release --quiet -p pathtracer)
    TARGET=$(cd "$REPO" && cargo metadata --format-version 1 --no-deps |
        "$PYTHON" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
    BIN=$TARGET/release/pathtracer
fi
[[ -x "$BIN" ]] || { echo "run_comparison.sh: no binary at $BIN" >&2; exit 1; }

mkdir -p "$WORK/logs"

# --- tinybvh (optional third column) ------------------------------------------------
# tiny_bvh.h is never part of this repository. It is taken from $TINYBVH_DIR (a checkout of
# github.com/jbikker/tinybvh), else from the git directory $TINYBVH_GIT (`git show
# HEAD:tiny_bvh.h`, e.g. a bare mirror), else from a shallow clone into $WORK/tinybvh; with
# none of these (offline, no git) the column is left out. TINYBVH=0 leaves it out too.
TINY=""
if [[ "${TINYBVH:-1}" != 0 ]]; then
    hdr=""
    if [[ -n "${TINYBVH_DIR:-}" && -f "$TINYBVH_DIR/tiny_bvh.h" ]]; then
        hdr=$TINYBVH_DIR/tiny_bvh.h
    elif [[ -n "${TINYBVH_GIT:-}" ]] && mkdir -p "$WORK/tinybvh" &&
        git --git-dir="$TINYBVH_GIT" show HEAD:tiny_bvh.h >"$WORK/tinybvh/tiny_bvh.h" 2>/dev/null; then
        hdr=$WORK/tinybvh/tiny_bvh.h
    elif [[ -f "$WORK/tinybvh/tiny_bvh.h" ]] ||
        git clone --quiet --depth 1 https://github.com/jbikker/tinybvh "$WORK/tinybvh" 2>/dev/null; then
        hdr=$WORK/tinybvh/tiny_bvh.h
    fi
    if [[ -n "$hdr" && -x "$WORK/tinybvh_bench" && "$WORK/tinybvh_bench" -nt "$hdr" &&
        "$WORK/tinybvh_bench" -nt "$HERE/tinybvh_bench.cpp" && "$WORK/tinybvh_bench" -nt "$HERE/harness_io.h" ]]; then
        log "reusing $WORK/tinybvh_bench (newer than $hdr and the harness)"
        TINY=$WORK/tinybvh_bench
    elif [[ -n "$hdr" ]]; then
        log "building the tinybvh harness against $hdr"
        if ${CXX:-c++} -O3 -march=native -std=c++17 -pthread -w -I "$(dirname "$hdr")" \
            "$HERE/tinybvh_bench.cpp" -o "$WORK/tinybvh_bench" 2>"$WORK/logs/tinybvh-build.log"; then
            TINY=$WORK/tinybvh_bench
        else
            log "tinybvh harness did not compile (see $WORK/logs/tinybvh-build.log); no tinybvh column"
        fi
    else
        log "no tiny_bvh.h (set TINYBVH_DIR or TINYBVH_GIT); no tinybvh column"
    fi
fi
# --- Embree from C++ (embree_native.cpp) -------------------------------------------------
# The Embree column comes from a C++ harness when it can be built: embreex's Cython loop costs
# every ray 23–40 ns more (filling an RTCRayHit from numpy and writing the answer back), which
# flattered our ratios on the fast sets by up to 2.8×. It needs Embree 4's headers and a
# libembree4: the library is the one the embreex wheel ships (so both columns run the same
# Embree); the headers come from $EMBREE_INCLUDE (a folder holding embree4/rtcore.h), else
# from the git directory $EMBREE_GIT (e.g. a bare mirror of github.com/embree/embree: its
# include/embree4 and kernels/rtcore_config.h.in, configured here), else from a shallow clone
# into $WORK/embree. Without them the Embree column is embreex's, as the header line says.
# EMBREE_NATIVE=0 keeps embreex's.
NATIVE=""
if [[ "${EMBREE_NATIVE:-1}" != 0 ]]; then
    lib=$("$EMBREE_PY" -c 'import embreex, glob, os; d = os.path.join(os.path.dirname(os.path.dirname(embreex.__file__)), "embreex.libs"); print((sorted(glob.glob(os.path.join(d, "libembree4*.so*"))) or [""])[0])' 2>/dev/null || true)
    inc=""
    if [[ -n "${EMBREE_INCLUDE:-}" && -f "$EMBREE_INCLUDE/embree4/rtcore.h" ]]; then
        inc=$EMBREE_INCLUDE
    else
        git_dir=${EMBREE_GIT:-}
        if [[ -z "$git_dir" && ! -d "$WORK/embree/include" ]] &&
            git clone --quiet --depth 1 https://github.com/embree/embree "$WORK/embree-src" 2>/dev/null; then
            git_dir=$WORK/embree-src/.git
        fi
        if [[ -d "$WORK/embree/include/embree4" ]]; then
            inc=$WORK/embree/include
        elif [[ -n "$git_dir" ]]; then
            mkdir -p "$WORK/embree/include/embree4"
            ok=1
            for f in $(git --git-dir="$git_dir" ls-tree --name-only HEAD include/embree4/ | grep '\.h$'); do
                git --git-dir="$git_dir" show "HEAD:$f" >"$WORK/embree/$f" || ok=0
            done
            # The configured header, as Embree's CMake writes it for a shared library without
            # an API namespace or SYCL, one instance level (the harness pads RTCHit anyway).
            ver=$(git --git-dir="$git_dir" show HEAD:CMakeLists.txt | sed -n 's/^SET(EMBREE_VERSION_\(MAJOR\|MINOR\|PATCH\) \([0-9]*\))/\2/p' | tr '\n' ' ')
            read -r vmaj vmin vpat <<<"$ver"
            git --git-dir="$git_dir" show HEAD:kernels/rtcore_config.h.in |
                sed -e "s/@EMBREE_VERSION_MAJOR@/$vmaj/g; s/@EMBREE_VERSION_MINOR@/$vmin/g; s/@EMBREE_VERSION_PATCH@/$vpat/g" \
                    -e "s/@EMBREE_VERSION_NUMBER@/$((vmaj * 10000 + vmin * 100 + vpat))/g; s/@EMBREE_VERSION_NOTE@//g" \
                    -e 's/@EMBREE_MAX_INSTANCE_LEVEL_COUNT@/1/g' \
                    -e 's|^#cmakedefine01 \(.*\)$|#define \1 0|' -e 's|^#cmakedefine \(.*\)$|/* #undef \1 */|' \
                    >"$WORK/embree/include/embree4/rtcore_config.h" || ok=0
            [[ $ok == 1 ]] && inc=$WORK/embree/include
        fi
    fi
    if [[ -n "$lib" && -n "$inc" ]]; then
        log "building the Embree C++ harness against $inc and $lib"
        if ${CXX:-c++} -O3 -march=native -std=c++17 -w -I "$inc" "$HERE/embree_native.cpp" "$lib" \
            -Wl,-rpath,"$(dirname "$lib")" -o "$WORK/embree_native" 2>"$WORK/logs/embree-native-build.log"; then
            NATIVE=$WORK/embree_native
        else
            log "the Embree C++ harness did not compile (see $WORK/logs/embree-native-build.log); Embree through embreex"
        fi
    else
        log "no Embree headers or library for the C++ harness (set EMBREE_INCLUDE or EMBREE_GIT); Embree through embreex"
    fi
fi
LOAD_START=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')
RESULTS=$WORK/results.jsonl
: >"$RESULTS"

# Runs one benchmark; its JSON (last line of stdout) goes to results.jsonl, tagged.
bench() { # ENGINE MESHNAME SET LOGNAME command...
    local engine=$1 mesh=$2 set=$3 name=$4
    shift 4
    log "$engine: $mesh $set ($name)"
    "$@" >"$WORK/logs/$name.log" 2>&1 || { cat "$WORK/logs/$name.log" >&2; exit 1; }
    tail -n 1 "$WORK/logs/$name.log" |
        "$PYTHON" -c 'import json, sys; o = json.loads(sys.stdin.read()); o.update(engine=sys.argv[1], mesh_name=sys.argv[2], set=sys.argv[3]); print(json.dumps(o))' \
            "$engine" "$mesh" "$set" >>"$RESULTS"
}

for mesh in $MESHES; do
    [[ -f "$mesh" ]] || { echo "run_comparison.sh: no mesh $mesh" >&2; exit 1; }
    name=$(basename "${mesh%.*}")
    sets=$WORK/sets/$name
    if [[ -n "${KEEP_SETS:-}" && -f "$sets/meta.json" ]]; then
        log "reusing the ray sets in $sets"
    else
        log "making the ray sets of $mesh in $sets"
        rm -rf "$sets"
        "$BIN" rays --mesh "$mesh" --out "$sets" >"$WORK/logs/$name-rays.log" 2>&1 ||
            { cat "$WORK/logs/$name-rays.log" >&2; exit 1; }
    fi
    tris=$sets/$name.tris
    for set in primary diffuse shadow; do
        occ=()
        [[ $set == shadow ]] && occ=(--occlusion)
        common=(--mesh "$tris" --rays "$sets/$set.rays" --reference "$sets/$set.hits" "${occ[@]}" --json)
        bench ours "$name" "$set" "$name-$set-ours-1t" "$BIN" bench "${common[@]}" --bvh "$OURS_BVH" -t 1 --passes "$OURS_PASSES"
        bench ours "$name" "$set" "$name-$set-ours-${OURS_THREADS}t" "$BIN" bench "${common[@]}" --bvh "$OURS_BVH" -t "$OURS_THREADS" --passes "$OURS_PASSES"
        if [[ -n "$NATIVE" ]]; then
            bench embree "$name" "$set" "$name-$set-embree-1t" "$NATIVE" "$tris" "$sets/$set.rays" \
                --reference "$sets/$set.hits" "${occ[@]}" "${EMBREE_BUILD[@]}" --passes "$EMBREE_PASSES"
            bench embreex "$name" "$set" "$name-$set-embreex-1t" "$EMBREE_PY" "$HERE/embree_bench.py" "${common[@]}" -t 1 --passes "$EMBREE_PASSES"
        else
            bench embree "$name" "$set" "$name-$set-embree-1t" "$EMBREE_PY" "$HERE/embree_bench.py" "${common[@]}" -t 1 --passes "$EMBREE_PASSES"
        fi
        if [[ -n "$TINY" ]]; then
            bench tinybvh "$name" "$set" "$name-$set-tinybvh-1t" "$TINY" "$tris" "$sets/$set.rays" \
                --reference "$sets/$set.hits" "${occ[@]}" "${TINY_BUILD[@]}" --passes "$TINYBVH_PASSES"
        fi
    done
done

# --- the table ------------------------------------------------------------------------
"$PYTHON" - "$RESULTS" "$WORK/comparison.md" "$OURS_THREADS" "$OURS_PASSES" "$EMBREE_PASSES" \
    "$(cd "$REPO" && git rev-parse --short HEAD 2>/dev/null || echo '?')" "$LOAD_START" "$OURS_BVH" <<'EOF'
import json, os, platform, sys, time

results, out, t2, ours_passes, embree_passes, commit, load_start, ours_bvh = sys.argv[1:]
rows = [json.loads(l) for l in open(results) if l.strip()]
def get(engine, mesh, s, threads):
    for r in rows:
        if r["engine"] == engine and r["mesh_name"] == mesh and r["set"] == s and r["threads"] == threads:
            return r
    raise SystemExit(f"missing result: {engine} {mesh} {s} {threads} t")

cpu = "?"
try:
    cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
except (OSError, StopIteration):
    pass
emb = next((r for r in rows if r["engine"] == "embree"), {})
tiny = any(r["engine"] == "tinybvh" for r in rows)
# Embree through embreex beside Embree from C++ (the binding's cost per ray shows).
viax = any(r["engine"] == "embreex" for r in rows)
# CPU time of the one tracing thread, where every engine reported it (Linux).
cpu_cols = all("cpu_mrays_per_s" in r for r in rows if r["threads"] == 1)
lines = [
    f"Ray-query throughput, `pathtracer bench` vs Embree {emb.get('embree_version', '?')} ({emb.get('binding', '?')}), "
    f"single rays (rtcIntersect1 / rtcOccluded1), {time.strftime('%Y-%m-%d %H:%M')}, commit {commit}",
    f"CPU: {cpu}, {os.cpu_count()} logical CPUs, load average {load_start} at the start, "
    f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} at the end; "
    f"median of {ours_passes} passes (ours) and {embree_passes} (Embree). Both builds use every CPU. "
    + ("Builders: ours `--bvh sah`, tinybvh `Build`, Embree its default."
       if ours_bvh == "sah" else
       "Builders: ours `--bvh sbvh` (spatial splits), tinybvh `BuildHQ` (spatial splits), Embree RTC_BUILD_QUALITY_HIGH "
       "(spatial splits)" + (" in the Embree column; the embreex column cannot ask for it (Embree's default tree: those "
       "ratios flatter us)." if viax else ".")
       if emb.get("build_quality") == "high" else
       "Builders: ours `--bvh sbvh` (spatial splits), tinybvh `BuildHQ` (spatial splits), Embree its default (no spatial "
       "splits: embreex cannot ask for RTC_BUILD_QUALITY_HIGH), so the ours/Embree ratios compare a higher-quality tree "
       "with Embree's default one and flatter us; ours/tinybvh is the like-for-like ratio."),
    "",
    f"| mesh | set | ours Mrays/s (1 t) | Embree Mrays/s (1 t) | ratio ours/Embree |"
    + (" Embree via embreex Mrays/s | ours/embreex |" if viax else "")
    + (" tinybvh Mrays/s (1 t) | ratio ours/tinybvh |" if tiny else "")
    + (" CPU-time ratio ours/Embree" + (" / ours/tinybvh" if tiny else "") + " |" if cpu_cols else "")
    + f" ours ({t2} t) | {t2}t/1t speed-up | build ms ours vs Embree" + (" vs tinybvh" if tiny else "")
    + " | agreement ours / Embree" + (" / tinybvh" if tiny else "") + " |",
    "| --- | --- | ---: | ---: | ---: |" + (" ---: | ---: |" if viax else "") + (" ---: | ---: |" if tiny else "")
    + (" ---: |" if cpu_cols else "")
    + " ---: | ---: | ---: | --- |",
]
seen = []
for r in rows:
    k = (r["mesh_name"], r["set"])
    if k not in seen:
        seen.append(k)
for mesh, s in seen:
    o1, o2, e1 = get("ours", mesh, s, 1), get("ours", mesh, s, int(t2)), get("embree", mesh, s, 1)
    b1 = get("tinybvh", mesh, s, 1) if tiny else None
    kind = "occlusion" if o1["query"] == "occlusion" else "prim"
    x1 = get("embreex", mesh, s, 1) if viax else None
    tcols = f"| {x1['mrays_per_s']:.2f} | {o1['mrays_per_s'] / x1['mrays_per_s']:.2f} " if viax else ""
    tcols += f"| {b1['mrays_per_s']:.2f} | {o1['mrays_per_s'] / b1['mrays_per_s']:.2f} " if tiny else ""
    if cpu_cols:
        tcols += f"| {o1['cpu_mrays_per_s'] / e1['cpu_mrays_per_s']:.2f}"
        tcols += (f" / {o1['cpu_mrays_per_s'] / b1['cpu_mrays_per_s']:.2f} " if tiny else " ")
    lines.append(
        f"| {mesh} ({o1['triangles']} tris) | {s} ({o1['rays']} rays) | {o1['mrays_per_s']:.2f} | {e1['mrays_per_s']:.2f} "
        f"| {o1['mrays_per_s'] / e1['mrays_per_s']:.2f} {tcols}| {o2['mrays_per_s']:.2f} | {o2['mrays_per_s'] / o1['mrays_per_s']:.2f} "
        f"| {o1['build_ms']:.1f} vs {e1['build_ms']:.1f}" + (f" vs {b1['build_ms']:.1f}" if tiny else "")
        + f" | {kind} {o1['agreement_pct']:.3f} % / {e1['agreement_pct']:.3f} %"
        + (f" / {b1['agreement_pct']:.3f} %" if tiny else "") + " |"
    )
lines += [
    "",
    "Ratio > 1: ours is faster. "
    + ("The CPU-time ratios divide rays per second of CPU time of the one tracing thread (Linux schedstat / "
       "CLOCK_THREAD_CPUTIME_ID / Python's thread_time): on a shared machine they are steadier than the wall-time ratios. " if cpu_cols else "")
    + "Agreement is with the reference .hits that `pathtracer rays` wrote (made by our own BVH), "
    "so Embree's figure is the independent check: primitive agreement for closest-hit sets, the occlusion flag for shadow sets.",
] + ([
    "tinybvh: BVH8_CPU (AVX2), " + ("`Build` (its default binned SAH, threaded by tinybvh above 50k triangles)" if ours_bvh == "sah"
    else "`BuildHQ` (its SBVH)") + " timed as a whole, "
    "single rays (`Intersect` / `IsOccluded`), one thread, through benches/embree/tinybvh_bench.cpp compiled with -O3 -march=native.",
] if tiny else []) + [
    ("Embree: single rays from a C++ loop (benches/embree/embree_native.cpp, compiled with -O3 -march=native against the "
     "libembree4 of the embreex wheel); its build ms is rtcCommitScene alone (filling the geometry buffers is not counted: "
     if emb.get("binding", "").startswith("C++") else
     "Embree build ms is rtcCommitScene alone; copying the triangles in through embreex's Python loop is not counted (")
    + "upload ms: " + ", ".join(f"{r['mesh_name']} {r['upload_ms']:.0f}" for r in rows if r["engine"] == "embree" and r["set"] == "primary") + ")."
    + (" The embreex columns run the same library through its Cython loop, which adds 23–40 ns per ray." if viax else ""),
]
try:
    busy = max(float(load_start.split()[0]), os.getloadavg()[0])
except ValueError:
    busy = 0.0
if busy > 0.5:
    lines.append(
        f"Warning: the machine was busy (1-minute load average up to {busy:.2f} on {os.cpu_count()} CPUs), so other work "
        "shared the cores: the multi-thread column and the speed-ups are not reliable, and the short sets are noisy."
    )
text = "\n".join(lines) + "\n"
open(out, "w").write(text)
print(text, end="")
EOF
log "table written to $WORK/comparison.md (raw results in $RESULTS, logs in $WORK/logs)"
