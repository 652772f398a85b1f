// The on-disk tile cache (issue 8, core/disk_cache.h): entries survive a reopen, the size limit
// holds with least-recently-used eviction (recency kept across sessions), damaged or foreign
// entries are misses and are removed, and nothing but its own entries is ever touched.
#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/disk_cache.h"
#include "core/error.h"
#include "tests/test_util.h"

namespace {

namespace fs = std::filesystem;
using softcam::DiskCache;

std::string Body(int i, size_t bytes) {
    std::string b(bytes, '\0');
    for (size_t k = 0; k < bytes; ++k) b[k] = char((k * 31 + size_t(i) * 7) & 0xff);
    return b;
}

fs::path EntryPath(const std::string& folder, const std::string& key) {
    return fs::path(folder) / (DiskCache::HashHex(key) + ".softcam-cache");
}

}  // namespace

TEST_CASE("disk cache: a stored body comes back, also after reopening the folder") {
    const std::string dir = softcam::test::FreshDir("disk-cache-roundtrip") + "/cache";
    {
        DiskCache cache(dir, uint64_t{1} << 20);
        CHECK_FALSE(cache.Get("http://a/1.jpeg").has_value());
        cache.Put("http://a/1.jpeg", Body(1, 5000));
        cache.Put("http://a/empty", "");
        CHECK(cache.Contains("http://a/1.jpeg"));
        CHECK(cache.Get("http://a/1.jpeg") == Body(1, 5000));
        CHECK(cache.Get("http://a/empty") == std::string());
        CHECK(cache.GetStats().entries == 2);
        CHECK((fs::status(dir).permissions() & fs::perms::all) == fs::perms::owner_all);  // 0700
    }
    DiskCache again(dir, uint64_t{1} << 20);
    CHECK(again.Contains("http://a/1.jpeg"));
    CHECK(again.Get("http://a/1.jpeg") == Body(1, 5000));
    CHECK_FALSE(again.Get("http://a/2.jpeg").has_value());
    const DiskCache::Stats s = again.GetStats();
    CHECK(s.hits == 1);
    CHECK(s.misses == 1);
}

TEST_CASE("disk cache: the size limit holds, the least recently used go first, and recency survives a reopen") {
    const std::string dir = softcam::test::FreshDir("disk-cache-limit") + "/cache";
    const uint64_t limit = 40000;
    {
        DiskCache cache(dir, limit);
        for (int i = 0; i < 4; ++i) cache.Put("k" + std::to_string(i), Body(i, 9000));
        CHECK(cache.GetStats().evictions == 0);
        CHECK(cache.Get("k0").has_value());  // k0 is now the most recent: k1 goes first
        cache.Put("k4", Body(4, 9000));
        CHECK(cache.GetStats().bytes <= limit);
        CHECK(cache.GetStats().evictions == 1);
        CHECK(cache.Contains("k0"));
        CHECK_FALSE(cache.Contains("k1"));
        CHECK_FALSE(fs::exists(EntryPath(dir, "k1")));
        // A body over a quarter of the limit is not stored.
        cache.Put("big", Body(9, 20000));
        CHECK_FALSE(cache.Contains("big"));
    }
    // The files' times order the entries of the next session: make k2 the oldest, k0 the newest.
    const auto now = fs::file_time_type::clock::now();
    int age = 10;
    for (const char* key : {"k2", "k3", "k4", "k0"}) fs::last_write_time(EntryPath(dir, key), now - std::chrono::hours(age--));
    DiskCache smaller(dir, 20000);  // room for two: the two most recent stay
    CHECK(smaller.GetStats().bytes <= 20000);
    CHECK(smaller.Contains("k0"));
    CHECK(smaller.Contains("k4"));
    CHECK_FALSE(smaller.Contains("k2"));
    CHECK_FALSE(smaller.Contains("k3"));
}

TEST_CASE("disk cache: a truncated, foreign or colliding entry is a miss and is removed, other files stay") {
    const std::string dir = softcam::test::FreshDir("disk-cache-damage") + "/cache";
    DiskCache cache(dir, uint64_t{1} << 20);
    cache.Put("a", Body(1, 3000));
    cache.Put("b", Body(2, 3000));
    cache.Put("c", Body(3, 3000));
    {
        std::ofstream notes(dir + "/notes.txt");
        notes << "not the cache's";
    }
    fs::resize_file(EntryPath(dir, "a"), 2000);  // a crash mid-write of another tool
    CHECK_FALSE(cache.Get("a").has_value());
    CHECK_FALSE(fs::exists(EntryPath(dir, "a")));
    // b's file under c's name: the key inside does not match (as a hash collision would).
    fs::copy_file(EntryPath(dir, "b"), EntryPath(dir, "c"), fs::copy_options::overwrite_existing);
    CHECK_FALSE(cache.Get("c").has_value());
    CHECK(cache.Get("b") == Body(2, 3000));
    CHECK(cache.GetStats().rejected == 2);
    cache.Erase("b");
    CHECK_FALSE(cache.Contains("b"));
    cache.Put("d", Body(4, 3000));
    // Temporaries of interrupted writes: an old one is removed on opening, a fresh one (another
    // process writing now) is left alone.
    const std::string stale = dir + "/." + DiskCache::HashHex("s") + ".softcam-cache.Ab12Cd";
    const std::string fresh = dir + "/." + DiskCache::HashHex("f") + ".softcam-cache.Ef34Gh";
    for (const std::string& t : {stale, fresh}) std::ofstream(t) << "partial";
    fs::last_write_time(stale, fs::file_time_type::clock::now() - std::chrono::hours(2));
    // Reopening with a tiny limit evicts every entry, never the foreign file.
    DiskCache tiny(dir, 10);
    CHECK(tiny.GetStats().entries == 0);
    CHECK(fs::exists(dir + "/notes.txt"));
    CHECK_FALSE(fs::exists(stale));
    CHECK(fs::exists(fresh));
}

TEST_CASE("disk cache: a folder that is a file, or a zero limit, is refused with the cause") {
    const std::string dir = softcam::test::FreshDir("disk-cache-refused");
    {
        std::ofstream f(dir + "/file");
        f << "x";
    }
    CHECK_THROWS_WITH_AS(DiskCache(dir + "/file", 1 << 20), doctest::Contains("not a folder"), softcam::IoError);
    CHECK_THROWS_WITH_AS(DiskCache(dir + "/missing/deeper", 1 << 20), doctest::Contains("cannot create"), softcam::IoError);
    CHECK_THROWS_AS(DiskCache(dir + "/c", 0), softcam::UsageError);
}
