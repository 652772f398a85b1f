// Texture sampling for the rasterizer, as a GPU's texture unit does it (RASTER_RULES R10-R16;
// DECISIONS D4, D5; docs/rasterizer.md "Sampling"): the LOD from a quad's coarse derivatives with
// 8 fractional bits, level selection, texel addressing with 8-bit sub-texel weights, clamp or wrap
// per axis, and trilinear filtering of float (half-float-valued) texels.
//
// Texture coordinates arrive in fixed point (D4): level-0 texel coordinates in 1/256 units
// (texel i spans [256 i, 256 i + 256), its centre is 256 i + 128). Everything up to the filter
// weights is integer arithmetic, and the filter itself is a fixed sequence of float Sub, Mul and
// Add with weights that are exact multiples of 1/256, so the result is the same on every target.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "core/level_texels.h"
#include "raster/texel_addressing.h"

namespace softcam::raster {

/// D3D11.3 §7.18.16.1 / VK subTexelPrecisionBits = 8 and mipmapPrecisionBits = 8.
inline constexpr int kSubtexelBits = 8;
inline constexpr int kLodFractionBits = 8;
/// The LOD returned for a zero, subnormal or non-finite footprint: far below any magnification
/// threshold, and far from overflow when a bias is added.
inline constexpr int32_t kLodMinusInfinity = -(1 << 24);

/// A texture coordinate at level 0 in 1/256 texel units (D4).
struct FixedTexcoord {
    int64_t u = 0, v = 0;
    bool operator==(const FixedTexcoord&) const = default;
};

/// R11: lambda8 = floor(128 * log2(rho2) + 0.5), with rho2 = max(dudx^2 + dvdx^2, dudy^2 + dvdy^2)
/// formed in float with separate Mul and Add, derivatives in level-0 texels per pixel.
/// The rounding is exact (no log2 is evaluated): rho2's exponent gives the integer part and its
/// mantissa is compared with the 128 float thresholds 2^((k - 0.5)/128), k = 1..128, so the result
/// is the correctly rounded quantisation of the float rho2. Zero, subnormal, negative, Inf or NaN
/// rho2 -> kLodMinusInfinity (NaN/Inf cannot occur for finite derivatives below 2^63; rho2
/// overflows to Inf, and so gives kLodMinusInfinity, for derivatives of 2^64 and above).
int32_t LodFromDerivatives(float dudx, float dvdx, float dudy, float dvdy);
/// The same from rho2 itself.
int32_t LodFromRho2(float rho2);

/// R12: which levels a LOD selects. d = clamp(lambda8, 0, 256 q) with q = levelCount - 1;
/// fine = d >> 8, coarse = min(fine + 1, q), delta = d & 255 (the coarse level's weight in
/// 1/256). lambda8 <= 0 is magnification: level 0, delta 0 (the magnification filter is
/// bilinear too, so this is the same formula). `nearest` = (d + 128) >> 8, the Vulkan
/// "alternative" rounding, for bilinear-only sampling.
struct LevelSelection {
    int fine = 0, coarse = 0;
    int delta = 0;
    int nearest = 0;
};
LevelSelection SelectLevels(int32_t lambda8, int levelCount);

/// R10-R12 for `quads` quads at once (raster/lod.cpp, SIMD): quad q's offsets are qu[4q + p] and
/// qv[4q + p] for pixels P0..P3 (as FrameSampler::QuadBatch), its derivatives the exact integer
/// differences P1 - P0 and P2 - P0 times 2^(offsetLevel - 8) (level-0 texels); lambda8[q] =
/// LodFromDerivatives of them (unless lambda8 is null: only the selections are wanted, and
/// magnified quads skip the LOD) and selections[q] = SelectLevels(lambda8[q], levelCount), the same
/// bits on every Highway target. Returns false, with the outputs unspecified, where a difference
/// does not fit int32: the caller then uses the scalar functions.
bool QuadLods(const int32_t* qu, const int32_t* qv, size_t quads, int offsetLevel, int levelCount, int32_t* lambda8,
              LevelSelection* selections);
/// For tests: QuadLods' estimate y of 128 log2(m) + 0.5 for m in [1, 2) (the same float
/// operations as its kernel), the bound on its error that the kernel relies on, and the window w:
/// the kernel takes floor(y) only where floor(y - w) == floor(y + w) in float.
float LodThresholdEstimate(float m);
float LodThresholdEstimateError();
float LodThresholdEstimateWindow();

/// R13-R15 for one level: the level coordinate u_l = u_0 * W_l / W_0 (D5) rounded to 1/256 in
/// integers (round half up), minus the half texel: U = round(256 u_l) - 128; i0 = U >> 8 (floor),
/// alpha = U & 255 (the weight of i1 = i0 + 1); likewise v with the heights. Then wrap (u only,
/// when wrapU; true modulo) or clamp each of i0, i1, j0, j1 independently into the level.
/// Sizes are 1 to 2^24. Exact for every int64 coordinate when wrapping; a clamped coordinate is
/// first saturated to +-2^38 (2^30 texels, beyond every level), which keeps the products inside
/// int64 and changes no texel index, only alpha/beta between two copies of the edge texel.
struct TexelFootprint {
    int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
    int alpha = 0, beta = 0;  ///< 0..255
};
TexelFootprint AddressLevel(FixedTexcoord t, int levelWidth, int levelHeight, int width0, int height0,
                            bool wrapU);

/// R16, float path, built from one lerp L(a, b, t) = a + t (b - a) with t = k/256 an exact float
/// and each Sub, Mul and Add a separate float operation: bilinear
/// C = L(L(c00, c10, alpha/256), L(c01, c11, alpha/256), beta/256), trilinear
/// T = L(C_fine, C_coarse, delta/256) (C_coarse is not fetched when delta is 0, T = C_fine).
/// This form keeps D3D11.3 §7.18.16.3's invariants exactly for all finite texels below 2^127 in
/// magnitude: a constant texture returns that constant (-0 as +0), the result lies within
/// [min, max] of the fetched texels, and each lerp is monotonic in its weight. The 4-weight sum
/// ((w00 c00 + w10 c10) + w01 c01) + w11 c11 with w_ij = (256 - alpha or alpha)(256 - beta or
/// beta)/65536 does not: it changes a constant for 0.5% of (half-float constant, alpha, beta).
/// Premultiplied RGBA. The level sizes come from texels.Width/Height (the level's and level 0's);
/// the texels from one Footprint call per level.
std::array<float, 4> SampleBilinearFixed(const LevelTexels& texels, int level, FixedTexcoord t, bool wrapU);
std::array<float, 4> SampleTrilinearFixed(const LevelTexels& texels, const LevelSelection& levels,
                                          FixedTexcoord t, bool wrapU);

/// The levels of an in-memory mip chain as plain arrays: the same filter as through LevelTexels
/// (one template, so the same bits) without a virtual call per fetch. The rasterizer's fast path.
class DirectLevels {
public:
    static constexpr int kMaxLevels = 40;
    /// The chain's levels when `texels` is a MipChainTexels; nullopt otherwise.
    static std::optional<DirectLevels> From(const LevelTexels& texels);

    int LevelCount() const { return count_; }
    int Width(int level) const { return levels_[size_t(level)].width; }
    int Height(int level) const { return levels_[size_t(level)].height; }
    /// The level's RGBA texels, rows of Width(level) texels.
    const float* Data(int level) const { return levels_[size_t(level)].data; }
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
        const Level& l = levels_[size_t(level)];
        const size_t row0 = size_t(y0) * size_t(l.width), row1 = size_t(y1) * size_t(l.width);
        out[0] = l.data + 4 * (row0 + size_t(x0));
        out[1] = l.data + 4 * (row0 + size_t(x1));
        out[2] = l.data + 4 * (row1 + size_t(x0));
        out[3] = l.data + 4 * (row1 + size_t(x1));
    }

private:
    struct Level {
        const float* data = nullptr;
        int width = 0, height = 0;
    };
    std::array<Level, kMaxLevels> levels_{};
    int count_ = 0;
};
std::array<float, 4> SampleBilinearFixed(const DirectLevels& texels, int level, FixedTexcoord t, bool wrapU);
std::array<float, 4> SampleTrilinearFixed(const DirectLevels& texels, const LevelSelection& levels,
                                          FixedTexcoord t, bool wrapU);


/// Where a batch's covered pixels go (FrameSampler::QuadBatch, QuadFilterRun): quad q's pixel Pp
/// (P0 (x, y), P1 (x+1, y), P2 (x, y+1), P3 (x+1, y+1)) is the RGBA at frame + rowFloats (y[q] +
/// (p >> 1)) + 4 (x[q] + (p & 1)). Only covered pixels are written; a helper beyond an odd frame
/// edge names no pixel of the frame, and its address is never formed as a pointer.
struct QuadPixels {
    float* frame = nullptr;
    size_t rowFloats = 0;  ///< 4 x the frame's width
    const int32_t* x = nullptr;
    const int32_t* y = nullptr;
    /// One past the frame's last float: no store may reach beyond it, not even masked off (the
    /// quad filter's row stores span two pixels; an AVX-512 masked store faulted on this
    /// machine's CPU where its masked-off lanes lay on an unmapped page). Null: unknown, every
    /// pixel stored on its own.
    const float* end = nullptr;
    /// The same pixels for the quads from q on.
    QuadPixels From(size_t q) const { return {frame, rowFloats, x + q, y + q, end}; }
};

/// The rasterizer's per-quad sampler for one frame: exactly SampleTrilinearFixed's and
/// SampleBilinearFixed's arithmetic (the same inline code, so the same bits; tested), with what
/// the per-pixel path would otherwise redo worked out once per frame: each level's size and
/// whether it is level 0 scaled by a power of two (then R13's rounded division is a shift), and,
/// for an in-memory chain, the texel arrays themselves (no virtual call per fetch). Results are
/// written straight to the destination pixels (four floats returned by value cost a
/// store-forwarding stall per pixel on x86-64). Holds a reference: `texels` must outlive it.
class FrameSampler {
public:
    FrameSampler(const LevelTexels& texels, bool wrapU, bool trilinear);

    struct QuadLod {
        int32_t lambda8 = 0;
        LevelSelection levels;
    };
    /// The quads of one triangle (in one tile), as the rasterizer shades them.
    struct QuadBatch {
        int64_t originU = 0, originV = 0;  ///< the triangle's origin (D4), 1/256 level-0 texels
        int offsetLevel = 0;               ///< offsets are in units of 2^offsetLevel / 256 texels
        /// Per quad, pixels P0..P3: the offsets from InterpolateTexcoords, 4 * quads of them,
        /// followed by kAddressBlock more readable elements, best zeros (texel_addressing.h).
        const int32_t* qu = nullptr;
        const int32_t* qv = nullptr;
        const uint8_t* masks = nullptr;  ///< per quad: bit p set when Pp is covered
        QuadPixels out;                  ///< where each quad's covered pixels go
        size_t quads = 0;
    };
    /// Every quad of the batch (R10-R16): its LOD from R10's coarse derivatives (the offset
    /// differences P1 - P0 and P2 - P0, scaled to level-0 texels), its one level selection, and
    /// each covered pixel p sampled at t[p] = origin + (offset[p] << offsetLevel): trilinear from
    /// the selection's fine and coarse levels, or bilinear from its nearest level, exactly as
    /// SampleTrilinearFixed / SampleBilinearFixed (the same bits; tested), premultiplied RGBA to
    /// its pixel pointer. Runs of quads that share a level are addressed by the SIMD kernel
    /// (texel_addressing.h) where it applies, the rest by AddressLevel's code. lods, if not null,
    /// receives each quad's LOD and selection.
    void SampleQuads(const QuadBatch& batch, QuadLod* lods = nullptr) const;

private:
    struct Level {
        int width = 0, height = 0;
        int shiftU = -1, shiftV = -1;  ///< PowerOfTwoShift of each axis against level 0
    };
    const LevelTexels& texels_;
    const std::optional<DirectLevels> direct_;  ///< the arrays of an in-memory chain
    const TileSetTexels* tiles_;                ///< a tile set's grids, read inline; or null
    const TileRecorder* recorder_;              ///< a recording pass, recorded inline; or null
    std::vector<Level> levels_;
    int count_ = 0;
    bool wrapU_, trilinear_;
    /// The dispatched target filters an in-memory chain's quads four pixels a vector
    /// (FilterQuads, raster/quad_filter.h), as it was when the sampler was made (FilterQuads
    /// declines, and the per-pixel loop runs, should a test have changed the target since).
    bool quadFilter_;
};

}  // namespace softcam::raster
