// An on-disk cache of fetched tiles with its own size limit (issue 8, `--http-cache DIR`), so that
// a pyramid viewed again over HTTP comes from the local disk.
//
//  - One file per entry, "<16 hex digits>.softcam-cache", named by a 64-bit FNV-1a hash of the
//    key; the file starts with a header line holding the format version and the body's length,
//    then the key itself, then the body. A read checks all three, so a hash collision, a
//    truncated file (a crash mid-write) or a foreign file is a miss, never wrong data; a bad
//    entry is removed.
//  - Writes go to a hidden temporary in the folder, renamed into place: another process sharing
//    the folder sees a whole entry or none. No fsync: losing an entry costs one refetch.
//  - Least recently used entries are evicted to stay within maxBytes (counting whole files).
//    Recency survives restarts: a hit touches the file's modification time, and opening the
//    folder orders the existing entries by it. Only files named like entries are ever counted,
//    read or removed; anything else in the folder is left alone.
//  - Entries are immutable: the key should say which version of the data it is (the HTTP tile
//    source puts a hash of the manifest and sidecar in it, so a rebuilt pyramid gets new keys).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace softcam {

class DiskCache {
public:
    struct Stats {
        uint64_t hits = 0;
        uint64_t misses = 0;
        uint64_t writes = 0;
        uint64_t evictions = 0;
        uint64_t rejected = 0;  ///< entries found damaged or foreign, and removed
        uint64_t bytes = 0;     ///< on disk now
        uint64_t maxBytes = 0;
        size_t entries = 0;
    };

    /// Opens (creating it, mode 0700, if absent) the cache folder and indexes its entries,
    /// evicting down to maxBytes. Throws IoError naming the folder when it cannot be created or
    /// is not a folder; UsageError when maxBytes is 0.
    DiskCache(std::string folder, uint64_t maxBytes);
    ~DiskCache();
    DiskCache(const DiskCache&) = delete;
    DiskCache& operator=(const DiskCache&) = delete;

    /// The body stored under `key`, refreshing its recency; nullopt when absent or damaged.
    std::optional<std::string> Get(const std::string& key);
    /// Whether an entry for `key` is indexed (no disk access; Get may still miss).
    bool Contains(const std::string& key) const;
    /// Stores `body` under `key` (replacing an entry of that key), then evicts to the limit. A
    /// body larger than a quarter of the limit is not stored. A failed write (disk full) is
    /// reported once on stderr and otherwise ignored: the cache is an optimisation.
    void Put(const std::string& key, const std::string& body);

    /// Removes the entry for `key`, if any (a body that turned out not to decode).
    void Erase(const std::string& key);

    const std::string& Folder() const;
    Stats GetStats() const;

    /// The 64-bit FNV-1a hash of `text` as 16 lower-case hex digits.
    static std::string HashHex(const std::string& text);

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace softcam
