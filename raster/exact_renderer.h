// The exact reference renderer (ALGORITHMS §3.6, path A): the oracle the rasterizer is measured
// against, and `softcam render --renderer exact`.
//
// For every output pixel: lens inverse -> camera direction -> world direction -> input texel
// coordinates, all in double; a pyramid level from the pixel's footprint; bilinear or trilinear
// filtering of the mip chain with wrap in u for 360-degree inputs and clamp otherwise; background
// (alpha 0) where the lens shows no ray or the ray leaves the input's extent. docs/exact-renderer.md
// defines the footprint, LOD and filter precisely so that other renderers can match it.
//
// Deterministic (D1): each pixel is computed on its own from the same inputs in a fixed order, so
// the result is bit-identical for any thread count; every task runs under ScopedFpEnvironment.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "core/image.h"
#include "core/input_mapping.h"
#include "core/level_texels.h"
#include "core/mip.h"
#include "core/tile_cache.h"
#include "core/view.h"
#include "raster/residency.h"

namespace softcam::raster {

/// How the exact renderer measures a pixel's footprint (DECISIONS D13).
enum class FootprintPolicy {
    /// Per-pixel analytic footprint: the Jacobian of the texel coordinates by central differences
    /// at +-1/64 pixel, rho = max(|d(u,v)/dx|, |d(u,v)/dy|), lambda = log2(rho), unquantised.
    Ideal,
    /// The rasterizer's rule: one LOD per 2x2 quad aligned to even pixel coordinates, from the
    /// coarse differences u(P1) - u(P0) and u(P2) - u(P0) of the exact texel coordinates, with
    /// rho^2 = max(dx^2, dy^2), lambda = log2(rho^2) / 2 quantised to 1/256 (RASTER_RULES R10-R12).
    Gpu,
};
std::string ToString(FootprintPolicy p);
std::optional<FootprintPolicy> ParseFootprintPolicy(const std::string& name);

struct ExactOptions {
    FootprintPolicy footprint = FootprintPolicy::Gpu;
    /// Trilinear (between the two levels around lambda) or bilinear on the nearest level.
    bool trilinear = true;
    /// Colour where nothing is seen: alpha is always 0 there.
    std::array<float, 3> background = {0, 0, 0};
    /// Worker threads; 0 = oneTBB's default (all cores).
    int threads = 0;
};

/// Renders the view. `source` is the input's mip chain (level 0 = the input, D5 floor chain) and
/// `mapping` its parameterisation (level-0 size equal to source's). Output: premultiplied linear
/// RGBA in the input's colour space, view.width x view.height.
ImageRGBA RenderExact(const MipChain& source, const InputMapping& mapping, const View& view,
                      const ExactOptions& options = {});
/// The same over any LevelTexels (a tile set from the cache, a recorder): identical filter code,
/// so a pyramid gives the same bits as the same levels held whole.
ImageRGBA RenderExact(const LevelTexels& source, const InputMapping& mapping, const View& view,
                      const ExactOptions& options = {});

/// Complete mode (D1) over a tile pyramid: a first pass records every tile the frame samples,
/// the cache loads them all, then the frame renders from exactly that resident set. The output
/// is the same as RenderExact over the same levels held whole. `fallbacks` (optional) receives how
/// many texel fetches came from a coarser level because a tile failed.
ImageRGBA RenderExactComplete(TileCache& cache, const InputMapping& mapping, const View& view,
                              const ExactOptions& options = {}, size_t* fallbacks = nullptr);

/// Progressive mode: renders from the resident tiles, a missing tile sampled from its finest
/// resident ancestor, and asks the cache (Request, asynchronous) for what the frame lacks: the
/// missing tiles' ancestors (coarsest first), then the missing visible tiles, then a prefetch
/// ring around the view. Never waits for a tile.
ProgressiveFrame RenderExactProgressive(TileCache& cache, const InputMapping& mapping, const View& view,
                                        const ExactOptions& options = {});

/// Bilinear filter of mip level `level` at level-0 texel coordinates (u0, v0): u_l = u0 W_l / W_0
/// (D5), texel centres at +0.5, wrap in u when wrapU, clamp otherwise. Double weights.
std::array<double, 4> SampleBilinear(const LevelTexels& source, int level, double u0, double v0, bool wrapU);
std::array<double, 4> SampleBilinear(const MipChain& source, int level, double u0, double v0, bool wrapU);
/// Trilinear filter at a continuous LOD (clamped to [0, levels - 1]).
std::array<double, 4> SampleTrilinear(const LevelTexels& source, double lod, double u0, double v0, bool wrapU);
std::array<double, 4> SampleTrilinear(const MipChain& source, double lod, double u0, double v0, bool wrapU);

/// The Gpu policy's LOD for a quad from its coarse differences (level-0 texels per pixel), in
/// 1/256 units (lambda8 of RASTER_RULES R11, unclamped; a zero footprint gives INT32_MIN / 2).
int QuantizedLod(double dudx, double dvdx, double dudy, double dvdy);

}  // namespace softcam::raster
