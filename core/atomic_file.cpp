#include "core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "core/error.h"

namespace softcam {

namespace fs = std::filesystem;

AtomicFile::AtomicFile(const std::string& target) : target_(target) {
    const fs::path t(target);
    if (t.filename().empty()) throw IoError(target + ": not a file name");
    const fs::path dir = t.parent_path().empty() ? fs::path(".") : t.parent_path();
    // The name only needs to be unlikely to exist; O_EXCL makes the creation safe.
    static std::atomic<uint64_t> counter{0};
    const uint64_t seed = static_cast<uint64_t>(::getpid()) * 0x9e3779b97f4a7c15ull ^
                          static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
    static const char kChars[] = "abcdefghijklmnopqrstuvwxyz0123456789";
    int lastErrno = 0;
    for (int attempt = 0; attempt < 100; ++attempt) {
        uint64_t r = seed + 0x632be59bd9b4e019ull * (counter.fetch_add(1) + 1);
        std::string tag;
        for (int i = 0; i < 6; ++i, r /= 36) tag.push_back(kChars[r % 36]);
        // Appended piece by piece: GCC 12's -Wrestrict misfires on `"." + std::string` chains.
        std::string name = ".";
        name += t.stem().string();
        name += ".tmp-";
        name += tag;
        name += t.extension().string();
        const fs::path candidate = dir / name;
        const int fd = ::open(candidate.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd >= 0) {
            ::close(fd);
            temp_ = candidate.string();
            return;
        }
        lastErrno = errno;
        if (lastErrno != EEXIST) break;
    }
    throw IoError(target + ": cannot create a file in '" + dir.string() + "': " + std::strerror(lastErrno));
}

AtomicFile::~AtomicFile() {
    if (!committed_) ::unlink(temp_.c_str());
}

void AtomicFile::Commit() {
    const int fd = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || ::fsync(fd) != 0) {
        const int e = errno;
        if (fd >= 0) ::close(fd);
        throw IoError(target_ + ": cannot flush the written file: " + std::strerror(e));
    }
    ::close(fd);
    if (::rename(temp_.c_str(), target_.c_str()) != 0) {
        throw IoError(target_ + ": cannot replace the file: " + std::strerror(errno));
    }
    committed_ = true;
}

std::string MakePrivateFolder(const std::string& prefix, const std::string& what, const std::string& parent) {
    std::string dir = parent;
    if (dir.empty()) {
        const char* env = std::getenv("TMPDIR");
        dir = env && *env ? env : "/tmp";
    }
    std::string pattern = dir + "/" + prefix + "-XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) {
        throw IoError(dir + ": cannot create a folder for " + what + ": " + std::strerror(errno));
    }
    return pattern;
}

TemporaryPath::~TemporaryPath() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
}

}  // namespace softcam
