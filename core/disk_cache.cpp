#include "core/disk_cache.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <list>
#include <mutex>
#include <sstream>
#include <unordered_map>
#include <vector>

#include "core/error.h"

namespace softcam {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSuffix = ".softcam-cache";
constexpr const char* kMagic = "softcam-cache 1 ";

bool IsEntryName(const std::string& name) {
    const size_t n = std::char_traits<char>::length(kSuffix);
    if (name.size() != 16 + n || name.compare(16, n, kSuffix) != 0) return false;
    return std::all_of(name.begin(), name.begin() + 16,
                       [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

// ".NAME.XXXXXX": Put's temporary for the entry NAME.
bool IsTemporaryName(const std::string& name) {
    return name.size() == 1 + 16 + std::char_traits<char>::length(kSuffix) + 7 && name[0] == '.' &&
           IsEntryName(name.substr(1, name.size() - 8)) && name[name.size() - 7] == '.';
}

}  // namespace

struct DiskCache::State {
    struct Entry {
        uint64_t bytes = 0;
        std::list<std::string>::iterator lru;
    };
    fs::path folder;
    std::string folderName;
    uint64_t maxBytes = 0;
    mutable std::mutex mutex;
    std::unordered_map<std::string, Entry> entries;  // by file name
    std::list<std::string> lru;                       // most recent first
    Stats stats;
    bool warnedWrite = false;

    fs::path PathOf(const std::string& name) const { return folder / name; }

    void Forget(const std::string& name) {  // with the lock held
        auto it = entries.find(name);
        if (it == entries.end()) return;
        stats.bytes -= it->second.bytes;
        lru.erase(it->second.lru);
        entries.erase(it);
    }

    void Remove(const std::string& name) {  // with the lock held
        Forget(name);
        std::error_code ec;
        fs::remove(PathOf(name), ec);
    }

    void Index(const std::string& name, uint64_t bytes) {  // with the lock held, most recent
        Forget(name);
        lru.push_front(name);
        entries[name] = Entry{bytes, lru.begin()};
        stats.bytes += bytes;
    }

    void EvictTo(uint64_t limit) {  // with the lock held
        while (stats.bytes > limit && !lru.empty()) {
            const std::string name = lru.back();
            Remove(name);
            ++stats.evictions;
        }
    }
};

std::string DiskCache::HashHex(const std::string& text) {
    uint64_t h = 0xcbf29ce484222325ULL;
    for (unsigned char c : text) {
        h ^= c;
        h *= 0x100000001b3ULL;
    }
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return hex;
}

DiskCache::DiskCache(std::string folder, uint64_t maxBytes) : state_(std::make_unique<State>()) {
    if (maxBytes == 0) throw UsageError(folder + ": the disk cache's size limit must be at least 1 MiB");
    State& s = *state_;
    s.folder = folder;
    s.folderName = folder;
    s.maxBytes = maxBytes;
    s.stats.maxBytes = maxBytes;
    std::error_code ec;
    if (!fs::exists(s.folder, ec)) {
        if (::mkdir(folder.c_str(), 0700) != 0 && errno != EEXIST) {
            throw IoError(folder + ": cannot create the disk cache folder (" + std::strerror(errno) + ")");
        }
    }
    if (!fs::is_directory(s.folder, ec)) throw IoError(folder + ": the disk cache is not a folder");
    if (::access(folder.c_str(), R_OK | W_OK | X_OK) != 0) {
        throw IoError(folder + ": the disk cache folder is not writable (" + std::strerror(errno) + ")");
    }
    // Index the existing entries, oldest first, so that the most recent end up at the front.
    struct Found {
        std::string name;
        uint64_t bytes;
        fs::file_time_type time;
    };
    std::vector<Found> found;
    const auto now = fs::file_time_type::clock::now();
    for (fs::directory_iterator it(s.folder, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        std::error_code e;
        if (!it->is_regular_file(e)) continue;
        if (IsTemporaryName(name)) {
            // A write that a crash interrupted an hour or more ago (a live one is renamed at once).
            const auto time = it->last_write_time(e);
            if (!e && now - time > std::chrono::hours(1)) fs::remove(it->path(), e);
            continue;
        }
        if (!IsEntryName(name)) continue;
        const uint64_t bytes = it->file_size(e);
        if (e) continue;
        const auto time = it->last_write_time(e);
        if (e) continue;
        found.push_back({name, bytes, time});
    }
    std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) { return a.time < b.time; });
    std::lock_guard<std::mutex> lock(s.mutex);
    for (const Found& f : found) s.Index(f.name, f.bytes);
    s.EvictTo(s.maxBytes);
}

DiskCache::~DiskCache() = default;

const std::string& DiskCache::Folder() const { return state_->folderName; }

bool DiskCache::Contains(const std::string& key) const {
    std::lock_guard<std::mutex> lock(state_->mutex);
    return state_->entries.count(HashHex(key) + kSuffix) != 0;
}

std::optional<std::string> DiskCache::Get(const std::string& key) {
    State& s = *state_;
    const std::string name = HashHex(key) + kSuffix;
    {
        std::lock_guard<std::mutex> lock(s.mutex);
        if (!s.entries.count(name)) {
            ++s.stats.misses;
            return std::nullopt;
        }
    }
    // Read outside the lock: "softcam-cache 1 <body length>\n<key>\n<body>".
    std::optional<std::string> body;
    const fs::path path = s.PathOf(name);
    std::ifstream in(path, std::ios::binary);
    std::string header, storedKey;
    if (in && std::getline(in, header) && header.rfind(kMagic, 0) == 0 && std::getline(in, storedKey) &&
        storedKey == key) {
        uint64_t length = 0;
        std::istringstream parse(header.substr(std::char_traits<char>::length(kMagic)));
        // The open file's own size: a rename over the path meanwhile does not change it.
        const std::streamoff offset = in.tellg();
        in.seekg(0, std::ios::end);
        const std::streamoff fileSize = in.tellg();
        in.seekg(offset);
        if ((parse >> length) && offset >= 0 && fileSize >= offset && uint64_t(fileSize - offset) == length) {
            std::string data(length, '\0');
            if (in.read(data.data(), std::streamsize(length))) body = std::move(data);
        }
    }
    std::lock_guard<std::mutex> lock(s.mutex);
    if (!body) {
        ++s.stats.misses;
        ++s.stats.rejected;
        s.Remove(name);
        return std::nullopt;
    }
    ++s.stats.hits;
    if (auto it = s.entries.find(name); it != s.entries.end()) s.lru.splice(s.lru.begin(), s.lru, it->second.lru);
    std::error_code ec;
    fs::last_write_time(path, fs::file_time_type::clock::now(), ec);
    return body;
}

void DiskCache::Put(const std::string& key, const std::string& body) {
    State& s = *state_;
    if (body.size() > s.maxBytes / 4) return;
    const std::string name = HashHex(key) + kSuffix;
    const std::string header = kMagic + std::to_string(body.size()) + "\n" + key + "\n";
    // A hidden temporary in the same folder, renamed into place when whole.
    std::string temp = (s.folder / ("." + name + ".XXXXXX")).string();
    const int fd = ::mkstemp(temp.data());
    bool ok = fd >= 0;
    if (ok) {
        const auto writeAll = [&](const std::string& data) {
            size_t done = 0;
            while (done < data.size()) {
                const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
                if (n < 0 && errno == EINTR) continue;
                if (n <= 0) return false;
                done += size_t(n);
            }
            return true;
        };
        ok = writeAll(header) && writeAll(body);
        ok = ::close(fd) == 0 && ok;
        ok = ok && ::rename(temp.c_str(), s.PathOf(name).c_str()) == 0;
        if (!ok) ::unlink(temp.c_str());
    }
    std::lock_guard<std::mutex> lock(s.mutex);
    if (!ok) {
        if (!s.warnedWrite) {
            std::fprintf(stderr, "softcam: warning: %s: cannot write to the disk cache (%s); going on without it\n",
                         s.folderName.c_str(), std::strerror(errno));
            s.warnedWrite = true;
        }
        return;
    }
    ++s.stats.writes;
    s.Index(name, header.size() + body.size());
    s.EvictTo(s.maxBytes);
}

void DiskCache::Erase(const std::string& key) {
    std::lock_guard<std::mutex> lock(state_->mutex);
    state_->Remove(HashHex(key) + kSuffix);
}

DiskCache::Stats DiskCache::GetStats() const {
    std::lock_guard<std::mutex> lock(state_->mutex);
    Stats stats = state_->stats;
    stats.entries = state_->entries.size();
    return stats;
}

}  // namespace softcam
