// The damaged-file corpus (DECISIONS D22): every corrupt, truncated or hostile file in
// ../shared/data/damaged must give a clean error. Each file runs in its own child process,
// `softcam info --decode FILE`, under a timeout and a memory limit; a crash, a hang or a runaway
// allocation fails the test without taking the test process down. One run covers both paths:
// `info --decode` validates and prints the header exactly as `info` does (ProbeImage), then
// decodes the pixels (ReadImage). A separate plain `info` run per file would double the cost
// (each run is dominated by loading the few hundred libraries OpenImageIO pulls in) and
// exercise no other code.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "tests/test_util.h"

#if defined(__SANITIZE_ADDRESS__)
#define SOFTCAM_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SOFTCAM_TEST_ASAN 1
#endif
#endif

namespace softcam {
namespace {

constexpr double kTimeoutSeconds = 20;
constexpr unsigned long long kMemoryLimitMiB = 2048;

struct Job {
    std::string file;
    test::ProcessResult result;
    double seconds = 0;
};

std::vector<std::string> DamagedFiles() {
    std::vector<std::string> files;
    for (const auto& entry : std::filesystem::directory_iterator(test::SharedData("damaged"))) {
        if (entry.is_regular_file()) files.push_back(entry.path().string());
    }
    std::sort(files.begin(), files.end());
    return files;
}

/// The limits the child runs under. RLIMIT_AS cannot be used with AddressSanitizer, which
/// reserves terabytes of shadow memory: there the sanitizer's own allocator enforces the cap
/// (clang 14's ASan has max_allocation_size_mb and hard_rss_limit_mb; malloc_limit_mb does not
/// exist), and its reports exit with 86, so that they can never pass for a clean exit 1.
void ChildLimits(unsigned long long* addressSpace, std::vector<std::string>* env) {
#ifdef SOFTCAM_TEST_ASAN
    *addressSpace = 0;
    const std::string limits = "allocator_may_return_null=1:max_allocation_size_mb=" +
                               std::to_string(kMemoryLimitMiB) +
                               ":hard_rss_limit_mb=" + std::to_string(kMemoryLimitMiB) + ":exitcode=86";
    const char* asan = std::getenv("ASAN_OPTIONS");
    const char* ubsan = std::getenv("UBSAN_OPTIONS");
    env->push_back("ASAN_OPTIONS=" + std::string(asan ? asan : "") + (asan ? ":" : "") + limits);
    env->push_back("UBSAN_OPTIONS=" + std::string(ubsan ? ubsan : "") + (ubsan ? ":" : "") +
                   "halt_on_error=1:print_stacktrace=1:exitcode=86");
#else
    *addressSpace = kMemoryLimitMiB << 20;
    env->clear();
#endif
}

}  // namespace

TEST_CASE("softcam info --decode exits 1 naming the file, without crash, hang or runaway memory, on every damaged file") {
    const std::vector<std::string> files = DamagedFiles();
    REQUIRE(files.size() >= 90);  // the corpus holds 93 files

    unsigned long long addressSpace = 0;
    std::vector<std::string> env;
    ChildLimits(&addressSpace, &env);

    std::vector<Job> jobs;
    for (const std::string& f : files) jobs.push_back({f, {}, 0});
    // Most of a run is the dynamic loader (the executable links a few hundred libraries), so
    // run a few children per core.
    const unsigned workers = std::clamp(std::thread::hardware_concurrency() * 2, 2u, 16u);
    std::atomic<size_t> next{0};
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (unsigned w = 0; w < workers; ++w) {
        pool.emplace_back([&] {
            for (size_t i = next++; i < jobs.size(); i = next++) {
                Job& job = jobs[i];
                const std::vector<std::string> argv{SOFTCAM_EXE, "info", "--decode", job.file};
                const auto t0 = std::chrono::steady_clock::now();
                job.result = test::RunProcess(argv, kTimeoutSeconds, addressSpace, env);
                job.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            }
        });
    }
    for (std::thread& t : pool) t.join();
    const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    int intactHeaders = 0;
    double slowest = 0;
    std::string slowestName;
    for (const Job& job : jobs) {
        const std::string name = std::filesystem::path(job.file).filename().string();
        INFO("softcam info --decode ", name, "\n", job.result.output);
        CHECK(job.result.signal == 0);
        CHECK_FALSE(job.result.timedOut);
        CHECK(job.result.exitCode == 1);
        CHECK(job.result.output.find("softcam: error: ") != std::string::npos);
        CHECK(job.result.output.find(name) != std::string::npos);
        // Files whose header is intact (only the pixel data is damaged) print it first.
        if (job.result.output.find("format:") != std::string::npos) ++intactHeaders;
        if (job.seconds > slowest) slowest = job.seconds, slowestName = name;
    }
    // Nearly every damaged file is refused from its header alone.
    CHECK(intactHeaders <= 3);
    MESSAGE(files.size(), " damaged files in ", total, " s on ", workers, " workers (slowest run ", slowest,
            " s: ", slowestName, "); ", intactHeaders, " with an intact header, refused when decoding");
}

}  // namespace softcam
