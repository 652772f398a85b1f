// Progressive rendering (issue 3, the viewer's mode): a frame never waits for I/O, missing tiles
// are drawn from coarser resident ones, the cache is asked for what is missing in the order of
// need, and once everything has arrived the frame equals the complete-mode frame bit for bit.
#include <doctest/doctest.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/math.h"
#include "core/mip.h"
#include "core/tile_cache.h"
#include "core/tile_source.h"
#include "raster/exact_renderer.h"
#include "raster/mesh_renderer.h"

using namespace softcam;
using namespace softcam::raster;

namespace {

ImageRGBA Gradient(int w, int h) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = image.Pixel(x, y);
            p[0] = float(x) / float(w);
            p[1] = float(y) / float(h);
            p[2] = float((x * 7 + y * 13) % 11) / 11.0f;
            p[3] = 1.0f;
        }
    return image;
}

bool Identical(const ImageRGBA& a, const ImageRGBA& b) {
    return a.Width() == b.Width() && a.Height() == b.Height() &&
           std::memcmp(a.Data(), b.Data(), a.PixelCount() * 4 * sizeof(float)) == 0;
}

/// A source whose reads block until the test opens the gate, and that records the read order.
class GatedSource final : public TileSource {
public:
    explicit GatedSource(std::unique_ptr<TileSource> inner) : inner_(std::move(inner)) {}
    const PyramidInfo& Info() const override { return inner_->Info(); }
    ImageRGBA ReadTile(const TileKey& key) const override {
        std::unique_lock<std::mutex> lock(mutex_);
        order_.push_back(key);
        opened_.wait(lock, [&] { return open_; });
        lock.unlock();
        return inner_->ReadTile(key);
    }
    void Open() {
        std::lock_guard<std::mutex> lock(mutex_);
        open_ = true;
        opened_.notify_all();
    }
    std::vector<TileKey> Order() const {
        std::lock_guard<std::mutex> lock(mutex_);
        return order_;
    }

private:
    std::unique_ptr<TileSource> inner_;
    mutable std::mutex mutex_;
    mutable std::condition_variable opened_;
    mutable std::vector<TileKey> order_;
    bool open_ = false;
};

const InputMapping kMapping = InputMapping::Spherical(512, 256);

View MakeView(const std::string& text) { return ResolveView(ViewSpec::Parse(text), 160, 120, Projection::Spherical); }

// Renders frames with `render` after `first` until one is complete (at most 20 frames in all),
// letting the cache finish its loads between them; *frames counts them, the first included.
template <class Render>
ProgressiveFrame RenderUntilComplete(TileCache& cache, ProgressiveFrame first, const Render& render, int* frames) {
    ProgressiveFrame frame = std::move(first);
    *frames = 1;
    while (!frame.complete && *frames < 20) {
        cache.WaitIdle();
        frame = render();
        ++*frames;
    }
    return frame;
}

}  // namespace

TEST_CASE("A progressive frame never waits for a tile, and asks for the coarsest missing tiles first") {
    auto gated = std::make_shared<GatedSource>(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
    TileCache::Options options;
    options.loaderThreads = 1;  // one loader: the read order is the request order
    TileCache cache(gated, options);
    const View view = MakeView("lens=perspective,fov=30,yaw=40");

    // Every read blocks; the frame must come back anyway.
    const auto start = std::chrono::steady_clock::now();
    const ProgressiveFrame first = RenderExactProgressive(cache, kMapping, view);
    CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(20));
    CHECK_FALSE(first.complete);
    CHECK(first.tilesTouched > 0);
    CHECK(first.tilesMissing == first.tilesTouched);
    // Nothing resident: every fetch fell back (to transparent black).
    CHECK(first.fallbacks > 0);
    CHECK(first.image.Pixel(80, 60)[3] == 0.0f);

    gated->Open();
    cache.WaitIdle();
    const std::vector<TileKey> order = gated->Order();
    REQUIRE(order.size() > first.tilesTouched);
    // The first read is the coarsest level (1x1): ancestors come first, coarsest first.
    CHECK(order.front().level == cache.Info().LevelCount() - 1);
    for (size_t i = 1; i < order.size(); ++i) {
        // Levels never get coarser again until the ancestors are done: a non-increasing level
        // sequence up to the first visible (touched) tile.
        if (order[i].level > order[i - 1].level) {
            CHECK(order[i].level <= order[i - 1].level + 1);  // visible tiles span two trilinear levels
        }
    }
}

TEST_CASE("Progressive frames converge to the complete-mode frame bit for bit") {
    const MipChain chain(Gradient(512, 256));
    for (const std::string text :
         {"lens=perspective,fov=30,yaw=40", "lens=spherical,fov=360", "lens=perspective,fov=15,yaw=180,pitch=60"}) {
        CAPTURE(text);
        const View view = MakeView(text);
        TileCache complete(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
        const ImageRGBA reference = RenderExactComplete(complete, kMapping, view);
        CHECK(Identical(reference, RenderExact(chain, kMapping, view)));

        TileCache cache(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
        const auto render = [&] { return RenderExactProgressive(cache, kMapping, view); };
        int frames = 0;
        const ProgressiveFrame frame = RenderUntilComplete(cache, render(), render, &frames);
        CHECK(frame.complete);
        CHECK(frame.tilesMissing == 0);
        CHECK(frame.fallbacks == 0);
        // One round of loading suffices: the first frame asks for everything it samples.
        CHECK(frames == 2);
        CHECK(Identical(frame.image, reference));
    }
}

TEST_CASE("A progressive frame draws missing tiles from their resident ancestors") {
    TileCache cache(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
    const View view = MakeView("lens=perspective,fov=20,yaw=10");
    // Make only the coarse levels resident (a whole-panorama frame needs little detail).
    RenderExactComplete(cache, kMapping, MakeView("lens=spherical,fov=360"));
    const ProgressiveFrame frame = RenderExactProgressive(cache, kMapping, view);
    CHECK_FALSE(frame.complete);
    CHECK(frame.tilesMissing > 0);
    CHECK(frame.fallbacks > 0);
    // Every pixel is covered: the ancestors stand in, nothing is transparent.
    for (int y = 0; y < frame.image.Height(); ++y)
        for (int x = 0; x < frame.image.Width(); ++x) REQUIRE(frame.image.Pixel(x, y)[3] > 0.0f);
}

TEST_CASE("The rasterizer's progressive frames never wait and converge to its complete-mode frame bit for bit") {
    const MipChain chain(Gradient(512, 256));
    for (const std::string text : {"lens=perspective,fov=30,yaw=40", "lens=spherical,fov=360"}) {
        CAPTURE(text);
        const View view = MakeView(text);
        const ImageRGBA reference = RenderRaster(chain, kMapping, view);

        auto gated = std::make_shared<GatedSource>(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
        TileCache cache(gated, TileCache::Options{});
        // Every read blocks until the gate opens; the frame must come back anyway.
        ProgressiveFrame frame = RenderRasterProgressive(cache, kMapping, view);
        CHECK_FALSE(frame.complete);
        CHECK(frame.tilesMissing == frame.tilesTouched);
        gated->Open();
        int frames = 0;
        frame = RenderUntilComplete(
            cache, std::move(frame), [&] { return RenderRasterProgressive(cache, kMapping, view); }, &frames);
        CHECK(frame.complete);
        CHECK(frame.fallbacks == 0);
        CHECK(Identical(frame.image, reference));
    }
}

namespace {
/// A source whose level-0 tiles always fail to read.
class FinestLevelFails final : public TileSource {
public:
    explicit FinestLevelFails(std::unique_ptr<TileSource> inner) : inner_(std::move(inner)) {}
    const PyramidInfo& Info() const override { return inner_->Info(); }
    ImageRGBA ReadTile(const TileKey& key) const override {
        if (key.level == 0) throw IoError("tile " + key.ToString() + ": broken on purpose");
        return inner_->ReadTile(key);
    }

private:
    std::unique_ptr<TileSource> inner_;
};
}  // namespace

TEST_CASE("A progressive frame draws failed tiles from their resident ancestors, as complete mode does") {
    TileCache cache(std::make_shared<FinestLevelFails>(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32)));
    // Magnified: the view samples level 0 only, whose tiles all fail.
    const View view = MakeView("lens=perspective,fov=8,yaw=10");
    const ImageRGBA reference = RenderExactComplete(cache, kMapping, view);
    const auto render = [&] { return RenderExactProgressive(cache, kMapping, view); };
    int frames = 0;
    const ProgressiveFrame frame = RenderUntilComplete(cache, render(), render, &frames);
    CHECK(frame.complete);
    CHECK(frame.fallbacks > 0);
    for (int y = 0; y < frame.image.Height(); ++y)
        for (int x = 0; x < frame.image.Width(); ++x) REQUIRE(frame.image.Pixel(x, y)[3] > 0.0f);
    CHECK(Identical(frame.image, reference));
}

namespace {
/// Draws `view` into `frame` (which keeps what earlier frames touched) until it is complete, at
/// most 20 frames, letting the cache finish its loads between them.
void DrawUntilComplete(TileCache& cache, const View& view, ProgressiveFrame& frame) {
    for (int i = 0; i < 20; ++i) {
        RenderRasterProgressiveInto(cache, kMapping, view, RasterRenderOptions{}, frame);
        if (frame.complete) return;
        cache.WaitIdle();
    }
}
}  // namespace

TEST_CASE("Frames drawn into one ProgressiveFrame are predicted from the last one, drawn in one pass, and equal complete mode") {
    const MipChain chain(Gradient(512, 256));
    TileCache cache(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
    ProgressiveFrame frame;
    // A pan in small steps, a zoom in and out (other levels), then a jump to the far side.
    const char* views[] = {"lens=perspective,fov=30,yaw=40",  "lens=perspective,fov=30,yaw=42",
                           "lens=perspective,fov=30,yaw=44",  "lens=perspective,fov=30,yaw=46,pitch=2",
                           "lens=perspective,fov=20,yaw=46",  "lens=perspective,fov=45,yaw=46",
                           "lens=perspective,fov=30,yaw=-150", "lens=spherical,fov=360"};
    uint64_t predicted = 0;
    for (const char* text : views) {
        CAPTURE(text);
        const View view = MakeView(text);
        DrawUntilComplete(cache, view, frame);
        REQUIRE(frame.complete);
        CHECK(frame.fallbacks == 0);
        CHECK(Identical(frame.image, RenderRaster(chain, kMapping, view)));
        // Drawing the same view again, with everything resident: predicted, one pass.
        const uint64_t before = frame.predictedFrames;
        RenderRasterProgressiveInto(cache, kMapping, view, RasterRenderOptions{}, frame);
        CHECK(frame.complete);
        CHECK(frame.predictedFrames == before + 1);
        CHECK(Identical(frame.image, RenderRaster(chain, kMapping, view)));
        predicted = frame.predictedFrames;
    }
    CHECK(predicted >= 8);
    // Back from the far side to where the pan began: every tile is resident, none of them was
    // in the prediction (the finest level, eight tiles away), so the frame is drawn again at once
    // from the needed set, and is complete in one call.
    DrawUntilComplete(cache, MakeView("lens=perspective,fov=30,yaw=-150"), frame);
    const uint64_t redrawn = frame.redrawnFrames;
    const View back = MakeView("lens=perspective,fov=30,yaw=40");
    RenderRasterProgressiveInto(cache, kMapping, back, RasterRenderOptions{}, frame);
    CHECK(frame.complete);
    CHECK(frame.redrawnFrames == redrawn + 1);
    CHECK(Identical(frame.image, RenderRaster(chain, kMapping, back)));
}

TEST_CASE("A predicted frame stands when its tiles arrive while it is drawn: not complete, and the next frame draws them") {
    const MipChain chain(Gradient(512, 256));
    auto gated = std::make_shared<GatedSource>(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32));
    TileCache cache(gated);
    const View view = MakeView("lens=perspective,fov=30,yaw=40");
    // The loaders finish while the frame is drawn: the gate opens in the middle of the pass.
    bool loadDuringPass = false;
    const TexelFrameRenderer render = [&](const LevelTexels& texels, ImageRGBA& out) {
        if (loadDuringPass && dynamic_cast<const TileRecorder*>(&texels) == nullptr) {
            loadDuringPass = false;
            gated->Open();
            cache.WaitIdle();
        }
        RenderRasterInto(texels, kMapping, view, RasterRenderOptions{}, out);
    };
    ProgressiveFrame frame;
    RenderProgressiveFrameInto(cache, kMapping, render, frame);  // every read blocks: nothing resident
    REQUIRE_FALSE(frame.complete);
    // Predicted from the first frame; every tile it touches arrives while it is drawn. It stands
    // (one pass), drawn from what was resident when it began (nothing: transparent black), and
    // is not complete.
    loadDuringPass = true;
    RenderProgressiveFrameInto(cache, kMapping, render, frame);
    CHECK(frame.predictedFrames == 1);
    CHECK(frame.redrawnFrames == 0);
    CHECK_FALSE(frame.complete);
    CHECK(frame.image.Pixel(80, 60)[3] == 0.0f);
    // The next frame draws them: complete, in one pass, equal to the in-memory frame.
    RenderProgressiveFrameInto(cache, kMapping, render, frame);
    CHECK(frame.complete);
    CHECK(frame.predictedFrames == 2);
    CHECK(frame.redrawnFrames == 0);
    CHECK(frame.fallbacks == 0);
    CHECK(Identical(frame.image, RenderRaster(chain, kMapping, view)));
}

TEST_CASE("Predicted progressive frames draw failed tiles from their resident ancestors, as complete mode does") {
    TileCache cache(std::make_shared<FinestLevelFails>(MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32)));
    ProgressiveFrame frame;
    for (const char* text : {"lens=perspective,fov=8,yaw=10", "lens=perspective,fov=8,yaw=11", "lens=perspective,fov=8,yaw=12"}) {
        CAPTURE(text);
        const View view = MakeView(text);
        DrawUntilComplete(cache, view, frame);
        REQUIRE(frame.complete);
        CHECK(frame.fallbacks > 0);
        CHECK(Identical(frame.image, RenderRasterComplete(cache, kMapping, view)));
    }
    CHECK(frame.predictedFrames >= 1);
}

namespace {

/// A tile set seen only through LevelTexels' virtual interface: the sampler cannot recognise it,
/// so every footprint takes the general path (TileSetTexels::Footprint, texel by texel where
/// tiles are absent) instead of the tight loops' tile windows.
class OpaqueTexels final : public LevelTexels {
public:
    explicit OpaqueTexels(const LevelTexels& inner) : inner_(inner) {}
    int LevelCount() const override { return inner_.LevelCount(); }
    int Width(int level) const override { return inner_.Width(level); }
    int Height(int level) const override { return inner_.Height(level); }
    const float* Texel(int level, int x, int y) const override { return inner_.Texel(level, x, y); }
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override {
        inner_.Footprint(level, x0, x1, y0, y1, out);
    }

private:
    const LevelTexels& inner_;
};

}  // namespace

TEST_CASE("The sampler's tile windows over resident and absent tiles draw what the general path draws, with the same fallbacks") {
    const auto source = MakeMemoryPyramid(MipChain(Gradient(512, 256)), 32);
    const PyramidInfo& info = source->Info();
    // A scattered set (about two tiles in five below the coarse levels, which are whole).
    TileSetTexels::TileMap tiles;
    for (int l = 0; l < info.LevelCount(); ++l)
        for (int ty = 0; ty < info.TilesY(l); ++ty)
            for (int tx = 0; tx < info.TilesX(l); ++tx)
                if (l >= 4 || (tx * 7 + ty * 3 + l) % 5 < 2)
                    tiles.emplace(TileKey{l, tx, ty}, std::make_shared<const ImageRGBA>(source->ReadTile({l, tx, ty})));
    for (const char* text : {"lens=perspective,fov=8,yaw=10", "lens=perspective,fov=50,yaw=-30,pitch=20",
                             "lens=spherical,fov=360", "lens=fisheye,fov=200,pitch=-40"}) {
        CAPTURE(text);
        const View view = MakeView(text);
        for (const bool trilinear : {true, false}) {
            RasterRenderOptions options;
            options.trilinear = trilinear;
            const TileSetTexels windowed(info, tiles), general(info, tiles);
            ImageRGBA a, b;
            RenderRasterInto(windowed, kMapping, view, options, a);
            RenderRasterInto(OpaqueTexels(general), kMapping, view, options, b);
            CHECK(Identical(a, b));
            CHECK(windowed.FallbackCount() > 0);
            CHECK(windowed.FallbackCount() == general.FallbackCount());
            // Recording while drawing (the viewer's one pass) records what a recording pass does.
            TileRecorder drawn(info), recorded(info);
            ImageRGBA c, d;
            RenderRasterInto(RecordingTileTexels(windowed, drawn), kMapping, view, options, c);
            RenderRasterInto(recorded, kMapping, view, options, d);
            CHECK(Identical(a, c));
            CHECK(drawn.Touched() == recorded.Touched());
        }
    }
}
