#include "tests/test_util.h"

#include <fcntl.h>
#include <spawn.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <hwy/targets.h>
#include <mutex>

#include "core/math.h"

namespace softcam::test {

std::string FreshDir(const std::string& name) {
    const std::filesystem::path dir = std::filesystem::path(TempDir()) / name;
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir.string();
}

std::vector<std::string> FilesIn(const std::string& dir) {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::string FileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

ImageRGBA Panorama(int w, int h) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            const double theta = (x + 0.5) / w * 2 * dmath::kPi, phi = (y + 0.5) / h * dmath::kPi;
            p[0] = float(0.5 + 0.4 * std::sin(3 * theta) * std::sin(phi));
            p[1] = float(0.5 + 0.4 * std::cos(5 * theta + 2 * phi));
            p[2] = float((x * 37 + y * 101) % 17) / 17.0f;
            p[3] = 1.0f;
        }
    return image;
}

std::string SharedData(const std::string& relative) {
    return std::string(SOFTCAM_SHARED_DATA_DIR) + "/" + relative;
}

namespace {
struct TempDirHolder {
    std::filesystem::path path;
    TempDirHolder() {
        std::string pattern =
            (std::filesystem::temp_directory_path() / "softcam-test-XXXXXX").string();
        if (mkdtemp(pattern.data()) == nullptr) std::abort();
        path = pattern;
    }
    ~TempDirHolder() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
};
}  // namespace

std::string TempDir() {
    static TempDirHolder holder;
    return holder.path.string();
}

std::string Join(const std::vector<std::string>& names) {
    std::string list;
    for (const std::string& t : names) list += (list.empty() ? "" : " ") + t;
    return list;
}

std::vector<std::string> ForEachSimdTarget(const std::function<void(const std::string&)>& f) {
    std::vector<std::string> ran;
    for (int64_t target : hwy::SupportedAndGeneratedTargets()) {
        hwy::SetSupportedTargetsForTest(target);
        const std::string name = hwy::TargetName(target);
        f(name);
        ran.push_back(name);
    }
    hwy::SetSupportedTargetsForTest(0);
    return ran;
}

ProcessResult RunProcess(const std::vector<std::string>& argv, double timeoutSeconds,
                         unsigned long long addressSpaceLimit,
                         const std::vector<std::string>& environment) {
    ProcessResult result;
    if (argv.empty()) return result;
    // Everything the child needs is built before fork: after fork, a multi-threaded parent's
    // child may only make async-signal-safe calls.
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    std::vector<std::string> envStrings;
    for (char** e = environ; *e != nullptr; ++e) {
        const std::string entry(*e);
        const std::string name = entry.substr(0, entry.find('='));
        bool replaced = false;
        for (const std::string& extra : environment) {
            replaced = replaced || extra.substr(0, extra.find('=')) == name;
        }
        if (!replaced) envStrings.push_back(entry);
    }
    envStrings.insert(envStrings.end(), environment.begin(), environment.end());
    std::vector<char*> envp;
    for (const std::string& e : envStrings) envp.push_back(const_cast<char*>(e.c_str()));
    envp.push_back(nullptr);

    int pipeFds[2];
    if (pipe2(pipeFds, O_CLOEXEC) != 0) return result;
    const pid_t pid = fork();
    if (pid < 0) {
        close(pipeFds[0]);
        close(pipeFds[1]);
        return result;
    }
    if (pid == 0) {
        dup2(pipeFds[1], 1);
        dup2(pipeFds[1], 2);
        if (addressSpaceLimit != 0) {
            rlimit limit{addressSpaceLimit, addressSpaceLimit};
            setrlimit(RLIMIT_AS, &limit);
        }
        execve(args[0], args.data(), envp.data());
        _exit(127);
    }
    close(pipeFds[1]);
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::milliseconds(static_cast<long long>(timeoutSeconds * 1000));
    char buffer[4096];
    bool open = true;
    while (open) {
        const auto now = std::chrono::steady_clock::now();
        if (now >= deadline) {
            result.timedOut = true;
            kill(pid, SIGKILL);
            break;
        }
        pollfd p{pipeFds[0], POLLIN, 0};
        const int wait = static_cast<int>(
            std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now).count());
        if (poll(&p, 1, wait > 100 ? 100 : wait) > 0) {
            const ssize_t n = read(pipeFds[0], buffer, sizeof buffer);
            if (n <= 0) {
                open = false;
            } else if (result.output.size() < (1u << 20)) {
                result.output.append(buffer, static_cast<size_t>(n));
            }
        }
    }
    close(pipeFds[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (WIFEXITED(status)) result.exitCode = WEXITSTATUS(status);
    if (WIFSIGNALED(status)) result.signal = WTERMSIG(status);
    return result;
}

ProcessResult RunSoftcam(const std::vector<std::string>& args, double timeoutSeconds) {
    std::vector<std::string> argv{SOFTCAM_EXE};
    argv.insert(argv.end(), args.begin(), args.end());
    return RunProcess(argv, timeoutSeconds);
}

CoordinateProbe MakeCoordinateProbe() {
    CoordinateProbe probe;
    constexpr double X0 = CoordinateProbe::X0, Y0 = CoordinateProbe::Y0;
    constexpr int64_t kSize = CoordinateProbe::kSize;
    probe.source = MakeProceduralPyramid(kSize, kSize, 256, [](int l, int64_t x, int64_t y, float* p) {
        const double s = std::ldexp(1.0, l);
        p[0] = float((double(x) + 0.5) * s - X0);
        p[1] = float((double(y) + 0.5) * s - Y0);
        p[2] = float(l);
        p[3] = 1;
    });
    probe.mapping = InputMapping::Planar(int(kSize), int(kSize), 90 * kDegrees, NAN, NAN);
    const InputMapping& m = probe.mapping;
    const double dx = (X0 + 0.3 - m.cx) / m.focal, dy = (m.cy - (Y0 + 0.7)) / m.focal;
    probe.spec.lens = LensChoice::Perspective;
    probe.spec.yaw = std::atan2(dx, 1.0) / kDegrees;
    probe.spec.pitch = std::atan2(dy, std::hypot(dx, 1.0)) / kDegrees;
    return probe;
}

int SpawnBackground(const std::vector<std::string>& args) {
    std::vector<std::string> copy = args;
    std::vector<char*> argv;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, copy[0].c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    return rc == 0 ? int(pid) : 0;
}

}  // namespace softcam::test
