// vtvl_replay: the C++ GNC core over a recorded flight-software input stream.
//
//   vtvl_replay STREAM OUT            write one float64 row per step (gnc_crosscheck COLUMNS)
//   vtvl_replay STREAM --bench [N]    time the fast-loop steps, best of N passes (default 5)
//
// The stream is what gnc_mirror.FlightSoftware received in a SIL flight
// (firmware/teensy/tools/gnc_crosscheck.py records it); the cross-check test compares
// this program's rows with the mirror's. Built twice: vtvl_replay (the shipped precision,
// core/gnc_real.h) and vtvl_replay_f32 (every GNC quantity float32).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "replay_stream.h"

namespace {

int run_replay(const std::vector<vtvl::replay::Record>& recs, const char* out_path) {
    std::FILE* out = std::fopen(out_path, "wb");
    if (out == nullptr) {
        std::fprintf(stderr, "vtvl_replay: cannot write %s\n", out_path);
        return 2;
    }
    auto fs = std::make_unique<vtvl::gnc::FlightSoftware>();
    size_t steps = 0, cmd_mismatch = 0;
    double row[vtvl::replay::kColumns];
    for (const auto& r : recs) {
        if (r.kind == vtvl::replay::Kind::step) {
            const vtvl::ActuatorPwm pwm = vtvl::replay::step(*fs, r);
            vtvl::replay::row(*fs, r.now_us, pwm, row);
            std::fwrite(row, sizeof(double), vtvl::replay::kColumns, out);
            ++steps;
        } else if (!vtvl::replay::apply(*fs, r)) {
            ++cmd_mismatch;
        }
    }
    std::fclose(out);
    std::printf("vtvl_replay: %zu steps, %zu command results differ from the mirror's, "
                "precision %s\n",
                steps, cmd_mismatch, sizeof(vtvl::gnc::est_t) == 8 ? "est double/ctl float"
                                                                    : "all float32");
    return cmd_mismatch == 0 ? 0 : 3;
}

int run_bench(const std::vector<vtvl::replay::Record>& recs, int passes) {
    double best_ns = 1e300;
    size_t steps = 0;
    volatile float sink = 0;
    for (int p = 0; p < passes; ++p) {
        auto fs = std::make_unique<vtvl::gnc::FlightSoftware>();
        steps = 0;
        float acc = 0;
        // The whole pass is timed: commands are a few dozen among ~35000 steps, and a
        // clock read per step would cost as much as the step.
        const auto t0 = std::chrono::steady_clock::now();
        for (const auto& r : recs) {
            if (r.kind == vtvl::replay::Kind::step) {
                acc += vtvl::replay::step(*fs, r).tvc_pitch_us;
                ++steps;
            } else {
                vtvl::replay::apply(*fs, r);
            }
        }
        const auto spent = std::chrono::steady_clock::now() - t0;
        sink = sink + acc;
        const double ns =
            static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(spent).count()) /
            static_cast<double>(steps);
        if (ns < best_ns) best_ns = ns;
    }
    std::printf("{\"steps\": %zu, \"passes\": %d, \"ns_per_step\": %.1f}\n", steps, passes,
                best_ns);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: vtvl_replay STREAM OUT | vtvl_replay STREAM --bench [N]\n");
        return 2;
    }
    std::vector<vtvl::replay::Record> recs;
    char err[256];
    if (!vtvl::replay::load(argv[1], recs, err, sizeof(err))) {
        std::fprintf(stderr, "vtvl_replay: %s\n", err);
        return 2;
    }
    if (std::strcmp(argv[2], "--bench") == 0) {
        const int passes = argc > 3 ? std::atoi(argv[3]) : 5;
        return run_bench(recs, passes > 0 ? passes : 1);
    }
    return run_replay(recs, argv[2]);
}
