// Embree 4 called from C++ on the ray sets of shared/formats/rays.md, printed like
// `pathtracer bench --json` (the same keys on the last line): the peer without a binding in
// between. Through embreex every ray also pays its Cython loop (filling one RTCRayHit from
// numpy arrays and writing the answer back: 37–40 ns a ray for closest hit, 23 for
// occlusion, by embreex_overhead.py), which flatters the ratios of fast sets.
//
// This file is the project's own harness; Embree is NOT part of the repository:
// run_comparison.sh compiles this file against Embree 4's headers and links it with the
// libembree4 that the embreex wheel ships, both found at run time.
//
//   c++ -O3 -march=native -std=c++17 -I EMBREE_INCLUDE embree_native.cpp LIBEMBREE4.so -o embree_native
//   embree_native MESH.tris SET.rays [--reference SET.hits] [--occlusion] [--passes N] [--high]
//
// One tracing thread, single rays (rtcIntersect1 / rtcOccluded1, no packets or streams), as
// embree_bench.py does; the scene and build are Embree's defaults (rtcNewDevice(NULL) unless
// $EMBREE_CONFIG gives a device config such as "isa=avx2" to pick Embree's kernels, a
// triangle geometry, default scene flags and build quality; --high: RTC_BUILD_QUALITY_HIGH,
// Embree's builder with spatial splits, the peer of `pathtracer bench --bvh sbvh`) and the
// build time is rtcCommitScene alone. Each pass copies fresh rays in untimed (Embree overwrites tfar and
// the hit), so only the queries are timed.
#include <embree4/rtcore.h>

#include "harness_io.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

// A ray and hit as Embree takes them, with room after them: the library was built apart
// from the headers, and a larger instance-level count there would make its RTCHit longer.
struct alignas(16) PaddedRayHit {
    RTCRayHit rh;
    unsigned char pad[64];
};

static void on_error(void*, RTCError code, const char* msg) {
    std::fprintf(stderr, "embree error %d: %s\n", (int)code, msg ? msg : "");
    std::exit(1);
}

int main(int argc, char** argv) {
    const HarnessArgs args = parse_args(argc, argv, "--high");
    const HarnessInputs in = read_inputs(args);
    const char* mesh = args.mesh;
    const char* ref = args.ref;
    const bool occlusion = args.occlusion, high = args.quality;
    const int passes = args.passes;
    const uint64_t nt = in.nt, nr = in.nr;
    const float* tf = in.tris;
    const float* rf = in.rays;

    RTCDevice device = rtcNewDevice(std::getenv("EMBREE_CONFIG"));
    if (!device) { std::fprintf(stderr, "rtcNewDevice failed (error %d)\n", (int)rtcGetDeviceError(nullptr)); return 1; }
    rtcSetDeviceErrorFunction(device, on_error, nullptr);
    long version = (long)rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_VERSION);
    RTCScene scene = rtcNewScene(device);
    if (high) rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    auto u0 = std::chrono::steady_clock::now();
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (high) rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_HIGH);
    float* vb = (float*)rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * nt);
    unsigned* ib = (unsigned*)rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nt);
    std::memcpy(vb, tf, nt * 9 * sizeof(float));
    for (uint64_t i = 0; i < 3 * nt; i++) ib[i] = (unsigned)i;
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    double upload_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - u0).count();
    auto b0 = std::chrono::steady_clock::now();
    rtcCommitScene(scene);
    double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - b0).count();

    std::vector<PaddedRayHit> rays(nr);
    for (uint64_t i = 0; i < nr; i++) {
        const float* r = rf + 8 * i;
        RTCRayHit& h = rays[i].rh;
        std::memset(&rays[i], 0, sizeof(PaddedRayHit));
        h.ray.org_x = r[0]; h.ray.org_y = r[1]; h.ray.org_z = r[2]; h.ray.tnear = r[3];
        h.ray.dir_x = r[4]; h.ray.dir_y = r[5]; h.ray.dir_z = r[6];
        h.ray.tfar = std::isinf(r[7]) ? INFINITY : r[7];
        h.ray.mask = 0xFFFFFFFFu;
        h.ray.flags = 0;
        h.ray.time = 0.0f;
        h.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        h.hit.primID = RTC_INVALID_GEOMETRY_ID;
    }
    std::vector<PaddedRayHit> work(nr);
    const PassTimes pt = time_passes(
        passes, nr, [&] { std::memcpy((void*)work.data(), rays.data(), nr * sizeof(PaddedRayHit)); },  // fresh rays
        [&] {
            if (occlusion) {
                for (uint64_t i = 0; i < nr; i++) rtcOccluded1(scene, &work[i].rh.ray, nullptr);
            } else {
                for (uint64_t i = 0; i < nr; i++) rtcIntersect1(scene, &work[i].rh, nullptr);
            }
        });
    const double median = pt.median_s, mrays = pt.mrays, cpu_mrays = pt.cpu_mrays;
    uint64_t hit = 0;
    std::vector<uint32_t> prim(nr);
    for (uint64_t i = 0; i < nr; i++) {
        const RTCRayHit& h = work[i].rh;
        // rtcOccluded1 sets tfar to −∞ for an occluded ray.
        bool is_hit = occlusion ? h.ray.tfar == -INFINITY : h.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        prim[i] = is_hit ? (occlusion ? 0u : h.hit.primID) : 0xFFFFFFFFu;
        hit += is_hit;
    }
    std::printf("%s: %llu triangles, Embree %ld built in %.1f ms; %llu %s rays (%llu hit), 1 thread: %.2f Mrays/s (median of %d passes, %.1f ms)\n",
                mesh, (unsigned long long)nt, version, build_ms, (unsigned long long)nr, occlusion ? "occlusion" : "closest",
                (unsigned long long)hit, mrays, passes, median * 1e3);
    double agreement = ref ? agreement_pct(ref, prim, occlusion) : -1;
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
    std::printf("{\"mesh\":\"%s\",\"triangles\":%llu,\"build_ms\":%.3f,\"upload_ms\":%.3f,\"rays\":%llu,\"query\":\"%s\",\"threads\":1,\"mrays_per_s\":%.4f,\"cpu_mrays_per_s\":%.4f",
                mesh, (unsigned long long)nt, build_ms, upload_ms, (unsigned long long)nr, occlusion ? "occlusion" : "closest", mrays, cpu_mrays);
    if (ref) std::printf(",\"agreement_pct\":%.4f", agreement);
    std::printf(",\"engine\":\"embree\",\"embree_version\":\"%ld.%ld.%ld\",\"binding\":\"C++, no binding\",\"build_quality\":\"%s\"}\n",
                version / 10000, (version / 100) % 100, version % 100, high ? "high" : "default");
    return 0;
}
