// The tone modes on real HDR panoramas, through the whole frame pipeline: render (raster), meter,
// tone, display (issue 5's "Done when").
#include <doctest/doctest.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/pyramid_builder.h"
#include "tests/test_util.h"
#include "tonemap/color_pipeline.h"
#include "tonemap/exposure.h"
#include "viewer/pipeline.h"

using namespace softcam;
using namespace softcam::tonemap;

namespace {

const char* const kPanoramas[] = {"city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset"};

struct Toned {
    ExposureStatistics stats;
    ToneParameters params;
    ImageRGBA frame;    ///< the tone stage's output
    ImageRGBA scene;    ///< the scene-referred frame
};

Toned RenderAndTone(Scene& scene, const ViewSpec& spec, ToneMode mode, int width = 320, int height = 180) {
    const View view = ResolveView(spec, width, height, scene.mapping.projection);
    Toned t;
    t.scene = RenderScene(scene, view, raster::RasterRenderOptions{});
    const LumaWeights luma = WorkingSpaceLuma(scene.primaries);
    t.stats = AnalyseHistograms(MeterFrame(scene, view, t.scene, luma));
    ToneSettings settings;
    settings.mode = mode;
    ExposureController controller(settings);
    t.params = controller.Update(t.stats, 0.0);
    t.frame = t.scene.Clone();
    ApplyTone(t.frame, t.params, luma);
    return t;
}

/// Display white, less the float rounding of recomputing a clipped pixel's luminance from its
/// colour (a pixel just below a mode top comes out at 0.99999, which is not clipped).
constexpr float kWhite = 1.0f - 1e-6f;

/// Pixels mapped to display white or beyond (toned luminance at 1).
int ClippedPixels(const ImageRGBA& toned, const LumaWeights& luma) {
    int clipped = 0;
    for (int y = 0; y < toned.Height(); ++y)
        for (int x = 0; x < toned.Width(); ++x) {
            const float* p = toned.Pixel(x, y);
            if (p[3] > 0 && Luminance(luma, p[0], p[1], p[2]) / p[3] >= kWhite) ++clipped;
        }
    return clipped;
}

ViewSpec Spec(double yaw, double pitch, double fov) {
    ViewSpec s;
    s.yaw = yaw, s.pitch = pitch, s.fov = fov;
    return s;
}

}  // namespace

TEST_CASE("compressive mode clips no more pixels than the linear mode on every HDR panorama, at a sweep of views") {
    int views = 0, fewer = 0;
    for (const char* name : kPanoramas) {
        Scene scene = LoadScene(test::SharedData(std::string("hdri/") + name + ".exr"), {});
        const LumaWeights luma = WorkingSpaceLuma(scene.primaries);
        for (double fov : {40.0, 100.0}) {
            for (double yaw = -180; yaw < 180; yaw += 45) {
                for (double pitch : {-20.0, 15.0}) {
                    const Toned linear = RenderAndTone(scene, Spec(yaw, pitch, fov), ToneMode::Auto);
                    const Toned compressive = RenderAndTone(scene, Spec(yaw, pitch, fov), ToneMode::Compressive);
                    REQUIRE_FALSE(linear.stats.empty);
                    const int l = ClippedPixels(linear.frame, luma), c = ClippedPixels(compressive.frame, luma);
                    INFO(name << " yaw " << yaw << " pitch " << pitch << " fov " << fov);
                    CHECK(c <= l);
                    ++views;
                    if (c < l) ++fewer;
                }
            }
        }
    }
    CHECK(views == 8 * 2 * 8 * 2);
    CHECK(fewer > views / 4);  // and it does keep highlights, not merely tie
}

TEST_CASE("compressive mode keeps the brightest mode unclipped when it lies within five octaves (the light bulb)") {
    // Views of each panorama; wherever the brightest mode's top lies within 2^5 of L_max0, no pixel
    // whose scene luminance is inside that mode may reach white.
    int framed = 0;
    for (const char* name : kPanoramas) {
        Scene scene = LoadScene(test::SharedData(std::string("hdri/") + name + ".exr"), {});
        const LumaWeights luma = WorkingSpaceLuma(scene.primaries);
        for (double yaw = -180; yaw < 180; yaw += 30) {
            for (double pitch : {-30.0, 0.0, 30.0}) {
                const Toned t = RenderAndTone(scene, Spec(yaw, pitch, 60), ToneMode::Compressive);
                if (t.stats.modes.empty()) continue;
                const HistogramMode& brightest = t.stats.modes.back();
                const double c = t.params.contrast, m = t.params.median;
                const double top = c * (std::exp2(brightest.highLog2) - m) + m;
                if (!(top > t.params.target.lMax0 && top <= 32 * t.params.target.lMax0)) continue;
                ++framed;
                INFO(name << " yaw " << yaw << " pitch " << pitch);
                CHECK(t.params.target.lWhiteRaw == doctest::Approx(top));
                const double low = std::exp2(brightest.lowLog2), high = std::exp2(brightest.highLog2);
                int inMode = 0, clipped = 0;
                for (int y = 0; y < t.scene.Height(); ++y)
                    for (int x = 0; x < t.scene.Width(); ++x) {
                        const float* s = t.scene.Pixel(x, y);
                        if (!(s[3] > 0)) continue;
                        const double l = Luminance(luma, s[0], s[1], s[2]) / s[3];
                        if (l < low || l >= high) continue;
                        ++inMode;
                        const float* p = t.frame.Pixel(x, y);
                        if (Luminance(luma, p[0], p[1], p[2]) / p[3] >= kWhite) ++clipped;
                    }
                CHECK(inMode > 0);
                CHECK(clipped == 0);
            }
        }
    }
    CHECK(framed >= 10);  // the sweep does find such views
}

TEST_CASE("NaN, +Inf, -Inf and negative radiance never produce NaN or garbage through the whole chain (D6)") {
    // A small panorama with one NaN, one +Inf, one -Inf and a negative texel, written with
    // OpenImageIO as float so that nothing on the way sanitises them before softcam's loader.
    const std::string path = test::FreshDir("nonfinite") + "/hostile.exr";
    const int w = 256, h = 128;
    std::vector<float> pixels(size_t(w) * h * 3, 0.25f);
    pixels[3 * (64 * w + 100) + 0] = NAN;
    pixels[3 * (64 * w + 101) + 1] = INFINITY;
    pixels[3 * (64 * w + 102) + 2] = -INFINITY;
    pixels[3 * (65 * w + 100) + 0] = -5.0f;
    pixels[3 * (65 * w + 101) + 1] = 1e30f;
    {
        auto out = OIIO::ImageOutput::create(path);
        REQUIRE(out);
        REQUIRE(out->open(path, OIIO::ImageSpec(w, h, 3, OIIO::TypeDesc::FLOAT)));
        REQUIRE(out->write_image(OIIO::TypeDesc::FLOAT, pixels.data()));
        out->close();
    }
    Scene scene = LoadScene(path, {});
    const ColorPipeline colour = ColorPipeline::Create(scene.primaries, DisplaySpec{});
    for (ToneMode mode : {ToneMode::Fixed, ToneMode::Auto, ToneMode::Compressive}) {
        for (double fov : {10.0, 90.0}) {
            // Looking at the hostile texels (u = 100 is longitude -39 degrees).
            const Toned t = RenderAndTone(scene, Spec(-39.4, 0, fov), mode, 64, 64);
            for (double v : {t.stats.median, t.stats.rangeMin, t.stats.rangeMax, t.params.finalScale, t.params.lWhite})
                CHECK(std::isfinite(v));
            for (int y = 0; y < 64; ++y)
                for (int x = 0; x < 64; ++x)
                    for (int c = 0; c < 4; ++c) {
                        CHECK(std::isfinite(t.scene.Pixel(x, y)[c]));
                        CHECK(std::isfinite(t.frame.Pixel(x, y)[c]));
                    }
            const PngImage png = colour.Encode(t.frame);
            for (uint16_t v : png.pixels) CHECK(v <= 255);
        }
    }
}

TEST_CASE("a tiled pyramid meters exactly as the same image held in memory (complete mode)") {
    const std::string source = test::SharedData("hdri/sunset.exr");
    const std::string pyramid = test::FreshDir("meter-pyramid") + "/sunset-pyramid.exr";
    BuildOptions build;
    build.halfFloat = false;
    build.compression = "zip";
    BuildExrPyramid(source, pyramid, build);
    Scene memory = LoadScene(source, {});
    Scene tiled = LoadScene(pyramid, {});
    REQUIRE(memory.mips);
    REQUIRE(tiled.cache);
    for (const ViewSpec& spec : {Spec(30, 10, 40), Spec(-170, -20, 120)}) {
        const View view = ResolveView(spec, 320, 180, Projection::Spherical);
        const ImageRGBA frame = RenderScene(memory, view, raster::RasterRenderOptions{});
        const LumaWeights luma = WorkingSpaceLuma(memory.primaries);
        const FrameHistograms a = MeterFrame(memory, view, frame, luma);
        const FrameHistograms b = MeterFrame(tiled, view, frame, luma);
        CHECK(a.plan.contextLevel == b.plan.contextLevel);
        CHECK_FALSE(a.context.Empty());
        CHECK(a.context == b.context);
        CHECK(a.gradient == b.gradient);
    }
}

TEST_CASE("the viewer's metering reads resident tiles only, and meters as complete mode once they are all in") {
    const std::string source = test::SharedData("hdri/sunset.exr");
    const std::string pyramid = test::FreshDir("meter-resident") + "/sunset-pyramid.exr";
    BuildOptions build;
    build.halfFloat = false;
    build.compression = "zip";
    build.tileSize = 64;  // many tiles, so that runs of samples cross tile edges
    BuildExrPyramid(source, pyramid, build);
    Scene memory = LoadScene(source, {});
    for (const ViewSpec& spec : {Spec(30, 10, 40), Spec(-170, -20, 120), Spec(175, 0, 60)}) {
        Scene tiled = LoadScene(pyramid, {});  // a cold cache for each view
        REQUIRE(tiled.cache);
        const View view = ResolveView(spec, 320, 180, Projection::Spherical);
        const ImageRGBA frame = RenderScene(memory, view, raster::RasterRenderOptions{});
        const LumaWeights luma = WorkingSpaceLuma(memory.primaries);
        // Cold: nothing resident but the pinned coarse levels the cache holds from the start;
        // it never loads or asks for a tile.
        const uint64_t loadsBefore = tiled.cache->Stats().loads;
        (void)MeterFrameResident(tiled, view, frame, luma);
        CHECK(tiled.cache->Stats().loads == loadsBefore);
        CHECK(tiled.cache->Stats().queued == 0);
        // Warm: complete mode loads what the metering reads; the resident metering then equals it.
        const FrameHistograms complete = MeterFrame(tiled, view, frame, luma);
        const FrameHistograms resident = MeterFrameResident(tiled, view, frame, luma);
        const FrameHistograms inMemory = MeterFrame(memory, view, frame, luma);
        CHECK_FALSE(complete.context.Empty());
        CHECK(resident.context == complete.context);
        CHECK(resident.gradient == complete.gradient);
        CHECK(resident.context == inMemory.context);
        CHECK(resident.gradient == inMemory.gradient);
        // Split around a rendering, as the viewer meters: the same histograms, tiled and in memory.
        for (Scene* scene : {&tiled, &memory}) {
            TexelMeterBeside beside(*scene, view, luma);
            const FrameHistograms split = beside.Finish(frame);
            CHECK(split.context == resident.context);
            CHECK(split.gradient == resident.gradient);
            CHECK(split.view == resident.view);
            CHECK(split.viewPlain == resident.viewPlain);
        }
        // The view histograms counted tile by tile as the frame is drawn (the bench's and the
        // viewer's in-memory frames): the same, for any thread count and tile size.
        for (int threads : {1, 2, 7}) {
            for (int tileSize : {16, 64}) {
                raster::RasterRenderOptions options;
                options.threads = threads;
                options.tileSize = tileSize;
                TexelMeterBeside beside(memory, view, luma);
                beside.CountViewWhileRendering(options, view.width, view.height);
                ImageRGBA drawn;
                raster::RenderRasterInto(MipChainTexels(*memory.mips), memory.mapping, view, options, drawn);
                // Cleared before Finish: the histograms must come from the tiles as they were
                // drawn, not from reading the frame again.
                for (int y = 0; y < drawn.Height(); ++y) std::fill_n(drawn.Row(y), 4 * size_t(drawn.Width()), 0.0f);
                const FrameHistograms counted = beside.Finish(drawn);
                CAPTURE(threads);
                CAPTURE(tileSize);
                CHECK(counted.view == resident.view);
                CHECK(counted.viewPlain == resident.viewPlain);
                CHECK(counted.context == resident.context);
            }
        }
    }
}

TEST_CASE("the viewer's metering names the tiles it lacked, and a progressive frame that also wants them brings them in") {
    const std::string source = test::SharedData("hdri/sunset.exr");
    const std::string pyramid = test::FreshDir("meter-wanted") + "/sunset-pyramid.exr";
    BuildOptions build;
    build.halfFloat = false;
    build.compression = "zip";
    build.tileSize = 64;
    BuildExrPyramid(source, pyramid, build);
    Scene memory = LoadScene(source, {});
    Scene tiled = LoadScene(pyramid, {});
    REQUIRE(tiled.cache);
    const View view = ResolveView(Spec(30, 10, 40), 320, 180, Projection::Spherical);
    const ImageRGBA frame = RenderScene(memory, view, raster::RasterRenderOptions{});
    const LumaWeights luma = WorkingSpaceLuma(memory.primaries);
    const uint64_t loadsBefore = tiled.cache->Stats().loads;
    std::vector<TileKey> missing;
    (void)MeterFrameResident(tiled, view, frame, luma, {}, &missing);
    REQUIRE_FALSE(missing.empty());  // cold: the context's tiles are not resident
    CHECK(tiled.cache->Stats().loads == loadsBefore);
    CHECK(tiled.cache->Stats().queued == 0);  // named, not asked for
    for (size_t i = 1; i < missing.size(); ++i) CHECK(missing[i - 1].level >= missing[i].level);  // coarsest first
    // The viewer's loop: each frame also wants what the last metering lacked.
    raster::ProgressiveFrame progressive;
    for (int round = 0; round < 20 && !(progressive.complete && missing.empty()); ++round) {
        progressive.alsoWanted = missing;
        raster::RenderRasterProgressiveInto(*tiled.cache, tiled.mapping, view, raster::RasterRenderOptions{}, progressive);
        tiled.cache->WaitIdle();
        (void)MeterFrameResident(tiled, view, frame, luma, {}, &missing);
    }
    CHECK(progressive.complete);
    CHECK(missing.empty());
    // Every tile in: the resident metering equals complete mode's and the in-memory image's.
    const FrameHistograms resident = MeterFrameResident(tiled, view, frame, luma, {}, &missing);
    {
        std::vector<TileKey> besideMissing = {TileKey{0, 0, 0}};  // cleared by the task
        TexelMeterBeside beside(tiled, view, luma, &besideMissing);
        CHECK(beside.Finish(frame).context == resident.context);
        CHECK(besideMissing.empty());
    }
    const FrameHistograms inMemory = MeterFrame(memory, view, frame, luma);
    CHECK(missing.empty());
    CHECK(resident.context == inMemory.context);
    CHECK(resident.gradient == inMemory.gradient);
}
