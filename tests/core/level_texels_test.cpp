// TileSetTexels and TileRecorder (core/level_texels.h): the dense per-level grids and bitmaps
// that replace hashing answer exactly as the hashed paths do, for power-of-two and other tile
// sizes, for levels too large for a grid or a bitmap (a terapixel pyramid), and a missing
// tile's texel comes from the covering texel of its finest resident ancestor.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>
#include <set>
#include <tuple>
#include <vector>

#include "core/level_texels.h"
#include "core/mip.h"
#include "core/tile_source.h"

using namespace softcam;

namespace {

ImageRGBA Numbered(int w, int h) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = float(x), p[1] = float(y), p[2] = float(x * 3 + y), p[3] = 1.0f;
        }
    return image;
}

bool SameTexel(const float* a, const float* b) { return std::memcmp(a, b, 4 * sizeof(float)) == 0; }

TileSetTexels::TileMap AllTiles(const TileSource& source, bool (*keep)(const TileKey&)) {
    const PyramidInfo& info = source.Info();
    TileSetTexels::TileMap map;
    for (int l = 0; l < info.LevelCount(); ++l)
        for (int ty = 0; ty < info.TilesY(l); ++ty)
            for (int tx = 0; tx < info.TilesX(l); ++tx) {
                const TileKey key{l, tx, ty};
                if (keep(key)) map.emplace(key, std::make_shared<const ImageRGBA>(source.ReadTile(key)));
            }
    return map;
}

void ProceduralTexel(int level, int64_t x, int64_t y, float rgba[4]) {
    rgba[0] = float(level), rgba[1] = float(x % 4096), rgba[2] = float(y % 4096), rgba[3] = 1.0f;
}

}  // namespace

TEST_CASE("TileSetTexels reads every texel and footprint of a level as the level itself holds them") {
    for (int tile : {32, 24}) {  // a power of two (shifts) and not (division)
        CAPTURE(tile);
        const MipChain chain(Numbered(200, 90));
        const auto source = MakeMemoryPyramid(MipChain(Numbered(200, 90)), tile);
        const TileSetTexels texels(source->Info(), AllTiles(*source, [](const TileKey&) { return true; }));
        for (int l = 0; l < chain.LevelCount(); ++l) {
            const ImageRGBA& level = chain.Level(l);
            for (int y = 0; y < level.Height(); ++y)
                for (int x = 0; x < level.Width(); ++x) {
                    REQUIRE(SameTexel(texels.Texel(l, x, y), level.Pixel(x, y)));
                    // A footprint to the right and below, straddling tile edges where x or y ends one.
                    const int x1 = std::min(x + 1, level.Width() - 1), y1 = std::min(y + 1, level.Height() - 1);
                    const float* f[4];
                    texels.Footprint(l, x, x1, y, y1, f);
                    REQUIRE(SameTexel(f[0], level.Pixel(x, y)));
                    REQUIRE(SameTexel(f[1], level.Pixel(x1, y)));
                    REQUIRE(SameTexel(f[2], level.Pixel(x, y1)));
                    REQUIRE(SameTexel(f[3], level.Pixel(x1, y1)));
                    const float* g[4];
                    const bool one = texels.FootprintInOneTile(l, x, x1, y, y1, g);
                    REQUIRE(one == (x / tile == x1 / tile && y / tile == y1 / tile));
                    if (one) REQUIRE(std::equal(g, g + 4, f));
                }
        }
        CHECK(texels.FallbackCount() == 0);
    }
}

TEST_CASE("A resident tile's window holds exactly its texels, at Texel's pointers, and an absent tile has none") {
    for (int tile : {32, 24}) {
        CAPTURE(tile);
        const auto source = MakeMemoryPyramid(MipChain(Numbered(200, 90)), tile);
        const PyramidInfo& info = source->Info();
        // Every other tile of each level is in the set.
        const TileSetTexels texels(info, AllTiles(*source, [](const TileKey& k) { return (k.x + k.y) % 2 == 0; }));
        for (int l = 0; l < info.LevelCount(); ++l) {
            for (int y = 0; y < info.Height(l); ++y)
                for (int x = 0; x < info.Width(l); ++x) {
                    TileSetTexels::TileWindow window;
                    const bool resident = texels.ResidentWindow(l, x, y, &window);
                    REQUIRE(resident == ((x / tile + y / tile) % 2 == 0));
                    if (!resident) continue;
                    REQUIRE(window.Contains(x, y));
                    // Its texels (clipped to the level) are Texel's, and nothing beyond its tile.
                    for (int wy = std::max(0, y - tile); wy < std::min(info.Height(l), y + tile + 1); ++wy)
                        for (int wx = std::max(0, x - tile); wx < std::min(info.Width(l), x + tile + 1); ++wx) {
                            const bool inside = wx / tile == x / tile && wy / tile == y / tile;
                            REQUIRE(window.Contains(wx, wy) == inside);
                            if (inside) REQUIRE(window.Texel(wx, wy) == texels.Texel(l, wx, wy));
                        }
                    x += tile / 3;  // a few texels per tile row keep the test fast
                }
        }
        CHECK(texels.FallbackCount() == 0);
        CHECK_FALSE(TileSetTexels::TileWindow{}.Contains(0, 0));
    }
}

TEST_CASE("A texel of a tile not in the set comes from the covering texel of its finest ancestor in the set") {
    for (int tile : {32, 24}) {
        CAPTURE(tile);
        // Odd level sizes (a floor chain: 201, 100, 50, ...), where coarser texels do not nest.
        const MipChain chain(Numbered(201, 93));
        const auto source = MakeMemoryPyramid(MipChain(Numbered(201, 93)), tile);
        // Level 0 and level 1 hold only their first tile column; levels 2 and up are whole.
        const TileSetTexels texels(source->Info(), AllTiles(*source, [](const TileKey& k) { return k.level >= 2 || k.x == 0; }));
        size_t expectedFallbacks = 0;
        for (int l = 0; l < 2; ++l) {
            const ImageRGBA& level = chain.Level(l);
            for (int y = 0; y < level.Height(); ++y)
                for (int x = 0; x < level.Width(); ++x) {
                    if (x < tile) {
                        REQUIRE(SameTexel(texels.Texel(l, x, y), level.Pixel(x, y)));
                        continue;
                    }
                    // The finest ancestor holding the covering texel: level 1's first column, else level 2.
                    ++expectedFallbacks;
                    int al = l + 1;
                    int64_t ax = (2 * int64_t(x) + 1) * chain.Width(al) / (2 * int64_t(chain.Width(l)));
                    if (al == 1 && ax >= tile) al = 2, ax = (2 * int64_t(x) + 1) * chain.Width(2) / (2 * int64_t(chain.Width(l)));
                    const int64_t ay = (2 * int64_t(y) + 1) * chain.Height(al) / (2 * int64_t(chain.Height(l)));
                    CAPTURE(l);
                    CAPTURE(x);
                    CAPTURE(y);
                    REQUIRE(SameTexel(texels.Texel(l, x, y), chain.Level(al).Pixel(int(ax), int(ay))));
                }
        }
        CHECK(texels.FallbackCount() == expectedFallbacks);
    }
}

TEST_CASE("A footprint over missing tiles gives each texel what Texel gives it, and counts the same fallbacks") {
    for (int tile : {32, 24}) {
        CAPTURE(tile);
        const auto source = MakeMemoryPyramid(MipChain(Numbered(201, 93)), tile);
        const PyramidInfo& info = source->Info();
        // A scattered set: about half the tiles of every level but the coarsest, which is whole,
        // so fallbacks land on several levels and footprints straddle present and absent tiles.
        const TileSetTexels::TileMap tiles = AllTiles(*source, [](const TileKey& k) {
            return k.level >= 5 || ((k.x * 7 + k.y * 3 + k.level) % 5) < 2;
        });
        // Two sets over the same tiles: one read by footprints, one texel by texel.
        const TileSetTexels texels(info, tiles), reference(info, tiles);
        size_t fallbacks = 0, straddling = 0;
        for (int l = 0; l < info.LevelCount(); ++l) {
            const int w = info.Width(l), h = info.Height(l);
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x) {
                    // Neighbours to the right and below (straddling tile edges), and the edge
                    // texel twice (a clamped footprint).
                    for (const auto& [x1, y1] : {std::pair{std::min(x + 1, w - 1), std::min(y + 1, h - 1)}, std::pair{x, y}}) {
                        const float* f[4];
                        texels.Footprint(l, x, x1, y, y1, f);
                        const float* want[4] = {reference.Texel(l, x, y), reference.Texel(l, x1, y),
                                                reference.Texel(l, x, y1), reference.Texel(l, x1, y1)};
                        CAPTURE(l);
                        CAPTURE(x);
                        CAPTURE(y);
                        REQUIRE(std::equal(f, f + 4, want));  // the same texels, not only the same values
                        straddling += x / tile != x1 / tile || y / tile != y1 / tile;
                    }
                }
        }
        fallbacks = reference.FallbackCount();
        CHECK(straddling > 0);
        CHECK(fallbacks > 0);
        CHECK(texels.FallbackCount() == fallbacks);
        const float* outside[4];
        texels.Footprint(info.LevelCount(), 0, 0, 0, 0, outside);  // no such level: black
        for (const float* t : outside) CHECK((t[0] == 0 && t[1] == 0 && t[2] == 0 && t[3] == 0));
    }
}

namespace {
// f(level, x, y) for every texel of every level of the pyramid.
template <class F>
void ForEveryTexel(const PyramidInfo& info, const F& f) {
    for (int l = 0; l < info.LevelCount(); ++l)
        for (int y = 0; y < info.Height(l); ++y)
            for (int x = 0; x < info.Width(l); ++x) f(l, x, y);
}

// Every texel of the window's absent tile (inside the level) reads through it the texel Texel gives.
void RequireWindowReadsAsTexel(const TileSetTexels& reference, const PyramidInfo& info, int level,
                               const TileSetTexels::FallbackWindow& window) {
    const int x1 = std::min(window.absent.x0 + int(window.absent.width), info.Width(level));
    const int y1 = std::min(window.absent.y0 + int(window.absent.height), info.Height(level));
    for (int v = window.absent.y0; v < y1; ++v)
        for (int u = window.absent.x0; u < x1; ++u) REQUIRE(window.Texel(u, v) == reference.Texel(level, u, v));
}
}  // namespace

TEST_CASE("An absent tile's fallback window reads every one of its texels as Texel does") {
    // 256x128 halves exactly down the chain: every absent tile with a resident ancestor has a
    // window, whatever its tile size (32; 24 and 10, not powers of two, as DZI's 254 are not).
    // 201x93 does not halve exactly everywhere: no window there, and where there is one it must
    // still agree texel for texel.
    struct Case {
        int w0, h0, tile;
    };
    for (const Case& c : {Case{256, 128, 32}, Case{201, 93, 32}, Case{256, 128, 24}, Case{256, 128, 10}}) {
        // Plain variables: clang 14 cannot capture structured bindings in doctest's lambdas.
        const int w0 = c.w0, h0 = c.h0, tile = c.tile;
        CAPTURE(w0);
        CAPTURE(tile);
        const auto source = MakeMemoryPyramid(MipChain(Numbered(w0, h0)), tile);
        const PyramidInfo& info = source->Info();
        const TileSetTexels::TileMap tiles = AllTiles(*source, [](const TileKey& k) {
            return k.level >= 4 || ((k.x * 7 + k.y * 3 + k.level) % 5) < 2;
        });
        const TileSetTexels texels(info, tiles), reference(info, tiles);
        size_t windows = 0, absentTexels = 0;
        ForEveryTexel(info, [&](int l, int x, int y) {
            CAPTURE(l);
            CAPTURE(x);
            CAPTURE(y);
            const bool absent = tiles.count(TileKey{l, x / tile, y / tile}) == 0;
            absentTexels += absent;
            TileSetTexels::FallbackWindow window;
            if (!texels.AbsentTileFallback(l, x, y, &window)) {
                // Exact halving: an absent texel always has one (levels 4 and up are resident).
                if (w0 == 256) REQUIRE_FALSE(absent);
                return;
            }
            REQUIRE(absent);
            // The absent tile.
            REQUIRE(window.absent.x0 == x / tile * tile);
            REQUIRE(window.absent.y0 == y / tile * tile);
            REQUIRE(window.absent.width == unsigned(tile));
            REQUIRE(window.absent.height == unsigned(tile));
            REQUIRE(window.Texel(x, y) == reference.Texel(l, x, y));  // the same texel
            if ((x * 31 + y * 17 + l) % 61 == 0) RequireWindowReadsAsTexel(reference, info, l, window);  // a sample
            ++windows;
        });
        CHECK(absentTexels > 0);
        if (w0 == 256) CHECK(windows > 0);
        CHECK(texels.FallbackCount() == 0);  // the window lookup itself counts nothing
        texels.AddFallbacks(5);
        CHECK(texels.FallbackCount() == 5);
    }
}

TEST_CASE("With no resident ancestor, an absent tile's fallback window reads transparent black, as Texel does") {
    // The first frame of a session: nothing is resident. And a set with only a middle level,
    // above a level that does not halve exactly (201x93): empty levels are passed over.
    const auto source = MakeMemoryPyramid(MipChain(Numbered(201, 93)), 16);
    const PyramidInfo& info = source->Info();
    for (const bool empty : {true, false}) {
        CAPTURE(empty);
        const TileSetTexels::TileMap tiles =
            empty ? TileSetTexels::TileMap{} : AllTiles(*source, [](const TileKey& k) { return k.level == 2 && k.x == 1; });
        const TileSetTexels texels(info, tiles), reference(info, tiles);
        size_t black = 0, windows = 0;
        ForEveryTexel(info, [&](int l, int x, int y) {
            CAPTURE(l);
            CAPTURE(x);
            CAPTURE(y);
            if (tiles.count(TileKey{l, x / 16, y / 16})) return;
            TileSetTexels::FallbackWindow window;
            if (!texels.AbsentTileFallback(l, x, y, &window)) {
                REQUIRE_FALSE(empty);  // with nothing resident every absent tile has one
                return;
            }
            ++windows;
            const float* want = reference.Texel(l, x, y);
            REQUIRE(window.Texel(x, y) == want);
            RequireWindowReadsAsTexel(reference, info, l, window);
            black += want[3] == 0.0f;
        });
        CHECK(windows > 0);
        CHECK(black > 0);
    }
}

TEST_CASE("A level whose tiles span more than a grid holds is looked up by hashing, with the same answers") {
    // A terapixel procedural pyramid: level 0 has 4096 x 4096 tiles of 256.
    const auto source = MakeProceduralPyramid(int64_t(1) << 20, int64_t(1) << 20, 256, ProceduralTexel);
    const PyramidInfo& info = source->Info();
    TileSetTexels::TileMap map;
    const TileKey corners[] = {{0, 0, 0}, {0, 4095, 4095}};  // their box: 16.7 million cells
    for (const TileKey& k : corners) map.emplace(k, std::make_shared<const ImageRGBA>(source->ReadTile(k)));
    const TileKey coarse{12, 0, 0};  // 256 x 256 texels: the whole level
    REQUIRE(info.Width(12) == 256);
    map.emplace(coarse, std::make_shared<const ImageRGBA>(source->ReadTile(coarse)));
    const TileSetTexels texels(info, std::move(map));
    float expected[4];
    for (const auto& at : {std::pair{0, 0}, std::pair{255, 17}, std::pair{1048575, 1048575}, std::pair{1048320, 1048400}}) {
        const int x = at.first, y = at.second;
        CAPTURE(x);
        CAPTURE(y);
        ProceduralTexel(0, x, y, expected);
        CHECK(SameTexel(texels.Texel(0, x, y), expected));
    }
    CHECK(texels.FallbackCount() == 0);
    // A texel between them falls back to level 12 (levels 1 to 11 hold nothing).
    ProceduralTexel(12, 128, 64, expected);
    CHECK(SameTexel(texels.Texel(0, 524288, 262144), expected));
    CHECK(texels.FallbackCount() == 1);
}

TEST_CASE("TileRecorder records each tile once, in bitmaps and in hashed levels alike, in a fixed order") {
    const auto source = MakeProceduralPyramid(int64_t(1) << 20, int64_t(1) << 20, 256, ProceduralTexel);
    const PyramidInfo& info = source->Info();
    REQUIRE(uint64_t(info.TilesX(0)) * uint64_t(info.TilesY(0)) > TileRecorder::kMaxBitmapTiles);  // hashed
    REQUIRE(uint64_t(info.TilesX(1)) * uint64_t(info.TilesY(1)) <= TileRecorder::kMaxBitmapTiles);  // a bitmap
    const TileRecorder recorder(info);
    std::set<std::tuple<int, int, int>> expected;  // (-level, y, x): Touched's order
    auto expect = [&](int l, int x, int y) { expected.insert({-l, y / 256, x / 256}); };
    for (int l : {0, 1, 5}) {
        for (const auto& [x, y] : {std::pair{0, 0}, std::pair{300, 10}, std::pair{255, 256}, std::pair{info.Width(l) - 1, 7}}) {
            recorder.Texel(l, x, y);
            recorder.Texel(l, x, y);  // twice: still one key
            expect(l, x, y);
        }
        // A footprint across a tile corner touches four tiles.
        const float* out[4];
        recorder.Footprint(l, 511, 512, 767, 768, out);
        for (int x : {511, 512})
            for (int y : {767, 768}) expect(l, x, y);
        for (const float* t : out) CHECK(t[0] == 0.0f);
    }
    std::vector<TileKey> want;
    for (const auto& [nl, ty, tx] : expected) want.push_back(TileKey{-nl, tx, ty});
    CHECK(recorder.Touched() == want);
}

TEST_CASE("RecordingTileTexels reads as its tile set does and records what it reads") {
    const auto source = MakeMemoryPyramid(MipChain(Numbered(200, 90)), 32);
    const TileSetTexels texels(source->Info(), AllTiles(*source, [](const TileKey& k) { return k.x != 1; }));
    const TileRecorder recorder(source->Info());
    const RecordingTileTexels recording(texels, recorder);
    CHECK(SameTexel(recording.Texel(0, 5, 6), texels.Texel(0, 5, 6)));
    CHECK(SameTexel(recording.Texel(0, 40, 6), texels.Texel(0, 40, 6)));  // absent: the same ancestor
    const float* a[4];
    const float* b[4];
    recording.Footprint(1, 31, 32, 3, 4, a);
    texels.Footprint(1, 31, 32, 3, 4, b);
    for (int k = 0; k < 4; ++k) CHECK(SameTexel(a[k], b[k]));
    CHECK(recorder.Touched() == std::vector<TileKey>{{1, 0, 0}, {1, 1, 0}, {0, 0, 0}, {0, 1, 0}});
}

TEST_CASE("ConstantDivider divides as C++ does, for every divisor shape and the edges of int") {
    std::vector<int> divisors = {1, 2, 3, 5, 7, 254, 255, 256, 257, 1000, 4095, 65535, 65537, (1 << 20) + 1, 1 << 30,
                                 INT32_MAX - 1, INT32_MAX};
    uint64_t state = 0x9e3779b97f4a7c15ULL;
    const auto next = [&] {
        state ^= state << 13, state ^= state >> 7, state ^= state << 17;
        return state;
    };
    for (int k = 0; k < 200; ++k) divisors.push_back(int(next() % uint64_t(INT32_MAX)) + 1);
    size_t wrong = 0;
    for (const int d : divisors) {
        const ConstantDivider divide(d);
        std::vector<int> xs = {0, 1, -1, INT32_MAX, INT32_MAX - 1, INT32_MIN, INT32_MIN + 1};
        for (const int64_t x : {int64_t{d} - 1, int64_t{d}, int64_t{d} + 1, -int64_t{d}, -int64_t{d} - 1}) {
            if (x >= INT32_MIN && x <= INT32_MAX) xs.push_back(int(x));
        }
        for (int64_t m = 1; m * d <= INT32_MAX && m < 5000; ++m) {
            for (int64_t x : {m * d - 1, m * d, m * d + 1}) {
                if (x <= INT32_MAX) xs.push_back(int(x));
            }
        }
        for (int k = 0; k < 2000; ++k) xs.push_back(int(uint32_t(next())));
        for (const int x : xs) wrong += divide(x) != x / d;
    }
    CHECK(wrong == 0);
    // Every x below 2^21 for the tile sides softcam meets.
    for (const int d : {254, 255, 510, 1000}) {
        const ConstantDivider divide(d);
        for (int x = 0; x < (1 << 21); ++x) wrong += divide(x) != x / d;
    }
    CHECK(wrong == 0);
}
