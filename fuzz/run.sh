#!/usr/bin/env bash
# Fuzzes every scene parser for a bounded time each (default 60 s; FUZZ_SECONDS overrides).
# Needs the nightly toolchain and cargo-fuzz:  rustup toolchain install nightly;
# cargo install cargo-fuzz. Seeds come from the project's scenes and test data.
# A crash is saved under fuzz/artifacts/TARGET/; turn it into a regression test in
# crates/scene/tests/fuzz_regressions.rs (copy the input to crates/scene/tests/data/fuzz/).
set -euo pipefail
cd "$(dirname "$0")"
secs="${FUZZ_SECONDS:-60}"
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(collada ply obj gltf native)
seed() { # seed TARGET PATTERN...
    local t="$1"; shift
    mkdir -p "corpus/$t"
    for f in "$@"; do [ -f "$f" ] && cp "$f" "corpus/$t/" || true; done
}
seed collada ../scenes/*.dae
seed ply ../crates/scene/tests/data/*.ply
seed obj ../scenes/*.obj ../crates/scene/tests/data/*.obj
seed gltf ../crates/scene/tests/data/*.gltf ../crates/scene/tests/data/*.glb
seed native ../scenes/*.toml
for t in "${targets[@]}"; do
    echo "== fuzzing $t for ${secs}s"
    cargo +nightly fuzz run "$t" "corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 -max_len=65536
done
