#include "raster/gl_validate.h"

#include <algorithm>
#include <cmath>

#include "raster/texture_sampler.h"

namespace softcam::gl {

namespace {

// The LOD window of the interval check, in 1/256: 2^-5 of a level either side (Vulkan core asks
// for mipmapPrecisionBits >= 4), walked in steps of 2/256. A device may take derivatives per
// pixel (fine) where the CPU takes them per quad: at fov 150 in perspective the two LODs differ
// by up to 6/256 on llvmpipe (tests/gl/gl_renderer_test.cpp).
constexpr int kLodSlack = 8, kLodStep = 2;

// The CPU's values for pixel (x, y) over the precision the GPU rules leave open (gl_validate.h),
// channel by channel: [lo, hi].
struct Interval {
    std::array<float, 4> lo, hi;
};

Interval CpuInterval(const MipChainTexels& texels, int levelCount, bool wrapU, const raster::RasterDebug& debug, int x,
                     int y) {
    const float* uv = debug.uv.Pixel(x, y);
    const float* lod = debug.lod.Pixel(x, y);
    // The debug buffers hold exact multiples of 1/256 (level-0 texels) and the LOD in 1/256.
    const int64_t u = std::llround(double(uv[0]) * 256.0), v = std::llround(double(uv[1]) * 256.0);
    const int32_t lambda8 = int32_t(std::lround(double(lod[0]) * 256.0));
    Interval out;
    out.lo.fill(std::numeric_limits<float>::infinity());
    out.hi.fill(-std::numeric_limits<float>::infinity());
    for (int dl = -kLodSlack; dl <= kLodSlack; dl += kLodStep) {
        const raster::LevelSelection levels = raster::SelectLevels(lambda8 + dl, levelCount);
        // Every 1/256 position of the fine level within one sub-texel step of the coarser
        // level (two of the fine level's): a filtered value is not monotonic in the coordinate
        // (a dark texel between bright ones), so its extremes can lie inside the range.
        const int64_t unit = int64_t(1) << levels.fine;
        for (int du = -2; du <= 2; ++du) {
            for (int dv = -2; dv <= 2; ++dv) {
                const std::array<float, 4> s =
                    raster::SampleTrilinearFixed(texels, levels, {u + du * unit, v + dv * unit}, wrapU);
                for (int c = 0; c < 4; ++c) out.lo[c] = std::min(out.lo[c], s[c]), out.hi[c] = std::max(out.hi[c], s[c]);
            }
        }
    }
    return out;
}

// SweepViews().
const char* const kSweep[] = {
    "lens=perspective,fov=70,yaw=20,pitch=10",  "lens=perspective,fov=150,yaw=-60,pitch=-35",
    "lens=perspective,fov=8,yaw=130,pitch=-5",  "lens=auto,fov=100,yaw=100,pitch=20",
    "lens=auto,fov=200,yaw=0,pitch=0",          "lens=cylindrical,fov=250,yaw=45,pitch=5",
    "lens=cylindrical,fov=40,yaw=-120,pitch=0", "lens=spherical,fov=360,yaw=0,pitch=0",
    "lens=spherical,fov=300,yaw=170,pitch=30",  "lens=fisheye,fov=220,yaw=-30,pitch=60",
    "lens=fisheye,fov=180,yaw=90,pitch=-89",
};

}  // namespace

std::span<const char* const> SweepViews() { return kSweep; }

ViewValidation ValidateView(GlRenderer& renderer, const MipChain& halfLevels, const InputMapping& mapping,
                            const View& view, const ValidationOptions& options) {
    ViewValidation result;
    const raster::SnappedMesh mesh = raster::BuildSnappedMesh(mapping, view, options.raster);
    result.triangles = mesh.triangles.size();

    raster::RasterDebug debug;
    debug.wanted = true;
    raster::RasterRenderOptions cpuOptions = options.raster;
    cpuOptions.debug = &debug;
    ImageRGBA cpu = raster::RenderRaster(halfLevels, mapping, view, cpuOptions);

    GlDrawOptions draw;
    draw.lod = options.lod;
    draw.trilinear = options.raster.trilinear;
    draw.background = options.raster.background;
    draw.exposureScale = options.exposureScale;
    draw.target = GlTarget::Rgba8;
    result.rgba8.gpu = renderer.Draw(mesh, view.width, view.height, draw);
    result.rgba8.cpu = QuantizeLikeRgba8Target(cpu, options.exposureScale);
    draw.target = GlTarget::Rgba32F;
    draw.exposureScale = 1.0f;
    result.linear.gpu = renderer.Draw(mesh, view.width, view.height, draw);
    result.linear.cpu = std::move(cpu);

    const MipChainTexels texels(halfLevels);
    const bool wrapU = mapping.WrapU();
    const auto excuse = [&](const ImageRGBA& gpu, bool rgba8) -> ChannelExcuse {
        if (!options.intervalCheck || !options.raster.trilinear) return {};
        // The three colour channels of a pixel share its interval: computed once per pixel.
        return [&, rgba8, frame = &gpu, lastX = -1, lastY = -1, in = Interval{}](int x, int y, int c) mutable {
            if (x != lastX || y != lastY) {
                in = CpuInterval(texels, halfLevels.LevelCount(), wrapU, debug, x, y);
                lastX = x, lastY = y;
            }
            const double g = frame->Pixel(x, y)[c];
            if (rgba8) {
                const int gCode = Rgba8Code(float(g));
                return gCode >= Rgba8Code(in.lo[c] * options.exposureScale) - 1 &&
                       gCode <= Rgba8Code(in.hi[c] * options.exposureScale) + 1;
            }
            const double slack = options.linear.maxRelative;
            return g >= double(in.lo[c]) - slack * std::fabs(double(in.lo[c])) - options.linear.relativeFloor * slack &&
                   g <= double(in.hi[c]) + slack * std::fabs(double(in.hi[c])) + options.linear.relativeFloor * slack;
        };
    };
    for (TargetValidation* t : {&result.rgba8, &result.linear}) {
        const bool rgba8 = t == &result.rgba8;
        t->comparison = CompareImages(t->cpu, t->gpu);
        t->verdict = CheckTolerance(t->cpu, t->gpu, t->comparison, rgba8 ? options.rgba8 : options.linear,
                                    excuse(t->gpu, rgba8));
    }
    return result;
}

}  // namespace softcam::gl
