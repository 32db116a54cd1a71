// tinybvh's BVH8_CPU (AVX2) on the ray sets of shared/formats/rays.md, printed like
// `pathtracer bench --json` (the same keys on the last line).
//
// This file is the project's own harness; tinybvh itself (tiny_bvh.h) is NOT part of the
// repository: run_comparison.sh compiles this file against a tiny_bvh.h it finds at run
// time ($TINYBVH_DIR, a git mirror, or a clone of github.com/jbikker/tinybvh).
//
//   c++ -O3 -march=native -std=c++17 -pthread -I TINYBVH_DIR tinybvh_bench.cpp -o tinybvh_bench
//   tinybvh_bench MESH.tris SET.rays [--reference SET.hits] [--occlusion] [--passes N] [--hq]
//
// One tracing thread, single rays (BVH8_CPU::Intersect / IsOccluded). The build is
// BVH8_CPU::Build (tinybvh's default binned SAH, threaded by tinybvh itself above 50k
// triangles, then the conversion to its 8-wide layout), or with --hq BVH8_CPU::BuildHQ
// (its SBVH: binned SAH with spatial splits, the peer of `pathtracer bench --bvh sbvh`);
// its time is the whole call.
#define TINYBVH_IMPLEMENTATION
#include "tiny_bvh.h"

#include "harness_io.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

int main(int argc, char** argv) {
    const HarnessArgs args = parse_args(argc, argv, "--hq");
    const HarnessInputs in = read_inputs(args);
    const char* mesh = args.mesh;
    const char* rays_path = args.rays;
    const char* ref = args.ref;
    const bool occlusion = args.occlusion, hq = args.quality;
    const int passes = args.passes;
    const uint64_t nt = in.nt, nr = in.nr;
    const float* tf = in.tris;
    const float* rf = in.rays;
    std::vector<tinybvh::bvhvec4> verts(nt * 3);
    for (uint64_t i = 0; i < nt * 3; i++) verts[i] = tinybvh::bvhvec4(tf[3 * i], tf[3 * i + 1], tf[3 * i + 2], 0);

    tinybvh::BVH8_CPU bvh;
    auto b0 = std::chrono::steady_clock::now();
    if (hq) bvh.BuildHQ(verts.data(), (uint32_t)nt);
    else bvh.Build(verts.data(), (uint32_t)nt);
    double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - b0).count();

    std::vector<tinybvh::Ray> rays(nr);
    for (uint64_t i = 0; i < nr; i++) {
        const float* r = rf + 8 * i;
        if (r[3] != 0.0f) { std::fprintf(stderr, "%s: ray %llu has tnear != 0, not supported\n", rays_path, (unsigned long long)i); return 1; }
        float tfar = std::min(r[7], 1e30f);
        rays[i] = tinybvh::Ray(tinybvh::bvhvec3(r[0], r[1], r[2]), tinybvh::bvhvec3(r[4], r[5], r[6]), tfar);
    }
    std::vector<tinybvh::Ray> work(nr);
    std::vector<uint8_t> occ(nr);
    const PassTimes pt = time_passes(
        passes, nr, [&] { std::memcpy((void*)work.data(), rays.data(), nr * sizeof(tinybvh::Ray)); },  // fresh tfar
        [&] {
            if (occlusion) {
                for (uint64_t i = 0; i < nr; i++) occ[i] = bvh.IsOccluded(work[i]);
            } else {
                for (uint64_t i = 0; i < nr; i++) bvh.Intersect(work[i]);
            }
        });
    const double median = pt.median_s, mrays = pt.mrays, cpu_mrays = pt.cpu_mrays;
    uint64_t hit = 0;
    std::vector<uint32_t> prim(nr);
    for (uint64_t i = 0; i < nr; i++) {
        bool h = occlusion ? occ[i] != 0 : work[i].hit.t < std::min(rf[8 * i + 7], 1e30f);
        prim[i] = h ? (occlusion ? 0u : work[i].hit.prim) : 0xFFFFFFFFu;
        hit += h;
    }
    std::printf("%s: %llu triangles, tinybvh BVH8_CPU built in %.1f ms; %llu %s rays (%llu hit), 1 thread: %.2f Mrays/s (median of %d passes, %.1f ms)\n",
                mesh, (unsigned long long)nt, build_ms, (unsigned long long)nr, occlusion ? "occlusion" : "closest",
                (unsigned long long)hit, mrays, passes, median * 1e3);
    double agreement = ref ? agreement_pct(ref, prim, occlusion) : -1;
    std::printf("{\"mesh\":\"%s\",\"triangles\":%llu,\"build_ms\":%.3f,\"rays\":%llu,\"query\":\"%s\",\"threads\":1,\"mrays_per_s\":%.4f,\"cpu_mrays_per_s\":%.4f",
                mesh, (unsigned long long)nt, build_ms, (unsigned long long)nr, occlusion ? "occlusion" : "closest", mrays, cpu_mrays);
    if (ref) std::printf(",\"agreement_pct\":%.4f", agreement);
    std::printf(",\"engine\":\"tinybvh\",\"layout\":\"BVH8_CPU\"}\n");
    return 0;
}
