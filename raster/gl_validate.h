// `softcam validate` (issue 7; RASTER_RULES R25-R27; docs/gpu-validation.md): one view drawn by
// the CPU rasterizer and by the GL path (raster/gl_renderer.h) from the same half-float levels,
// compared twice:
//  - into RGBA8 after a fixed exposure applied in the shader (and by the CPU the same way), with
//    R26: coverage exact, |Δ| <= 1 LSB on at least 99.5% of the channels, <= 3 LSB on every one;
//  - into RGBA32F, with the relative rule (core/image_compare.h), so that highlights above 1 and
//    shadows that 8 bits flatten are checked too.
// The every-channel bound of both has one principled exception, R26's CTS-style interval check:
// a channel beyond it passes when the device's value lies within the CPU's own values over the
// precision the GPU rules leave open: the texture coordinate moved by up to one sub-texel step
// (1/256 texel of the coarser level sampled) on each axis and the LOD by up to 8/256 (the device
// may derive per pixel where the CPU derives per quad, RASTER_RULES §2.5), widened by 1 LSB
// (RGBA8) or maxRelative (float). On HDR content a 1/256 change of a weight between texels of
// very different radiance moves the result by many LSB, and llvmpipe filters half-float textures
// with float weights where the CPU uses 8-bit ones; the interval check tells that apart from a
// real error (a wrong level, texel, coordinate or coverage), which lands outside every interval.
#pragma once

#include <cstdint>
#include <span>

#include "core/image_compare.h"
#include "core/input_mapping.h"
#include "core/mip.h"
#include "core/view.h"
#include "raster/gl_renderer.h"
#include "raster/mesh_renderer.h"

namespace softcam::gl {

struct ValidationOptions {
    /// 2^EV, applied to rgb in the shader (RGBA8 target) and by the CPU before quantising.
    float exposureScale = 1.0f;
    raster::RasterRenderOptions raster;  ///< the CPU side; the mesh options are shared with GL
    GlLod lod = GlLod::Shader;
    Tolerance rgba8;                     ///< R26 by default
    Tolerance linear = [] {
        Tolerance t;
        t.rule = ToleranceRule::kRelative;
        return t;
    }();
    bool intervalCheck = true;
};

struct TargetValidation {
    ImageRGBA cpu, gpu;  ///< RGBA8 target: code / 255; float target: the sampled radiance
    ImageComparison comparison;
    ToleranceVerdict verdict;
};

struct ViewValidation {
    size_t triangles = 0;
    TargetValidation rgba8, linear;
    bool Pass() const { return rgba8.verdict.pass && linear.verdict.pass; }
};

/// `softcam validate --sweep`'s views (ViewSpec strings): every lens at wide, normal and
/// zoomed-in fields of view, the output seam, a pole and the fisheye rim.
std::span<const char* const> SweepViews();

/// Validates one view. `halfLevels` is the chain both sides sample (MipChain::RoundedToHalf of
/// the input's chain), already uploaded to `renderer` with the mapping's wrap.
ViewValidation ValidateView(GlRenderer& renderer, const MipChain& halfLevels, const InputMapping& mapping,
                            const View& view, const ValidationOptions& options);

}  // namespace softcam::gl
