// The texture unit's arithmetic (RASTER_RULES R11-R16, DECISIONS D4, D5). Everything that
// decides which texels are read and with what weight is integer arithmetic; the filter is a fixed
// sequence of IEEE float Sub, Mul and Add (the project builds with -ffp-contract=off), so every
// build, target and thread count gives the same bits (D1). These functions run per pixel: no
// allocation, no libm, and no virtual call besides the LevelTexels geometry and Footprint.
#include "raster/texture_sampler.h"

#include "raster/quad_filter.h"
#include "raster/scratch.h"

#include "core/mip.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

namespace softcam::raster {
namespace {

// |coordinate| bound, in 1/256 texel units, for the axes that clamp. 2^38 units are 2^30 texels,
// 64 times the largest level (2^24), so every texel index it produces clamps to the same edge
// texel as the unbounded coordinate would (only alpha/beta, which then weigh two copies of that
// texel, can differ). It keeps u * levelWidth + width0 / 2 < 2^62 + 2^23 inside int64.
constexpr int64_t kClampCoordLimit = int64_t{1} << 38;

// round_half_up(c * sizeL / size0) for any int64 c with |c| * sizeL < 2^62, given
// shift = PowerOfTwoShift(sizeL, size0):
// floor((2 c sizeL + size0) / (2 size0)) = floor((c sizeL + floor(size0 / 2)) / size0), which
// holds for odd size0 too (the fraction of (c sizeL + (size0 - 1)/2) / size0 is at most
// (size0 - 1)/size0, so the missing 1/(2 size0) never carries).
inline int64_t ScaleToLevel(int64_t c, int sizeL, int size0, int shift) {
    if (shift == 0) return c;  // level 0, and levels of a pyramid that does not shrink an axis
    // size0 = sizeL 2^s (every level of a power-of-two chain): the same floor as below, without
    // the division, since floor((c sizeL + sizeL 2^(s-1)) / (sizeL 2^s)) = (c + 2^(s-1)) >> s.
    if (shift > 0) return (c + (int64_t{1} << (shift - 1))) >> shift;
    const int64_t n = c * sizeL + (size0 >> 1);
    int64_t q = n / size0;  // truncates towards zero; step down to the floor for negative n
    if (n % size0 < 0) --q;
    return q;
}

inline int ClampIndex(int64_t i, int size) {
    return static_cast<int>(std::clamp<int64_t>(i, 0, size - 1));
}

// The sampler's hot path, inlined into the filter: an out-of-line call per level per pixel was a
// large share of a sample.
inline __attribute__((always_inline)) TexelFootprint AddressLevelInline(FixedTexcoord t, int levelWidth,
                                                                         int levelHeight, int width0, int height0,
                                                                         bool wrapU, int shiftU, int shiftV) {
    int64_t u = t.u;
    if (wrapU) {
        // Shifting u by one level-0 period 256 W0 shifts the level-l coordinate by exactly
        // 256 W_l (an integer, so the rounding commutes), i.e. i0 and i1 by W_l: reducing u into
        // [0, 256 W0) first is exact for every int64 u and bounds what follows.
        const int64_t period = int64_t{256} * width0;
        if (u < 0 || u >= period) {
            u %= period;
            if (u < 0) u += period;
        }
    } else {
        u = std::clamp(u, -kClampCoordLimit, kClampCoordLimit);
    }
    const int64_t v = std::clamp(t.v, -kClampCoordLimit, kClampCoordLimit);

    // R13: U = round(256 u_l) - 128 with u_l = u_0 W_l / W_0 (D5); i0 = floor(U / 256).
    const int64_t U = ScaleToLevel(u, levelWidth, width0, shiftU) - 128;
    const int64_t V = ScaleToLevel(v, levelHeight, height0, shiftV) - 128;
    const int64_t i0 = U >> kSubtexelBits;  // arithmetic shift: floor, C++20
    const int64_t j0 = V >> kSubtexelBits;

    TexelFootprint f;
    f.alpha = static_cast<int>(U & 255);
    f.beta = static_cast<int>(V & 255);
    if (wrapU) {
        // With u in [0, 256 W0): U_l in [0, 256 W_l], so i0 in [-1, W_l - 1] and i1 in [0, W_l].
        const int64_t i1 = i0 + 1;
        f.i0 = static_cast<int>(i0 < 0 ? i0 + levelWidth : i0);
        f.i1 = static_cast<int>(i1 >= levelWidth ? i1 - levelWidth : i1);
    } else {
        f.i0 = ClampIndex(i0, levelWidth);  // R15: each index on its own
        f.i1 = ClampIndex(i0 + 1, levelWidth);
    }
    f.j0 = ClampIndex(j0, levelHeight);
    f.j1 = ClampIndex(j0 + 1, levelHeight);
    return f;
}

// Four floats, one texel's RGBA, as one SSE register: GCC's vector extension compiles each
// operation below to one lane-wise IEEE Sub, Mul or Add (no contraction: -ffp-contract=off), the
// same operations in the same order as the scalar Lerp per channel, so the same bits; written out
// because the compiler does not vectorise the four-channel loop by itself.
typedef float Rgba __attribute__((vector_size(16)));

inline Rgba LoadRgba(const float* p) {
    Rgba v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
inline void StoreRgba(float* p, Rgba v) { std::memcpy(p, &v, sizeof v); }

// R16 float path, per channel: a + t (b - a) with t = k/256 exact. Unlike (1 - t) a + t b it
// returns a exactly when a == b (so a constant texture stays constant, D3D11.3 §7.18.16.3), it is
// monotonic in t (a composition of monotonic roundings with b - a fixed), and since t <= 255/256
// it never leaves [min(a, b), max(a, b)].
inline Rgba Lerp(Rgba a, Rgba b, float t) {
    const Rgba d = b - a;
    const Rgba td = t * d;
    return a + td;
}

// R16's bilinear filter of the texels (x0,y0), (x1,y0), (x0,y1), (x1,y1) with weights in 1/256.
// a = alpha / 256 and b = beta / 256, as floats (exact).
inline __attribute__((always_inline)) Rgba BilinearTexelsWeighted(const float* c00, const float* c10, const float* c01,
                                                                  const float* c11, float a, float b) {
    const Rgba row0 = Lerp(LoadRgba(c00), LoadRgba(c10), a);
    const Rgba row1 = Lerp(LoadRgba(c01), LoadRgba(c11), a);
    return Lerp(row0, row1, b);
}
inline __attribute__((always_inline)) Rgba BilinearTexels(const float* c00, const float* c10, const float* c01,
                                                          const float* c11, int alpha, int beta) {
    constexpr float kStep = 1.0f / 256.0f;
    // exact: alpha, beta < 2^8 (AddressTexelOffsets forms the same floats)
    return BilinearTexelsWeighted(c00, c10, c01, c11, static_cast<float>(alpha) * kStep,
                                  static_cast<float>(beta) * kStep);
}

// R16's bilinear filter of one level; `texels` is anything with Footprint.
template <class Texels>
inline __attribute__((always_inline)) Rgba BilinearRgba(const Texels& texels, int level, const TexelFootprint& f) {
    const float* p[4];
    texels.Footprint(level, f.i0, f.i1, f.j0, f.j1, p);
    return BilinearTexels(p[0], p[1], p[2], p[3], f.alpha, f.beta);
}

template <class Texels>
inline __attribute__((always_inline)) void BilinearInto(const Texels& texels, int level, const TexelFootprint& f,
                                                         float* dst) {
    StoreRgba(dst, BilinearRgba(texels, level, f));
}

// R16's last step: dst = L(fine, coarse, delta / 256).
inline void LerpLevelsInto(const float* fine, const float* coarse, int delta, float* dst) {
    StoreRgba(dst, Lerp(LoadRgba(fine), LoadRgba(coarse), static_cast<float>(delta) * (1.0f / 256.0f)));
}

template <class Texels>
std::array<float, 4> Bilinear(const Texels& texels, int level, FixedTexcoord t, bool wrapU, int width0,
                              int height0) {
    const int w = texels.Width(level), h = texels.Height(level);
    const TexelFootprint f =
        AddressLevelInline(t, w, h, width0, height0, wrapU, PowerOfTwoShift(w, width0), PowerOfTwoShift(h, height0));
    std::array<float, 4> c;
    BilinearInto(texels, level, f, c.data());
    return c;
}

}  // namespace

TexelFootprint AddressLevel(FixedTexcoord t, int levelWidth, int levelHeight, int width0, int height0,
                            bool wrapU) {
    return AddressLevelInline(t, levelWidth, levelHeight, width0, height0, wrapU, PowerOfTwoShift(levelWidth, width0),
                              PowerOfTwoShift(levelHeight, height0));
}

std::array<float, 4> SampleBilinearFixed(const LevelTexels& texels, int level, FixedTexcoord t, bool wrapU) {
    return Bilinear(texels, level, t, wrapU, texels.Width(0), texels.Height(0));
}

namespace {

template <class Texels>
std::array<float, 4> Trilinear(const Texels& texels, const LevelSelection& levels, FixedTexcoord t, bool wrapU) {
    const int width0 = texels.Width(0), height0 = texels.Height(0);
    const std::array<float, 4> fine = Bilinear(texels, levels.fine, t, wrapU, width0, height0);
    if (levels.delta == 0) return fine;  // every magnified pixel and every exact level: one fetch
    const std::array<float, 4> coarse = Bilinear(texels, levels.coarse, t, wrapU, width0, height0);
    std::array<float, 4> c;
    LerpLevelsInto(fine.data(), coarse.data(), levels.delta, c.data());
    return c;
}

}  // namespace

std::array<float, 4> SampleTrilinearFixed(const LevelTexels& texels, const LevelSelection& levels,
                                          FixedTexcoord t, bool wrapU) {
    return Trilinear(texels, levels, t, wrapU);
}

std::optional<DirectLevels> DirectLevels::From(const LevelTexels& texels) {
    const auto* chain = dynamic_cast<const MipChainTexels*>(&texels);
    if (!chain || chain->LevelCount() > kMaxLevels) return std::nullopt;
    DirectLevels d;
    d.count_ = chain->LevelCount();
    for (int l = 0; l < d.count_; ++l) {
        const ImageRGBA& level = chain->Chain().Level(l);
        d.levels_[size_t(l)] = {level.Data(), level.Width(), level.Height()};
    }
    return d;
}

std::array<float, 4> SampleBilinearFixed(const DirectLevels& texels, int level, FixedTexcoord t, bool wrapU) {
    return Bilinear(texels, level, t, wrapU, texels.Width(0), texels.Height(0));
}

std::array<float, 4> SampleTrilinearFixed(const DirectLevels& texels, const LevelSelection& levels,
                                          FixedTexcoord t, bool wrapU) {
    return Trilinear(texels, levels, t, wrapU);
}

namespace {

const TileSetTexels* TileSetOf(const LevelTexels& texels) {
    if (const auto* recording = dynamic_cast<const RecordingTileTexels*>(&texels)) return &recording->Tiles();
    return dynamic_cast<const TileSetTexels*>(&texels);
}

const TileRecorder* RecorderOf(const LevelTexels& texels) {
    if (const auto* recording = dynamic_cast<const RecordingTileTexels*>(&texels)) return &recording->Recorder();
    return dynamic_cast<const TileRecorder*>(&texels);
}

}  // namespace

FrameSampler::FrameSampler(const LevelTexels& texels, bool wrapU, bool trilinear)
    : texels_(texels),
      direct_(DirectLevels::From(texels)),
      tiles_(TileSetOf(texels)),
      recorder_(RecorderOf(texels)),
      count_(texels.LevelCount()),
      wrapU_(wrapU),
      trilinear_(trilinear),
      quadFilter_(QuadFilterAvailable()) {
    levels_.resize(size_t(std::max(count_, 0)));
    const int width0 = count_ > 0 ? texels.Width(0) : 0, height0 = count_ > 0 ? texels.Height(0) : 0;
    for (int l = 0; l < count_; ++l) {
        Level& level = levels_[size_t(l)];
        level.width = texels.Width(l);
        level.height = texels.Height(l);
        level.shiftU = PowerOfTwoShift(level.width, width0);
        level.shiftV = PowerOfTwoShift(level.height, height0);
    }
}

namespace {

constexpr float kBlackTexel[4] = {0, 0, 0, 0};

// Footprint over the in-memory arrays when there are any; over a tile set's grid, inline, when
// the four texels share a resident tile; else through the LevelTexels (a virtual call).
struct SamplerTexels {
    const LevelTexels& texels;
    const std::optional<DirectLevels>& direct;
    const TileSetTexels* tiles;
    const TileRecorder* recorder;
    // Inlined into the general loop of SampleQuads (GCC kept it out of line).
    __attribute__((always_inline)) void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const {
        if (direct) return direct->Footprint(level, x0, x1, y0, y1, out);
        if (recorder) recorder->RecordFootprint(level, x0, x1, y0, y1);
        if (tiles) {
            // Straddling tiles or absent (an ancestor): texel by texel.
            if (!tiles->FootprintInOneTile(level, x0, x1, y0, y1, out))
                tiles->FootprintTexelByTexel(level, x0, x1, y0, y1, out);
            return;
        }
        if (recorder) {
            for (int k = 0; k < 4; ++k) out[k] = kBlackTexel;
            return;
        }
        texels.Footprint(level, x0, x1, y0, y1, out);
    }
};

// The four texels of a footprint from a window (TileSetTexels::TileWindow, FallbackWindow).
template <class Window>
inline __attribute__((always_inline)) void WindowFootprint(const Window& window, int x0, int x1, int y0, int y1,
                                                            const float* out[4]) {
    out[0] = window.Texel(x0, y0);
    out[1] = window.Texel(x1, y0);
    out[2] = window.Texel(x0, y1);
    out[3] = window.Texel(x1, y1);
}

// A tile set's footprints in SampleQuads' tight loops: a footprint usually lies in the tile its
// level read last (already looked up and recorded), or, while tiles stream in, in the absent tile
// whose ancestor window its level found last; only the others are looked up (and recorded, in a
// pass that records too). The same pointers as SamplerTexels::Footprint. A run reads levels l and
// l + 1, so one window of each kind per level parity suffices. Fetches through an ancestor window
// are counted as the tile set's fallbacks when this goes out of scope.
class TileSetFootprints {
public:
    TileSetFootprints(const TileSetTexels& tiles, const TileRecorder* recorder) : tiles_(tiles), recorder_(recorder) {}
    ~TileSetFootprints() { tiles_.AddFallbacks(fallbacks_); }
    TileSetFootprints(const TileSetFootprints&) = delete;
    TileSetFootprints& operator=(const TileSetFootprints&) = delete;

    // The hit paths inline, the lookups out of line: inlining those too made the tight loops'
    // fetch a call (perf: 9% of a streaming session in the out-of-line fetch).
    // A helper pixel's footprint (`covered` false; the tight loops filter helpers too, and throw
    // the result away) is read where one of the windows holds it, neither looked up nor recorded
    // nor counted as fallbacks, and is black otherwise: helpers must not change which tiles a
    // frame asks for, nor its counts.
    __attribute__((always_inline)) void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4],
                                                  bool covered) {
        const Resident& resident = resident_[level & 1];
        if (resident.level == level && resident.window.Contains(x0, y0) && resident.window.Contains(x1, y1)) {
            return WindowFootprint(resident.window, x0, x1, y0, y1, out);
        }
        const Absent& absent = absent_[level & 1];
        if (absent.level == level && absent.window.absent.Contains(x0, y0) && absent.window.absent.Contains(x1, y1)) {
            WindowFootprint(absent.window, x0, x1, y0, y1, out);
            fallbacks_ += covered ? 4 : 0;  // four texels read through an ancestor's window
            return;
        }
        if (covered) return LookUp(level, x0, x1, y0, y1, out);
        for (int k = 0; k < 4; ++k) out[k] = kBlackTexel;
    }
    /// Texel (x, y) where it lies in the tile the level read last, else null (for prefetching:
    /// looking each tile up there would cost as much as the fetch saves).
    const float* LastTileTexel(int level, int x, int y) const {
        const Resident& resident = resident_[level & 1];
        return resident.level == level && resident.window.Contains(x, y) ? resident.window.Texel(x, y) : nullptr;
    }

private:
    // A footprint outside both windows: look it up (recording it), and keep its tile's window.
    __attribute__((noinline)) void LookUp(int level, int x0, int x1, int y0, int y1, const float* out[4]) {
        if (recorder_) recorder_->RecordFootprint(level, x0, x1, y0, y1);
        TileSetTexels::TileWindow window;
        if (tiles_.ResidentWindow(level, x0, y0, &window)) {
            if (!window.Contains(x1, y1)) return tiles_.FootprintTexelByTexel(level, x0, x1, y0, y1, out);
            resident_[level & 1] = {level, window};
            return WindowFootprint(window, x0, x1, y0, y1, out);
        }
        TileSetTexels::FallbackWindow fallback;
        if (!tiles_.AbsentTileFallback(level, x0, y0, &fallback) || !fallback.absent.Contains(x1, y1)) {
            return tiles_.FootprintTexelByTexel(level, x0, x1, y0, y1, out);
        }
        absent_[level & 1] = {level, fallback};
        WindowFootprint(fallback, x0, x1, y0, y1, out);
        fallbacks_ += 4;
    }

    struct Resident {
        int level = -1;
        TileSetTexels::TileWindow window;
    };
    struct Absent {
        int level = -1;
        TileSetTexels::FallbackWindow window;
    };
    const TileSetTexels& tiles_;
    const TileRecorder* recorder_;
    Resident resident_[2];
    Absent absent_[2];
    size_t fallbacks_ = 0;
};

}  // namespace

namespace {

// Per-thread scratch for SampleQuads: the kernel's outputs for one level and, for trilinear runs,
// the coarse level's.
struct AddressScratch {
    std::vector<int32_t> data;
    std::vector<float> weights;
    TexelAddresses level[2];
    TexelOffsets offsets[2];  ///< the same for an in-memory chain's levels
    void Reserve(size_t n) {
        int32_t* p = ScratchOf(data, 12 * n);
        float* w = ScratchOf(weights, 4 * n);
        for (int l = 0; l < 2; ++l) {
            level[l] = {p, p + n, p + 2 * n, p + 3 * n, p + 4 * n, p + 5 * n};
            // The offsets share the indices' memory (a run uses one or the other) and have their
            // own for the float weights.
            uint32_t* const u = reinterpret_cast<uint32_t*>(p);  // int32 and uint32 may alias
            offsets[l] = {u, u + n, u + 2 * n, u + 3 * n, w, w + n};
            p += 6 * n;
            w += 2 * n;
        }
    }
};

inline TexelFootprint FootprintAt(const TexelAddresses& a, size_t k) {
    return {a.i0[k], a.i1[k], a.j0[k], a.j1[k], a.alpha[k], a.beta[k]};
}

}  // namespace

void FrameSampler::SampleQuads(const QuadBatch& batch, QuadLod* lods) const {
    if (count_ <= 0 || batch.quads == 0) return;
    const SamplerTexels texels{texels_, direct_, tiles_, recorder_};
    const Level& zero = levels_[0];
    thread_local std::vector<LevelSelection> selections;
    thread_local std::vector<int32_t> lambdas;
    thread_local AddressScratch scratch;
    ScratchOf(selections, batch.quads);
    ScratchOf(lambdas, batch.quads);
    scratch.Reserve(4 * batch.quads + kAddressBlock);

    // R10-R12 per quad: derivatives from P0 (exact integer differences, scaled by a power of two);
    // by the SIMD kernel unless a difference overflows int32.
    // The LODs themselves only for the debug output (`lods`).
    if (!QuadLods(batch.qu, batch.qv, batch.quads, batch.offsetLevel, count_, lods ? lambdas.data() : nullptr,
                  selections.data())) {
        const float derivativeScale = std::ldexp(1.0f, batch.offsetLevel - kSubtexelBits);
        for (size_t q = 0; q < batch.quads; ++q) {
            const int32_t* u = batch.qu + 4 * q;
            const int32_t* v = batch.qv + 4 * q;
            const float dudx = float(int64_t(u[1]) - u[0]) * derivativeScale;
            const float dvdx = float(int64_t(v[1]) - v[0]) * derivativeScale;
            const float dudy = float(int64_t(u[2]) - u[0]) * derivativeScale;
            const float dvdy = float(int64_t(v[2]) - v[0]) * derivativeScale;
            lambdas[q] = LodFromDerivatives(dudx, dvdx, dudy, dvdy);
            selections[q] = SelectLevels(lambdas[q], count_);
        }
    }
    if (lods) {
        for (size_t q = 0; q < batch.quads; ++q) lods[q] = {lambdas[q], selections[q]};
    }

    const auto primaryLevel = [&](size_t q) { return trilinear_ ? selections[q].fine : selections[q].nearest; };
    const auto blended = [&](size_t q) { return trilinear_ && selections[q].delta != 0; };
    const auto coordinate = [&](size_t k) {
        return FixedTexcoord{batch.originU + (int64_t(batch.qu[k]) << batch.offsetLevel),
                             batch.originV + (int64_t(batch.qv[k]) << batch.offsetLevel)};
    };
    const auto scalarAddress = [&](int l, size_t k) {
        const Level& level = levels_[size_t(l)];
        return AddressLevelInline(coordinate(k), level.width, level.height, zero.width, zero.height, wrapU_,
                                  level.shiftU, level.shiftV);
    };
    // The kernel over n pixels from k0 at level l into scratch slot `slot` (as texel offsets for
    // an in-memory chain, else as indices); false where it does not apply.
    const auto kernelAddress = [&](int l, size_t k0, size_t n, int slot) {
        const Level& level = levels_[size_t(l)];
        LevelAddressing addressing;
        if (!MakeLevelAddressing(batch.originU, batch.originV, batch.offsetLevel, level.width, level.height,
                                 zero.width, zero.height, wrapU_, &addressing)) {
            return false;
        }
        if (direct_) {
            return AddressTexelOffsets(addressing, level.width, level.height, batch.qu + k0, batch.qv + k0, n,
                                       scratch.offsets[slot]);
        }
        return AddressTexels(addressing, batch.qu + k0, batch.qv + k0, n, scratch.level[slot]);
    };

    // A tile set's footprints for the tight loops (the windows they keep span the batch's runs).
    std::optional<TileSetFootprints> tileFootprints;
    if (tiles_ && !direct_) tileFootprints.emplace(*tiles_, recorder_);

    for (size_t q0 = 0; q0 < batch.quads;) {
        // A run of quads that share their (first) level.
        const int l = primaryLevel(q0);
        size_t q1 = q0 + 1;
        bool anyBlended = blended(q0);
        for (; q1 < batch.quads && primaryLevel(q1) == l; ++q1) anyBlended = anyBlended || blended(q1);
        const size_t k0 = 4 * q0, n = 4 * (q1 - q0);
        // The kernel reads and writes n rounded up to kAddressBlock: past the run, later quads'
        // offsets or the batch's padding, whose results are not used.
        // The fine level's coarse partner is l + 1 for every blended quad (delta != 0 means
        // fine < levelCount - 1).
        const bool fast = kernelAddress(l, k0, n, 0) && (!anyBlended || kernelAddress(l + 1, k0, n, 1));
        // The addressed footprint k of a level for the tight loops below: a tile set's through
        // its windows (recording too when the pass also records), else the in-memory arrays
        // (where the target is wide enough, FilterQuads takes an in-memory chain's runs). The viewer's
        // progressive frames draw and record in one pass: before that pass took the tight loops,
        // its every pixel went through the general loop below (perf: 31% of a streaming session
        // in the general loop's filter).
        // Helper pixels (covered false) are fetched too, from valid texels (the kernel wraps or
        // clamps every pixel's indices), and filtered into a scratch pixel: skipping them was a
        // branch per pixel that mispredicted at every partly covered quad, and small triangles
        // make many (docs/benchmarks.md: the sample's 1920x1080 raster stage 16.9 -> 14.3 ms).
        // fetch(slot, level, k, c, &a, &b, covered): pixel k's four texels at `level` (addressed
        // into scratch slot `slot`) and its weights as floats (alpha / 256, beta / 256: exact).
        // The scratch's pointers as locals: the thread_local's were reloaded for every pixel (its
        // stores may alias them as far as the compiler knows).
        const TexelAddresses addresses[2] = {scratch.level[0], scratch.level[1]};
        const TexelOffsets offsets[2] = {scratch.offsets[0], scratch.offsets[1]};
        const auto tileFetch = [&](int slot, int level, size_t k, const float* c[4], float* a, float* b,
                                   bool covered) __attribute__((always_inline)) {
            const TexelAddresses& t = addresses[slot];
            tileFootprints->Footprint(level, t.i0[k], t.i1[k], t.j0[k], t.j1[k], c, covered);
            *a = static_cast<float>(t.alpha[k]) * (1.0f / 256.0f);
            *b = static_cast<float>(t.beta[k]) * (1.0f / 256.0f);
        };
        // An in-memory chain's level is one array: the kernel gave each texel's first float in it.
        const float* const directLevel[2] = {direct_ ? direct_->Data(l) : nullptr,
                                             direct_ && l + 1 < count_ ? direct_->Data(l + 1) : nullptr};
        const auto directFetch = [&](int slot, int, size_t k, const float* c[4], float* a, float* b, bool)
                                     __attribute__((always_inline)) {
            const TexelOffsets& o = offsets[slot];
            const float* const level = directLevel[slot];
            c[0] = level + size_t(o.o00[k]);
            c[1] = level + size_t(o.o10[k]);
            c[2] = level + size_t(o.o01[k]);
            c[3] = level + size_t(o.o11[k]);
            *a = o.alpha[k];
            *b = o.beta[k];
        };
        const bool inlineTexels = direct_ || tiles_;
        // The tight loops' inputs as locals, by value: their pixel stores (memcpy) may alias any
        // memory as far as the compiler knows, which otherwise reloads every pointer per pixel.
        const uint8_t* const masks = batch.masks;
        const QuadPixels out = batch.out;
        alignas(16) float helperPixel[4];
        // Pp's destination: its pixel where covered, else the scratch pixel; p0 is the quad's
        // QuadP0Address, formed once per quad.
        const size_t rowFloats = out.rowFloats;
        const auto destination = [&](uintptr_t p0, unsigned mask, int p) __attribute__((always_inline)) {
            return PixelDestination(p0, rowFloats, helperPixel, mask, unsigned(p));
        };
        // The common case (every magnified pixel, and bilinear sampling): the same filter as
        // BilinearInto.
        const auto bilinearLoop = [&](const auto& fetch) __attribute__((always_inline)) {
            for (size_t q = q0; q < q1; ++q) {
                const unsigned mask = masks[q];
                const uintptr_t p0 = QuadP0Address(out, q);
                for (int p = 0; p < 4; ++p) {
                    const size_t k = 4 * (q - q0) + size_t(p);
                    const float* c[4];
                    float a, b;
                    fetch(0, l, k, c, &a, &b, (mask >> p) & 1u);
                    StoreRgba(destination(p0, mask, p), BilinearTexelsWeighted(c[0], c[1], c[2], c[3], a, b));
                }
            }
        };
        // Minification (trilinear: anyBlended implies trilinear_): the same filter as the general
        // loop below (BilinearRgba twice, then the level lerp).
        const auto trilinearLoop = [&](const auto& fetch) __attribute__((always_inline)) {
            const LevelSelection* const selection = selections.data();
            for (size_t q = q0; q < q1; ++q) {
                const unsigned mask = masks[q];
                const int delta = selection[q].delta;
                const float weight = static_cast<float>(delta) * (1.0f / 256.0f);
                const uintptr_t p0 = QuadP0Address(out, q);
                for (int p = 0; p < 4; ++p) {
                    const size_t k = 4 * (q - q0) + size_t(p);
                    const bool covered = (mask >> p) & 1u;
                    const float* c[4];
                    float a, b;
                    fetch(0, l, k, c, &a, &b, covered);
                    const Rgba f = BilinearTexelsWeighted(c[0], c[1], c[2], c[3], a, b);
                    if (delta == 0) {  // per quad: predictable
                        StoreRgba(destination(p0, mask, p), f);
                        continue;
                    }
                    fetch(1, l + 1, k, c, &a, &b, covered);
                    const Rgba g = BilinearTexelsWeighted(c[0], c[1], c[2], c[3], a, b);
                    StoreRgba(destination(p0, mask, p), Lerp(f, g, weight));
                }
            }
        };
        // An in-memory chain's run through the SIMD quad filter (quad_filter.h, the same filter
        // with a quad's pixels in one AVX-512 vector); false where it does not apply.
        const auto filterQuads = [&] {
            if (!quadFilter_) return false;
            QuadFilterRun run;
            run.fine = directLevel[0];
            run.fineOffsets = offsets[0];
            run.coarse = anyBlended ? directLevel[1] : nullptr;
            run.coarseOffsets = offsets[1];
            run.selections = anyBlended ? selections.data() + q0 : nullptr;
            run.masks = masks + q0;
            run.out = out.From(q0);
            run.helper = helperPixel;
            run.quads = q1 - q0;
            return FilterQuads(run);  // declined if a test changed the target since
        };
        if (fast && !anyBlended && inlineTexels) {
            if (tileFootprints) {
                bilinearLoop(tileFetch);
            } else if (!filterQuads()) {
                bilinearLoop(directFetch);
            }
            q0 = q1;
            continue;
        }
        if (fast && inlineTexels) {
            if (tileFootprints) {
                trilinearLoop(tileFetch);
            } else {
                // Minified texels of an in-memory chain are read once per frame (a frame's
                // footprint outgrows the caches), and the filter waits on each miss in turn:
                // first ask for the run's lines, the two texel rows of each quad's first pixel
                // on both levels, so that the misses overlap (1280x720 from a 16384x8192 chain,
                // one thread: raster 38.5 -> 34.0 ms). A tile set's texels are not asked for
                // early: there it gained nothing (docs/benchmarks.md).
                const auto prefetch = [&](int slot, size_t k) {
                    const float* c[4];
                    float a, b;
                    directFetch(slot, 0, k, c, &a, &b, true);
                    __builtin_prefetch(c[0]);
                    __builtin_prefetch(c[2]);
                };
                for (size_t q = q0; q < q1; ++q) {
                    prefetch(0, 4 * (q - q0));
                    prefetch(1, 4 * (q - q0));
                }
                if (!filterQuads()) trilinearLoop(directFetch);
            }
            q0 = q1;
            continue;
        }
        if (fast && recorder_ && !tiles_) {
            // A recording pass (complete and progressive mode's first): only which tiles the
            // footprints touch matters; the black it returns is never shown.
            for (int pass = 0; pass < (anyBlended ? 2 : 1); ++pass) {
                const TexelAddresses& a = scratch.level[pass];
                for (size_t q = q0; q < q1; ++q) {
                    if (pass == 1 && !blended(q)) continue;
                    const unsigned mask = batch.masks[q];
                    for (int p = 0; p < 4; ++p) {
                        if (!(mask & (1u << p))) continue;
                        const size_t k = 4 * (q - q0) + size_t(p);
                        recorder_->RecordFootprint(l + pass, a.i0[k], a.i1[k], a.j0[k], a.j1[k]);
                    }
                }
            }
            q0 = q1;  // the pass's frame is discarded: nothing to write
            continue;
        }
        for (size_t q = q0; q < q1; ++q) {
            const unsigned mask = masks[q];
            const uintptr_t p0 = QuadP0Address(out, q);
            for (int p = 0; p < 4; ++p) {
                if (!(mask & (1u << p))) continue;
                float* const pixel = destination(p0, mask, p);  // covered: the frame's pixel
                const size_t k = 4 * q + size_t(p);
                const TexelFootprint fine = fast ? FootprintAt(scratch.level[0], k - k0) : scalarAddress(l, k);
                if (!blended(q)) {
                    BilinearInto(texels, l, fine, pixel);
                    continue;
                }
                const TexelFootprint coarse = fast ? FootprintAt(scratch.level[1], k - k0) : scalarAddress(l + 1, k);
                const Rgba f = BilinearRgba(texels, l, fine), c = BilinearRgba(texels, l + 1, coarse);
                StoreRgba(pixel, Lerp(f, c, static_cast<float>(selections[q].delta) * (1.0f / 256.0f)));
            }
        }
        q0 = q1;
    }
}

}  // namespace softcam::raster
