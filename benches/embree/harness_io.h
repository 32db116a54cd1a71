// What the C++ benchmark harnesses (tinybvh_bench.cpp, embree_native.cpp) share: their
// command line, reading the files of shared/formats/rays.md (PTTRIS01 triangles, PTRAYS01
// rays, PTHITS01 reference hits), the timed passes with the tracing thread's CPU time, and
// the agreement with a reference by the rules of rays.md. The project's own code; header-only, included from the same folder.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <time.h>
#include <vector>

// This thread's CPU time in seconds (steadier than wall time on a shared machine).
static double thread_cpu_s() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

// The whole file at `path`, checked to start with `magic` and to hold a 16-byte header then
// `n` records of `rec` bytes (`n` read from the header). Exits with a message otherwise.
static std::vector<char> read_file(const char* path, const char* magic, size_t rec, uint64_t& n) {
    FILE* f = std::fopen(path, "rb");
    if (!f) { std::fprintf(stderr, "%s: cannot open\n", path); std::exit(1); }
    std::fseek(f, 0, SEEK_END);
    long len = std::ftell(f);
    std::fseek(f, 0, SEEK_SET);
    std::vector<char> data(len > 0 ? (size_t)len : 0);
    if (len > 0 && std::fread(data.data(), 1, data.size(), f) != data.size()) { std::fprintf(stderr, "%s: read error\n", path); std::exit(1); }
    std::fclose(f);
    if (data.size() < 16 || std::memcmp(data.data(), magic, 8) != 0) { std::fprintf(stderr, "%s: bad magic, expected %s\n", path, magic); std::exit(1); }
    std::memcpy(&n, data.data() + 8, 8);
    if (data.size() != 16 + n * rec) { std::fprintf(stderr, "%s: length %zu, expected %llu\n", path, data.size(), (unsigned long long)(16 + n * rec)); std::exit(1); }
    return data;
}

// Percentage of rays whose answer matches the PTHITS01 file `ref`: the primitive for
// closest-hit sets, hit or not for occlusion sets (`prim[i]` is 0xFFFFFFFF for a miss).
// Prints it and returns it; exits when the file does not fit the set.
static double agreement_pct(const char* ref, const std::vector<uint32_t>& prim, bool occlusion) {
    uint64_t nh = 0;
    std::vector<char> hd = read_file(ref, "PTHITS01", 8, nh);
    if (nh != prim.size()) { std::fprintf(stderr, "%s: %llu records for %zu rays\n", ref, (unsigned long long)nh, prim.size()); std::exit(1); }
    uint64_t ok = 0;
    for (uint64_t i = 0; i < nh; i++) {
        uint32_t want;
        std::memcpy(&want, hd.data() + 16 + 8 * i + 4, 4);
        ok += occlusion ? ((want != 0xFFFFFFFFu) == (prim[i] != 0xFFFFFFFFu)) : (want == prim[i]);
    }
    double pct = 100.0 * ok / std::max<uint64_t>(nh, 1);
    std::printf("agreement with %s: %s %.3f %%\n", ref, occlusion ? "occlusion" : "primitive", pct);
    return pct;
}

// The command line both harnesses take:
//   NAME MESH.tris SET.rays [--reference HITS] [--occlusion] [--passes N] [QUALITY_FLAG]
// with QUALITY_FLAG the harness's switch to its builder with spatial splits. Exits with the
// usage on anything else.
struct HarnessArgs {
    const char* mesh = nullptr;
    const char* rays = nullptr;
    const char* ref = nullptr;
    bool occlusion = false;
    bool quality = false;
    int passes = 3;
};

static HarnessArgs parse_args(int argc, char** argv, const char* quality_flag) {
    HarnessArgs a;
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s MESH.tris SET.rays [--reference HITS] [--occlusion] [--passes N] [%s]\n", argv[0], quality_flag);
        std::exit(2);
    }
    a.mesh = argv[1];
    a.rays = argv[2];
    for (int i = 3; i < argc; i++) {
        std::string s = argv[i];
        if (s == "--reference" && i + 1 < argc) a.ref = argv[++i];
        else if (s == "--occlusion") a.occlusion = true;
        else if (s == quality_flag) a.quality = true;
        else if (s == "--passes" && i + 1 < argc) a.passes = std::max(1, std::atoi(argv[++i]));
        else { std::fprintf(stderr, "unknown argument %s\n", s.c_str()); std::exit(2); }
    }
    return a;
}

// The triangles (`nt`, 9 floats each at `tris`) and rays (`nr`, 8 floats each at `rays`) of
// the files named by `a`; the vectors hold the files' bytes.
struct HarnessInputs {
    std::vector<char> tris_file, rays_file;
    uint64_t nt = 0, nr = 0;
    const float* tris = nullptr;
    const float* rays = nullptr;
};

static HarnessInputs read_inputs(const HarnessArgs& a) {
    HarnessInputs in;
    in.tris_file = read_file(a.mesh, "PTTRIS01", 36, in.nt);
    in.rays_file = read_file(a.rays, "PTRAYS01", 32, in.nr);
    in.tris = reinterpret_cast<const float*>(in.tris_file.data() + 16);
    in.rays = reinterpret_cast<const float*>(in.rays_file.data() + 16);
    return in;
}

// The medians of `passes` timed passes over `nr` rays: wall seconds, and rays per second of
// wall and of this thread's CPU time (Mrays/s). `fresh()` runs untimed before each pass (the
// engines overwrite the rays' tfar and hits), `trace()` is the pass.
struct PassTimes {
    double median_s, mrays, cpu_mrays;
};

template <class Fresh, class Trace>
static PassTimes time_passes(int passes, uint64_t nr, Fresh fresh, Trace trace) {
    std::vector<double> times, cpu_times;
    for (int p = 0; p < passes; p++) {
        fresh();
        double c0 = thread_cpu_s();
        auto t0 = std::chrono::steady_clock::now();
        trace();
        times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        cpu_times.push_back(thread_cpu_s() - c0);
    }
    std::sort(times.begin(), times.end());
    std::sort(cpu_times.begin(), cpu_times.end());
    double median = times[times.size() / 2];
    return {median, nr / median / 1e6, nr / cpu_times[cpu_times.size() / 2] / 1e6};
}
