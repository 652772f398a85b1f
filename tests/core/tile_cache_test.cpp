#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>
#include <vector>

#include "core/error.h"
#include "core/tile_cache.h"

using namespace softcam;

namespace {
// A procedural source that counts decodes and can be told to fail one tile.
class CountingSource final : public TileSource {
public:
    CountingSource(int size, int tile) : inner_(MakeProceduralPyramid(size, size / 2, tile, [](int l, int64_t x, int64_t y, float* p) {
        p[0] = float(l), p[1] = float(x % 251), p[2] = float(y % 241), p[3] = 1;
    })) {}
    const PyramidInfo& Info() const override { return inner_->Info(); }
    ImageRGBA ReadTile(const TileKey& key) const override {
        ++decodes;
        if (key == failing) throw FormatError("test source: " + key.ToString() + " is corrupt");
        if (key == unavailable && transientLeft > 0) {
            --transientLeft;
            throw TransientIoError("test source: " + key.ToString() + ": the server is down");
        }
        return inner_->ReadTile(key);
    }
    mutable std::atomic<int> decodes{0};
    TileKey failing{-1, -1, -1};
    TileKey unavailable{-1, -1, -1};
    mutable std::atomic<int> transientLeft{0};

private:
    std::unique_ptr<TileSource> inner_;
};

std::vector<TileKey> AllTiles(const PyramidInfo& info, int level) {
    std::vector<TileKey> keys;
    for (int y = 0; y < info.TilesY(level); ++y)
        for (int x = 0; x < info.TilesX(level); ++x) keys.push_back({level, x, y});
    return keys;
}
}  // namespace

TEST_CASE("PyramidInfo follows the floor chain and clips edge tiles") {
    const auto source = MakeProceduralPyramid(1000, 500, 256, [](int, int64_t, int64_t, float* p) { p[3] = 1; });
    const PyramidInfo& info = source->Info();
    CHECK(info.LevelCount() == 10);
    CHECK(info.Width(3) == 125);
    CHECK(info.Height(9) == 1);
    CHECK(info.TilesX(0) == 4);
    CHECK(info.TileWidthAt({0, 3, 0}) == 1000 - 768);
    CHECK(info.TileHeightAt({0, 0, 1}) == 500 - 256);
    CHECK(info.Contains({2, 0, 0}));
    CHECK_FALSE(info.Contains({0, 4, 0}));
    CHECK_FALSE(info.Contains({10, 0, 0}));
    const ImageRGBA tile = source->ReadTile({0, 3, 1});
    CHECK(tile.Width() == 232);
    CHECK(tile.Height() == 244);
}

TEST_CASE("A procedural pyramid of a terapixel answers tiles anywhere without allocating the image") {
    const int64_t size = int64_t{1} << 20;
    const auto source = MakeProceduralPyramid(size, size, 256, [](int l, int64_t x, int64_t y, float* p) {
        p[0] = float(x & 1023), p[1] = float(y & 1023), p[2] = float(l), p[3] = 1;
    });
    CHECK(source->Info().LevelCount() == 21);
    const ImageRGBA corner = source->ReadTile({0, 4095, 4095});
    CHECK(corner.Pixel(255, 255)[0] == float((size - 1) & 1023));
}

TEST_CASE("TileCache stays within its byte budget, evicting least recently used tiles") {
    auto source = std::make_shared<CountingSource>(4096, 64);
    const uint64_t tileBytes = 64 * 64 * 16;
    TileCache cache(source, {20 * tileBytes, 2});
    const auto keys = AllTiles(source->Info(), 0);  // 64 x 32 tiles
    const TileKey keep = keys[0];
    cache.LoadNow({keep});
    for (size_t i = 1; i < 200; ++i) {
        cache.LoadNow({keys[i]});
        CHECK(cache.Find(keep) != nullptr);  // used all the time: never the least recent
    }
    const TileCacheStats stats = cache.Stats();
    CHECK(stats.bytesResident <= stats.bytesBudget);
    CHECK(stats.evictions > 100);
    CHECK(stats.loads == 200);
    CHECK(cache.Find(keys[1]) == nullptr);  // long evicted
    CHECK(cache.Find(keys[199]) != nullptr);
}

TEST_CASE("TileCache never frees a tile a frame still holds, and pins the coarsest levels") {
    auto source = std::make_shared<CountingSource>(4096, 64);
    const uint64_t tileBytes = 64 * 64 * 16;
    TileCache cache(source, {16 * tileBytes, 2});
    const PyramidInfo& info = source->Info();
    const TileKey top{info.LevelCount() - 1, 0, 0};
    cache.LoadNow({top});
    const auto held = cache.LoadNow({TileKey{0, 5, 5}});
    const auto keys = AllTiles(info, 0);
    for (size_t i = 0; i < 100; ++i) cache.LoadNow({keys[i]});
    CHECK(cache.Find(TileKey{0, 5, 5}) == held[0]);
    CHECK(cache.Find(top) != nullptr);
    CHECK(cache.Stats().bytesPinned > 0);
}

TEST_CASE("TileCache marks a failing tile failed, logs it once and never retries it") {
    auto source = std::make_shared<CountingSource>(1024, 128);
    source->failing = TileKey{0, 1, 1};
    TileCache cache(source, {uint64_t{64} << 20, 2});
    const auto tiles = cache.LoadNow({TileKey{0, 0, 0}, TileKey{0, 1, 1}, TileKey{0, 2, 1}});
    CHECK(tiles[0] != nullptr);
    CHECK(tiles[1] == nullptr);
    CHECK(tiles[2] != nullptr);
    CHECK(cache.HasFailed(TileKey{0, 1, 1}));
    const int before = source->decodes;
    cache.LoadNow({TileKey{0, 1, 1}});
    cache.Request({TileKey{0, 1, 1}});
    cache.WaitIdle();
    CHECK(source->decodes == before);
    CHECK(cache.Stats().failures == 1);
}

TEST_CASE("TileCache retries a transiently failed tile after a growing wait, and then loads it") {
    auto source = std::make_shared<CountingSource>(1024, 128);
    source->unavailable = TileKey{0, 2, 2};
    source->transientLeft = 2;
    TileCache cache(source, {uint64_t{64} << 20, 2});
    const TileKey key = source->unavailable;
    CHECK(cache.LoadNow({key})[0] == nullptr);  // attempt 1 fails: wait 1 s
    CHECK(cache.HasFailed(key));
    const int afterFirst = source->decodes;
    cache.Request({key});  // within the wait: not asked for again
    cache.WaitIdle();
    CHECK(source->decodes == afterFirst);
    CHECK(cache.LoadNow({key})[0] == nullptr);
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    CHECK_FALSE(cache.HasFailed(key));
    cache.Request({key});  // attempt 2 fails: wait 2 s
    cache.WaitIdle();
    CHECK(source->decodes == afterFirst + 1);
    CHECK(cache.HasFailed(key));
    std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    cache.Request({key});  // still waiting
    cache.WaitIdle();
    CHECK(source->decodes == afterFirst + 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    cache.Request({key});  // attempt 3 loads
    cache.WaitIdle();
    CHECK(cache.Find(key) != nullptr);
    CHECK_FALSE(cache.HasFailed(key));
    const TileCacheStats stats = cache.Stats();
    CHECK(stats.transientFailures == 2);
    CHECK(stats.failures == 0);
}

TEST_CASE("TileCache loads requested tiles asynchronously in priority order and never blocks Find") {
    auto source = std::make_shared<CountingSource>(2048, 64);
    TileCache cache(source, {uint64_t{256} << 20, 2});
    const auto keys = AllTiles(source->Info(), 1);
    CHECK(cache.Find(keys[0]) == nullptr);  // not loaded: a miss, immediately
    cache.Request(keys);
    cache.WaitIdle();
    for (const TileKey& k : keys) CHECK(cache.Find(k) != nullptr);
    const TileCacheStats stats = cache.Stats();
    CHECK(stats.loads == keys.size());
    CHECK(stats.queued == 0);
    CHECK(stats.inFlight == 0);
    CHECK(stats.misses >= 1);
}

TEST_CASE("TileCache decodes each tile once when several threads load the same tiles") {
    auto source = std::make_shared<CountingSource>(2048, 64);
    TileCache cache(source, {uint64_t{256} << 20, 2});
    const auto keys = AllTiles(source->Info(), 2);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) threads.emplace_back([&] { cache.LoadNow(keys); });
    cache.Request(keys);
    for (auto& t : threads) t.join();
    cache.WaitIdle();
    CHECK(source->decodes == int(keys.size()));
}

TEST_CASE("ImageStoragePool reuses a recycled image's storage, zero-filled, for the same size and up to its limit") {
    constexpr size_t kTileBytes = 64 * 64 * 4 * sizeof(float);
    ImageStoragePool pool(3 * kTileBytes);
    ImageRGBA a = pool.Make(64, 64);
    std::fill(a.Data(), a.Data() + a.PixelCount() * 4, 7.0f);
    const float* storage = a.Data();
    pool.Recycle(std::move(a));
    CHECK(a.Empty());
    CHECK(pool.IdleBytes() == kTileBytes);
    const ImageRGBA other = pool.Make(32, 32);  // another size: new storage
    CHECK(other.Data() != storage);
    CHECK(pool.IdleBytes() == kTileBytes);
    const ImageRGBA reused = pool.Make(64, 64);
    CHECK(reused.Data() == storage);
    CHECK(reused.Width() == 64);
    CHECK(reused.Height() == 64);
    CHECK(std::all_of(reused.Data(), reused.Data() + reused.PixelCount() * 4, [](float v) { return v == 0.0f; }));
    CHECK(pool.IdleBytes() == 0);
    // The limit: of four recycled images the pool keeps three.
    for (int k = 0; k < 4; ++k) pool.Recycle(pool.Make(64, 64));
    CHECK(pool.IdleBytes() == kTileBytes);  // each Make took back what the last Recycle left
    std::vector<ImageRGBA> held;
    for (int k = 0; k < 4; ++k) held.push_back(pool.Make(64, 64));
    for (ImageRGBA& image : held) pool.Recycle(std::move(image));
    CHECK(pool.IdleBytes() == 3 * kTileBytes);
    pool.Recycle(ImageRGBA());  // nothing to keep
    CHECK(pool.IdleBytes() == 3 * kTileBytes);
    CHECK_THROWS_AS(pool.Make(-1, 4), FormatError);
    CHECK_THROWS_AS(pool.Make(1 << 30, 1 << 30), FormatError);
    // ImageRGBA's own bound (2^34 bytes), also where the byte count would overflow 64 bits.
    CHECK_THROWS_AS(ImageRGBA(1 << 30, 1 << 30), FormatError);
    CHECK_THROWS_AS(ImageRGBA(INT32_MAX, INT32_MAX), FormatError);
    CHECK_THROWS_AS(ImageRGBA(65536, 65537), FormatError);
    CHECK_THROWS_AS(ImageRGBA(-3, 5), FormatError);
}

TEST_CASE("Image storage: blocks from the populated allocator are zero-filled, whole, aligned, and freed the way they came") {
    // 256x256 texels are 1 MiB (a mapped, populated block); 64x64 are 64 KiB (operator new).
    for (const int side : {64, 127, 128, 256, 300}) {
        CAPTURE(side);
        const bool large = size_t(side) * size_t(side) * 16 >= detail::kPopulatedBytes;
        ImageRGBA image(side, side);
        const size_t floats = image.PixelCount() * 4;
        CHECK(std::all_of(image.Data(), image.Data() + floats, [](float v) { return v == 0.0f; }));
        if (large) CHECK(reinterpret_cast<uintptr_t>(image.Data()) % 64 == 0);
        for (size_t i = 0; i < floats; ++i) image.Data()[i] = float(i % 1000);  // every byte writable
        const ImageRGBA copy = image.Clone();
        CHECK(std::equal(image.Data(), image.Data() + floats, copy.Data()));
        const float* storage = image.Data();
        ImageRGBA moved = std::move(image);
        CHECK(moved.Data() == storage);
        ImageStoragePool pool(size_t{8} << 20);
        pool.Recycle(std::move(moved));
        const ImageRGBA again = pool.Make(side, side);
        CHECK(again.Data() == storage);
        CHECK(std::all_of(again.Data(), again.Data() + floats, [](float v) { return v == 0.0f; }));
    }
}

TEST_CASE("TileCache gives an evicted tile's storage back to the tile pool") {
    auto source = std::make_shared<CountingSource>(4096, 64);  // procedural: ReadTile takes from the pool
    const uint64_t tileBytes = 64 * 64 * 16;
    ImageStoragePool& pool = ImageStoragePool::ForTiles();
    size_t before = 0;
    {
        TileCache cache(source, {20 * tileBytes, 2});
        const auto keys = AllTiles(source->Info(), 0);
        for (size_t i = 0; i < 100; ++i) cache.LoadNow({keys[i]});
        CHECK(cache.Stats().evictions >= 80);
        before = pool.IdleBytes();
    }
    // Closing the cache frees its 20 resident tiles: their storage is idle in the pool now
    // (the pool keeps at most 64 MiB).
    const size_t after = pool.IdleBytes();
    CHECK((after >= before + 20 * tileBytes || after > (size_t{64} << 20) - tileBytes));
}
