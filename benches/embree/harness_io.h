// What the C++ benchmark harnesses (tinybvh_bench.cpp, embree_native.cpp) share: reading the
// files of shared/formats/rays.md (PTTRIS01 triangles, PTRAYS01 rays, PTHITS01 reference
// hits), the tracing thread's CPU time, and the agreement with a reference by the rules of
// rays.md. The project's own code; header-only, included from the same folder.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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
