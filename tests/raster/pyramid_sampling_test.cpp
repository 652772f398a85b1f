// Sampling through tile pyramids and the tile cache (issue 3, "Tile sources and the cache"):
// seamless tile borders, sub-texel precision at terapixel scale (D4), failed tiles, the memory
// bound while panning.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/error.h"
#include "core/math.h"
#include "core/mip.h"
#include "core/tile_cache.h"
#include "core/tile_source.h"
#include "raster/exact_renderer.h"
#include "tests/test_util.h"

using namespace softcam;
using namespace softcam::raster;

namespace {

using test::Panorama;

bool SamePixel(const float* a, const float* b) { return std::memcmp(a, b, 4 * sizeof(float)) == 0; }

bool Identical(const ImageRGBA& a, const ImageRGBA& b) {
    return a.Width() == b.Width() && a.Height() == b.Height() &&
           std::memcmp(a.Data(), b.Data(), a.PixelCount() * 4 * sizeof(float)) == 0;
}

View MakeView(const std::string& text, int w, int h, Projection p = Projection::Spherical) {
    return ResolveView(ViewSpec::Parse(text), w, h, p);
}

// A source that fails one tile (a corrupt tile in a file) and counts how often it was asked.
class FailingSource final : public TileSource {
public:
    FailingSource(std::unique_ptr<TileSource> inner, TileKey failing) : inner_(std::move(inner)), failing_(failing) {}
    const PyramidInfo& Info() const override { return inner_->Info(); }
    ImageRGBA ReadTile(const TileKey& key) const override {
        if (key == failing_) {
            ++failingReads;
            throw FormatError("test pyramid: " + key.ToString() + " is corrupt");
        }
        return inner_->ReadTile(key);
    }
    mutable std::atomic<int> failingReads{0};

private:
    std::unique_ptr<TileSource> inner_;
    TileKey failing_;
};

uint64_t TileBytes(const PyramidInfo& info, const std::vector<TileKey>& keys) {
    uint64_t bytes = 0;
    for (const TileKey& k : keys) bytes += info.TileBytes(k);
    return bytes;
}

}  // namespace

TEST_CASE("Rendering through a tile pyramid is bit-identical to rendering the mip chain held whole") {
    // Odd level sizes (333 -> 166 -> 83 ..., 171 -> 85 -> 42 ...) and an even one; tiles of 16 and
    // 64 texels (and 7, which no level size is a multiple of); views across the 360-degree seam,
    // at both poles, magnified and minified (coarse levels), every lens.
    const char* views[] = {
        "lens=auto,fov=100,yaw=180,pitch=10",            // across the seam
        "lens=perspective,fov=20,yaw=180,pitch=-5",      // magnified, on the seam
        "lens=perspective,fov=70,yaw=40,pitch=90",       // north pole
        "lens=fisheye,fov=200,yaw=-170,pitch=-75",       // south pole and the seam
        "lens=spherical,fov=360",                        // everything: coarse levels
        "lens=auto,fov=150,yaw=-100,pitch=30,roll=15",
    };
    struct Size {
        int w, h;
    };
    for (const Size size : {Size{333, 171}, Size{256, 128}}) {
        const MipChain whole(Panorama(size.w, size.h));
        const InputMapping mapping = InputMapping::Spherical(size.w, size.h);
        for (int tile : {16, 64, 7}) {
            auto source = std::shared_ptr<const TileSource>(MakeMemoryPyramid(MipChain(Panorama(size.w, size.h)), tile));
            TileCache cache(source, {uint64_t{64} << 20, 2});
            for (const char* text : views) {
                for (const int outW : {96, 37}) {  // 37 x 21: strongly minified, partial quads
                    const View view = MakeView(text, outW, outW == 96 ? 64 : 21);
                    for (FootprintPolicy policy : {FootprintPolicy::Gpu, FootprintPolicy::Ideal}) {
                        for (bool trilinear : {true, false}) {
                            CAPTURE(size.w);
                            CAPTURE(tile);
                            CAPTURE(text);
                            CAPTURE(outW);
                            CAPTURE(ToString(policy));
                            CAPTURE(trilinear);
                            ExactOptions options;
                            options.footprint = policy;
                            options.trilinear = trilinear;
                            const ImageRGBA reference = RenderExact(whole, mapping, view, options);
                            size_t fallbacks = 99;
                            const ImageRGBA tiled = RenderExactComplete(cache, mapping, view, options, &fallbacks);
                            CHECK(fallbacks == 0);
                            CHECK(Identical(tiled, reference));
                        }
                    }
                }
            }
            CHECK(cache.Stats().failures == 0);
        }
    }
}

TEST_CASE("Sub-texel precision holds near texel (1000000, 700000) of a 2^20 x 2^20 source (D4)") {
    // test::CoordinateProbe: the frame's R and G are the renderer's level-0 texel coordinates
    // relative to (X0, Y0); ulp(10^6) in float32 is 0.0625.
    test::CoordinateProbe probe = test::MakeCoordinateProbe();
    constexpr double X0 = test::CoordinateProbe::X0, Y0 = test::CoordinateProbe::Y0;
    REQUIRE(probe.source->Info().Width(0) == test::CoordinateProbe::kSize);
    TileCache cache(probe.source, {uint64_t{64} << 20, 2});
    const InputMapping& mapping = probe.mapping;
    ViewSpec spec = probe.spec;

    struct Case {
        double fov;       // degrees
        double minLevel;  // the levels the view samples (B channel)
        double maxLevel;
    };
    // About 0.1 texel per pixel (level 0, deep magnification), and about 3 texels per pixel
    // (trilinear between levels 1 and 2).
    for (const Case c : {Case{4e-4, 0, 0}, Case{1.2e-2, 1, 2}}) {
        CAPTURE(c.fov);
        spec.fov = c.fov;
        const View view = ResolveView(spec, 64, 48, Projection::Planar);
        for (FootprintPolicy policy : {FootprintPolicy::Gpu, FootprintPolicy::Ideal}) {
            ExactOptions options;
            options.footprint = policy;
            const ImageRGBA frame = RenderExactComplete(cache, mapping, view, options);
            double worstU = 0, worstV = 0, spanU = 0, minLevel = 99, maxLevel = -1;
            for (int j = 0; j < 48; ++j)
                for (int i = 0; i < 64; ++i) {
                    // The closed form of a planar input (the plane z = 1, ALGORITHMS §2): u, v of
                    // the pixel's ray, in double.
                    Vec3 d;
                    REQUIRE(view.PixelToDirection(i + 0.5, j + 0.5, &d));
                    const double u = mapping.cx + mapping.focal * d.x / d.z;
                    const double v = mapping.cy - mapping.focal * d.y / d.z;
                    const float* p = frame.Pixel(i, j);
                    REQUIRE(p[3] == 1.0f);
                    // The output is float: allow its rounding (half an ulp) and a little more.
                    const double expectU = u - X0, expectV = v - Y0;
                    const double tolU = 1e-8 + std::ldexp(std::fabs(expectU), -23);
                    const double tolV = 1e-8 + std::ldexp(std::fabs(expectV), -23);
                    worstU = std::max(worstU, std::fabs(p[0] - expectU) / tolU);
                    worstV = std::max(worstV, std::fabs(p[1] - expectV) / tolV);
                    spanU = std::max(spanU, std::fabs(expectU));
                    minLevel = std::min(minLevel, double(p[2]));
                    maxLevel = std::max(maxLevel, double(p[2]));
                }
            CAPTURE(ToString(policy));
            CAPTURE(spanU);
            CHECK(worstU <= 1.0);  // within float rounding of the exact sub-texel position
            CHECK(worstV <= 1.0);
            CHECK(minLevel >= c.minLevel);
            CHECK(maxLevel <= c.maxLevel);
            CHECK(maxLevel >= c.minLevel);
        }
    }
    // The magnified view really resolves sub-texel steps: adjacent pixels differ by ~0.1 texel.
    spec.fov = 4e-4;
    const View view = ResolveView(spec, 64, 48, Projection::Planar);
    const ImageRGBA frame = RenderExactComplete(cache, mapping, view);
    const double step = frame.Pixel(33, 24)[0] - frame.Pixel(32, 24)[0];
    CHECK(step > 0.05);
    CHECK(step < 0.2);
    CHECK(cache.Stats().failures == 0);
}

TEST_CASE("A failed tile renders from its coarser ancestor, is counted once and never retried") {
    // An identity view (360-degree spherical lens at the input's size): output pixel (x, y) samples
    // level 0 at texel (x, y) (bilinear, lambda = 0).
    const int w = 512, h = 256, tile = 64;
    const MipChain whole(Panorama(w, h));
    const TileKey failing{0, 3, 1};  // texels [192, 256) x [64, 128)
    auto failingSource = std::make_shared<FailingSource>(MakeMemoryPyramid(MipChain(Panorama(w, h)), tile), failing);
    TileCache cache(failingSource, {uint64_t{64} << 20, 2});
    const InputMapping mapping = InputMapping::Spherical(w, h);
    const View view = MakeView("lens=spherical,fov=360", w, h);
    ExactOptions options;
    options.trilinear = false;
    const ImageRGBA reference = RenderExact(whole, mapping, view, options);

    size_t fallbacks = 0;
    ImageRGBA frame;
    // Stderr gets one warning for the tile (logged once).
    CHECK_NOTHROW(frame = RenderExactComplete(cache, mapping, view, options, &fallbacks));
    CHECK(fallbacks > 0);
    CHECK(cache.HasFailed(failing));
    const ImageRGBA& level1 = whole.Level(1);
    int inside = 0, outside = 0;
    bool insideOk = true, outsideOk = true;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float* p = frame.Pixel(x, y);
            if (x >= 193 && x < 255 && y >= 65 && y < 127) {
                // Every fetch of this pixel's footprint falls in the failed tile: the level-1 texel
                // that covers it (bilinear weights are 1 and ~0 on the identity view).
                const float* a = level1.Pixel(x / 2, y / 2);
                for (int c = 0; c < 4; ++c) insideOk = insideOk && std::fabs(p[c] - a[c]) < 1e-5;
                ++inside;
            } else if (x < 191 || x > 256 || y < 63 || y > 128) {
                // Footprints away from the failed tile: exactly the whole chain's render.
                outsideOk = outsideOk && SamePixel(p, reference.Pixel(x, y));
                ++outside;
            }
        }
    CHECK(insideOk);
    CHECK(outsideOk);
    CHECK(inside == 62 * 62);
    CHECK_FALSE(Identical(frame, reference));  // the failed region really is coarser

    // The program goes on: another frame over the same tile neither retries it nor counts it again.
    const ImageRGBA again = RenderExactComplete(cache, mapping, view, options);
    CHECK(Identical(again, frame));
    cache.Request({failing});
    cache.WaitIdle();
    CHECK(failingSource->failingReads == 1);
    const TileCacheStats stats = cache.Stats();
    CHECK(stats.failures == 1);
    CHECK(stats.loads == uint64_t(failingSource->Info().TilesX(0) * failingSource->Info().TilesY(0) - 1 +
                                  // the failed tile's ancestors, one per coarser level
                                  failingSource->Info().LevelCount() - 1));
}

TEST_CASE("Panning across a terapixel source stays within the cache budget plus one frame's tiles") {
    // tile_cache.h: unpinned tiles are evicted (least recently used first) after every load until
    // the resident bytes are within the budget, except tiles a frame holds; pinned tiles (the
    // coarsest levels) total at most budget / 8. Hence, after every load,
    //     resident <= max(budget, pinned + held) <= max(budget, budget / 8 + frameBytes)
    // where frameBytes is the decoded size of the tiles one frame holds (its working set).
    constexpr int64_t kSize = int64_t{1} << 20;  // 2^40 texels
    auto source = std::shared_ptr<const TileSource>(
        MakeProceduralPyramid(kSize, kSize, 256, [](int l, int64_t x, int64_t y, float* p) {
            p[0] = float((x ^ y) & 255) / 255.0f;
            p[1] = float((x * 7 + y * 3) & 1023) / 1023.0f;
            p[2] = float(l) / 20.0f;
            p[3] = 1;
        }));
    const PyramidInfo& info = source->Info();
    const InputMapping mapping = InputMapping::Planar(int(kSize), int(kSize), 90 * kDegrees, NAN, NAN);
    // Pans `frames` views across the source through one cache; returns the largest frame's bytes.
    auto pan = [&](TileCache& cache, uint64_t budget, int frames) {
        uint64_t maxFrameBytes = 0;
        for (int k = 0; k < frames; ++k) {
            // About one texel per pixel at the centre (f = 2^19 texels per unit), panning from
            // left to right and up and down across the source; no frame sees 10^-6 of it.
            ViewSpec spec;
            spec.lens = LensChoice::Perspective;
            spec.fov = 2 * std::atan(200.0 / 524288.0) / kDegrees;
            spec.yaw = -40 + 80.0 * k / (frames - 1);
            spec.pitch = 25 * std::sin(0.7 * k);
            const View view = ResolveView(spec, 400, 300, Projection::Planar);
            TileRecorder recorder(info);
            RenderExact(recorder, mapping, view);
            const uint64_t frameBytes = TileBytes(info, recorder.Touched());
            maxFrameBytes = std::max(maxFrameBytes, frameBytes);
            size_t fallbacks = 0;
            const ImageRGBA frame = RenderExactComplete(cache, mapping, view, {}, &fallbacks);
            CHECK(fallbacks == 0);
            const TileCacheStats stats = cache.Stats();
            CAPTURE(k);
            CAPTURE(stats.peakBytesResident);
            CAPTURE(frameBytes);
            CHECK(stats.peakBytesResident <= std::max(budget, budget / 8 + maxFrameBytes));
            CHECK(stats.peakBytesResident <= budget + maxFrameBytes);  // the looser form
            CHECK(stats.bytesPinned <= budget / 8);
        }
        return maxFrameBytes;
    };

    SUBCASE("64 MiB: frames fit, the budget bounds the cache") {
        const uint64_t budget = uint64_t{64} << 20;
        TileCache cache(source, {budget, 2});
        const uint64_t maxFrameBytes = pan(cache, budget, 24);
        const TileCacheStats stats = cache.Stats();
        MESSAGE("pan, 64 MiB: loads " << stats.loads << ", evictions " << stats.evictions << ", peak "
                                      << stats.peakBytesResident << " B, largest frame " << maxFrameBytes << " B");
        CHECK(stats.evictions > 0);
        CHECK(maxFrameBytes < budget);
        CHECK(stats.peakBytesResident <= budget);
        CHECK(stats.peakBytesResident > budget / 2);
        CHECK(stats.failures == 0);
    }
    SUBCASE("8 MiB: a frame needs more than the budget and exceeds it by the tiles it holds, no more") {
        const uint64_t budget = uint64_t{8} << 20;
        TileCache cache(source, {budget, 2});
        const uint64_t maxFrameBytes = pan(cache, budget, 6);
        const TileCacheStats stats = cache.Stats();
        MESSAGE("pan, 8 MiB: loads " << stats.loads << ", evictions " << stats.evictions << ", peak "
                                     << stats.peakBytesResident << " B, largest frame " << maxFrameBytes << " B");
        CHECK(maxFrameBytes > budget);
        CHECK(stats.peakBytesResident > budget);
        CHECK(stats.evictions > 0);
        // Once the frames have let go, the next load evicts back down to the budget.
        cache.LoadNow({TileKey{0, 0, 0}});
        CHECK(cache.Stats().bytesResident <= budget);
    }
}
