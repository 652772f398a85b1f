// The texture unit's arithmetic (RASTER_RULES R11-R16, DECISIONS D4, D5). Every expected value
// here is derived independently of raster/texture_sampler.cpp: LODs from exp2l/log2l in long
// double, addresses from long double or exact 128-bit rational arithmetic written from the
// header's formulas, filtered values from a re-implementation of the lerps.
#include <doctest/doctest.h>

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "core/level_texels.h"
#include "core/mip.h"
#include "raster/texture_sampler.h"
#include "tests/test_util.h"

using namespace softcam;
using namespace softcam::raster;

namespace {

__extension__ using Int128 = __int128;  // exact references for products beyond int64

uint32_t Bits(float f) { return std::bit_cast<uint32_t>(f); }
float FromBits(uint32_t b) { return std::bit_cast<float>(b); }

// R11 reference: floor(128 log2(rho2) + 0.5) in long double. log2l is good to ~1e-19 relative,
// and no float rho2 lies closer than ~5e-8 (in these units) to a rounding boundary.
int32_t ReferenceLod(float rho2) {
    return static_cast<int32_t>(std::floor(128.0L * std::log2(static_cast<long double>(rho2)) + 0.5L));
}

struct Thresholds {
    std::vector<float> t;          // t_k, k = 1..128, at t[k - 1]
    long double closest = 1;       // how close 2^((k-0.5)/128) came to a float, in float ulps
};

// t_k = the smallest float >= 2^((k - 0.5)/128), from exp2l.
const Thresholds& LodThresholds() {
    static const Thresholds table = [] {
        Thresholds r;
        for (int k = 1; k <= 128; ++k) {
            const long double exact = std::exp2((k - 0.5L) / 128.0L);
            float f = static_cast<float>(exact);
            if (static_cast<long double>(f) < exact) f = std::nextafter(f, 2.0f);
            const float below = std::nextafter(f, 0.0f);
            // Distance from either neighbour, in float ulps (2^-23 in [1, 2)).
            const long double ulps = std::min(exact - below, static_cast<long double>(f) - exact) * 0x1p23L;
            r.closest = std::min(r.closest, ulps);
            r.t.push_back(f);
        }
        return r;
    }();
    return table;
}

// R13 reference in long double, as the brief's formula reads: u_l = u_0 W_l / W_0 - 0.5 texels,
// rounded to 1/256 (half up). Exact while |u * W_l| < 2^64 and the quotient's distance from a
// half (at least 1/(2 W_0)) exceeds long double's resolution there.
int64_t ReferenceSubtexel(int64_t c, int sizeL, int size0) {
    const long double texels = static_cast<long double>(c) / 256.0L * sizeL / size0 - 0.5L;
    return static_cast<int64_t>(std::floor(texels * 256.0L + 0.5L));
}

// R13 reference in exact integers for any int64 coordinate: floor((2 c W_l + W_0) / (2 W_0)).
int64_t ExactSubtexel(int64_t c, int sizeL, int size0) {
    const Int128 n = Int128{2} * c * sizeL + size0, d = Int128{2} * size0;
    Int128 q = n / d;
    if (q * d > n) --q;
    return static_cast<int64_t>(q - 128);
}

int64_t FloorDiv256(int64_t x) { return x >= 0 ? x / 256 : -((-x + 255) / 256); }

TexelFootprint FootprintFromSubtexels(int64_t U, int64_t V, int w, int h, bool wrapU) {
    TexelFootprint f;
    const int64_t i0 = FloorDiv256(U), j0 = FloorDiv256(V);
    f.alpha = static_cast<int>(U - 256 * i0);
    f.beta = static_cast<int>(V - 256 * j0);
    auto wrap = [](int64_t i, int n) { return static_cast<int>(((i % n) + n) % n); };
    auto clamp = [](int64_t i, int n) { return static_cast<int>(i < 0 ? 0 : i > n - 1 ? n - 1 : i); };
    f.i0 = wrapU ? wrap(i0, w) : clamp(i0, w);
    f.i1 = wrapU ? wrap(i0 + 1, w) : clamp(i0 + 1, w);
    f.j0 = clamp(j0, h);
    f.j1 = clamp(j0 + 1, h);
    return f;
}

TexelFootprint ReferenceAddress(FixedTexcoord t, int w, int h, int w0, int h0, bool wrapU) {
    return FootprintFromSubtexels(ReferenceSubtexel(t.u, w, w0), ReferenceSubtexel(t.v, h, h0), w, h, wrapU);
}

TexelFootprint ExactAddress(FixedTexcoord t, int w, int h, int w0, int h0, bool wrapU) {
    return FootprintFromSubtexels(ExactSubtexel(t.u, w, w0), ExactSubtexel(t.v, h, h0), w, h, wrapU);
}

// R16 reference: a + t (b - a), one rounding per operation, t = k/256.
float ReferenceLerp(float a, float b, int k) {
    const float t = static_cast<float>(k) / 256.0f;
    const float difference = b - a;
    const float scaled = t * difference;
    return a + scaled;
}

// The pixels a batch of quads writes: a frame six rows high, quad q at (2q, 2 (q % 3)), so that
// both the column and the row of each address count; every pixel first set to `fill`.
class QuadFrame {
public:
    QuadFrame(size_t quads, float fill)
        : quads_(quads), pixels_(12 * quads, {fill, fill, fill, fill}), x_(quads), y_(quads) {
        for (size_t q = 0; q < quads; ++q) x_[q] = int32_t(2 * q), y_[q] = int32_t(2 * (q % 3));
    }
    std::array<float, 4>& At(size_t q, int p) {
        return pixels_[size_t(y_[q] + (p >> 1)) * 2 * quads_ + 2 * q + size_t(p & 1)];
    }
    QuadPixels Out() { return {pixels_[0].data(), 8 * quads_, x_.data(), y_.data(), pixels_.back().data() + 4}; }

private:
    size_t quads_;
    std::vector<std::array<float, 4>> pixels_;
    std::vector<int32_t> x_, y_;
};

bool SameBits(const std::array<float, 4>& a, const std::array<float, 4>& b) {
    for (int c = 0; c < 4; ++c)
        if (Bits(a[c]) != Bits(b[c])) return false;
    return true;
}

// A finite float with a random sign, mantissa and a magnitude in [2^-30, 65504] (or zero).
float RandomTexelValue(std::mt19937_64& rng) {
    const uint64_t r = rng();
    if ((r & 63) == 0) return 0.0f;
    const int exponent = static_cast<int>((r >> 8) % 46) - 30;  // 2^-30 .. 2^15
    const float m = 1.0f + static_cast<float>((r >> 16) & 0x7FFFFF) * 0x1p-23f;
    const float v = std::min(std::ldexp(m, exponent), 65504.0f);
    return (r >> 60) & 1 ? -v : v;
}

ImageRGBA RandomImage(int w, int h, std::mt19937_64& rng) {
    ImageRGBA image(w, h);
    for (size_t i = 0; i < image.PixelCount() * 4; ++i) image.Data()[i] = RandomTexelValue(rng);
    return image;
}

ImageRGBA ConstantImage(int w, int h, const std::array<float, 4>& c) {
    ImageRGBA image(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int k = 0; k < 4; ++k) image.Pixel(x, y)[k] = c[k];
    return image;
}

std::array<float, 4> TexelOf(const ImageRGBA& image, int x, int y) {
    const float* p = image.Pixel(x, y);
    return {p[0], p[1], p[2], p[3]};
}

// Levels of any size without their texels in memory: texel (x, y) of level l is
// (x, y, l, a hash of all three). Also counts Footprint calls and remembers the levels asked for.
class ProceduralTexels final : public LevelTexels {
public:
    explicit ProceduralTexels(std::vector<std::array<int, 2>> sizes) : sizes_(std::move(sizes)) {}
    int LevelCount() const override { return static_cast<int>(sizes_.size()); }
    int Width(int level) const override { return sizes_[static_cast<size_t>(level)][0]; }
    int Height(int level) const override { return sizes_[static_cast<size_t>(level)][1]; }
    const float* Texel(int level, int x, int y) const override {
        REQUIRE(x >= 0);
        REQUIRE(x < Width(level));
        REQUIRE(y >= 0);
        REQUIRE(y < Height(level));
        std::array<float, 4>& slot = ring_[next_++ & 7];
        const uint64_t h = (uint64_t(uint32_t(x)) * 0x9E3779B97F4A7C15ull) ^
                           (uint64_t(uint32_t(y)) * 0xC2B2AE3D27D4EB4Full) ^ (uint64_t(level) << 56);
        slot = {static_cast<float>(x), static_cast<float>(y), static_cast<float>(level),
                static_cast<float>(h >> 40) * 0x1p-24f};
        return slot.data();
    }
    void Footprint(int level, int x0, int x1, int y0, int y1, const float* out[4]) const override {
        levelsFetched.push_back(level);
        LevelTexels::Footprint(level, x0, x1, y0, y1, out);
    }
    mutable std::vector<int> levelsFetched;

private:
    std::vector<std::array<int, 2>> sizes_;
    mutable std::array<std::array<float, 4>, 8> ring_{};
    mutable unsigned next_ = 0;
};

// A two-level texture whose levels are constant: x at level 0 (2x2), y at level 1 (1x1).
class TwoConstantLevels final : public LevelTexels {
public:
    TwoConstantLevels(const std::array<float, 4>& x, const std::array<float, 4>& y) : x_(x), y_(y) {}
    int LevelCount() const override { return 2; }
    int Width(int level) const override { return 2 - level; }
    int Height(int level) const override { return 2 - level; }
    const float* Texel(int level, int, int) const override { return level == 0 ? x_.data() : y_.data(); }

private:
    std::array<float, 4> x_, y_;
};

std::vector<std::array<int, 2>> FloorChain(int w, int h) {
    std::vector<std::array<int, 2>> sizes;
    for (int l = 0;; ++l) {
        sizes.push_back({MipChain::LevelSize(w, l), MipChain::LevelSize(h, l)});
        if (sizes.back()[0] == 1 && sizes.back()[1] == 1) return sizes;
    }
}

// The whole float path written out from the header (R12, R13, R16) over a MipChain, fetching
// the texels straight from the level images.
std::array<float, 4> ReferenceBilinear(const MipChain& chain, int level, FixedTexcoord t, bool wrapU) {
    const ImageRGBA& image = chain.Level(level);
    const TexelFootprint f =
        ReferenceAddress(t, image.Width(), image.Height(), chain.Width(0), chain.Height(0), wrapU);
    const std::array<float, 4> c00 = TexelOf(image, f.i0, f.j0), c10 = TexelOf(image, f.i1, f.j0);
    const std::array<float, 4> c01 = TexelOf(image, f.i0, f.j1), c11 = TexelOf(image, f.i1, f.j1);
    std::array<float, 4> out;
    for (int k = 0; k < 4; ++k) {
        const float top = ReferenceLerp(c00[k], c10[k], f.alpha);
        const float bottom = ReferenceLerp(c01[k], c11[k], f.alpha);
        out[k] = ReferenceLerp(top, bottom, f.beta);
    }
    return out;
}

std::array<float, 4> ReferenceTrilinear(const MipChain& chain, int32_t lambda8, FixedTexcoord t, bool wrapU) {
    const int q = chain.LevelCount() - 1;
    const int d = static_cast<int>(std::clamp<int64_t>(lambda8, 0, 256 * q));
    const int fine = d / 256, delta = d % 256;
    const std::array<float, 4> cf = ReferenceBilinear(chain, fine, t, wrapU);
    if (delta == 0) return cf;
    const std::array<float, 4> cc = ReferenceBilinear(chain, std::min(fine + 1, q), t, wrapU);
    std::array<float, 4> out;
    for (int k = 0; k < 4; ++k) out[k] = ReferenceLerp(cf[k], cc[k], delta);
    return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// R11: LOD

TEST_CASE("texture sampler: Lod thresholds are 2^((k-0.5)/128) rounded up to float, unambiguously") {
    const Thresholds& table = LodThresholds();
    // exp2l's error (~1e-19 relative) is far below this, so the long double values decide every
    // rounding, and so would any double computation good to a few double ulps (~1e-9 float ulps).
    CHECK(table.closest > 1e-3L);
    for (int k = 1; k <= 128; ++k) {
        CAPTURE(k);
        const float t = table.t[static_cast<size_t>(k - 1)];
        CHECK(LodFromRho2(t) == k);
        CHECK(LodFromRho2(std::nextafter(t, 0.0f)) == k - 1);
        // The same boundary in every octave.
        for (int e : {-126, -60, -1, 1, 17, 100, 127}) {
            CAPTURE(e);
            CHECK(LodFromRho2(std::ldexp(t, e)) == 128 * e + k);
            CHECK(LodFromRho2(std::ldexp(std::nextafter(t, 0.0f), e)) == 128 * e + k - 1);
        }
    }
}

TEST_CASE("texture sampler: LodFromRho2 counts the thresholds exactly for every mantissa") {
    const std::vector<float>& t = LodThresholds().t;
    int mismatches = 0;
    uint32_t firstMismatch = 0;
    for (uint32_t m = 0; m < (1u << 23); ++m) {
        const float x = FromBits(0x3F800000u | m);
        const int32_t expected = static_cast<int32_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin());
        if (LodFromRho2(x) != expected && mismatches++ == 0) firstMismatch = m;
    }
    CAPTURE(firstMismatch);
    CHECK(mismatches == 0);
}

TEST_CASE("texture sampler: LodFromRho2 equals floor(128 log2l(rho2) + 0.5) over a million random rho2") {
    std::mt19937_64 rng(20240611);
    int mismatches = 0;
    float firstMismatch = 0;
    auto check = [&](float rho2) {
        if (LodFromRho2(rho2) != ReferenceLod(rho2) && mismatches++ == 0) firstMismatch = rho2;
    };
    for (int i = 0; i < 1000000; ++i) {
        const uint64_t r = rng();
        const uint32_t exponent = 1 + static_cast<uint32_t>((r >> 32) % 254);  // every normal octave
        check(FromBits((exponent << 23) | static_cast<uint32_t>(r & 0x7FFFFF)));
    }
    // Every power of two and both its neighbours.
    for (int e = -126; e <= 127; ++e) {
        const float p = std::ldexp(1.0f, e);
        check(p);
        check(std::nextafter(p, 0.0f) >= std::numeric_limits<float>::min() ? std::nextafter(p, 0.0f) : p);
        check(std::nextafter(p, INFINITY));
    }
    check(std::numeric_limits<float>::max());
    CAPTURE(firstMismatch);
    CHECK(mismatches == 0);
    CHECK(LodFromRho2(std::numeric_limits<float>::min()) == -126 * 128);
    CHECK(LodFromRho2(std::numeric_limits<float>::max()) == 128 * 128);
}

TEST_CASE("texture sampler: Lod of 1:1, 2:1, 4:1 and 1:2 footprints") {
    CHECK(LodFromDerivatives(1, 0, 0, 1) == 0);
    CHECK(LodFromDerivatives(0, 1, 1, 0) == 0);    // rotated by 90 degrees
    CHECK(LodFromDerivatives(-1, 0, 0, -1) == 0);  // mirrored
    CHECK(LodFromDerivatives(2, 0, 0, 2) == 256);
    CHECK(LodFromDerivatives(4, 0, 0, 4) == 512);
    CHECK(LodFromDerivatives(0.5f, 0, 0, 0.5f) == -256);
    CHECK(LodFromDerivatives(0.25f, 0, 0, 0.25f) == -512);
    // The larger axis wins, whichever it is.
    CHECK(LodFromDerivatives(2, 0, 0, 1) == 256);
    CHECK(LodFromDerivatives(1, 0, 0, 4) == 512);
    CHECK(LodFromDerivatives(0, 0, 0, 2) == 256);
    // A 3-4-5 footprint: rho2 = 25 exactly, lambda8 = round(128 log2 25) = round(594.41) = 594.
    CHECK(LodFromDerivatives(3, 4, 0, 1) == 594);
    CHECK(LodFromDerivatives(1, 0, -4, 3) == 594);
    CHECK(LodFromDerivatives(3, 4, 0, 1) == ReferenceLod(25.0f));
}

TEST_CASE("texture sampler: Lod is monotone in the footprint's scale, one step at a time") {
    // Every 11th float rho in [2^-4, 2^6): lambda8 never decreases, never skips a value, and
    // covers the whole range 256 * [-4, 6) (the quantisation is the full 8 bits, R11).
    for (float aspect : {0.0f, 0.25f, 1.0f}) {
        CAPTURE(aspect);
        int32_t previous = LodFromDerivatives(0x1p-4f, 0, 0, aspect * 0x1p-4f);
        int decreases = 0, skips = 0;
        const int32_t first = previous;
        for (float rho = 0x1p-4f; rho < 0x1p6f;) {
            const int32_t lod = LodFromDerivatives(rho, 0, 0, aspect * rho);
            if (lod < previous) ++decreases;
            if (lod > previous + 1) ++skips;
            previous = lod;
            rho = FromBits(Bits(rho) + 11);
        }
        CHECK(decreases == 0);
        CHECK(skips == 0);
        CHECK(first == -1024);
        CHECK(previous == 256 * 6);  // the last rho is just below 2^6: lambda8 rounds up to 1536
    }
}

TEST_CASE("texture sampler: Lod of zero, subnormal, infinite, NaN and negative footprints") {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    const float tiny = std::numeric_limits<float>::denorm_min();
    for (float rho2 : {0.0f, -0.0f, tiny, std::nextafter(std::numeric_limits<float>::min(), 0.0f), inf, -inf,
                       nan, -nan, -1.0f, -std::numeric_limits<float>::min()}) {
        CAPTURE(rho2);
        CHECK(LodFromRho2(rho2) == kLodMinusInfinity);
    }
    CHECK(LodFromDerivatives(0, 0, 0, 0) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(1e-30f, 0, 0, 1e-30f) == kLodMinusInfinity);  // rho2 = 1e-60 flushes to 0
    CHECK(LodFromDerivatives(nan, 0, 0, 1) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(1, 0, 0, nan) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(1, 0, nan, 0) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(0, nan, 1, 0) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(inf, 0, 0, 1) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(1, 0, 0, inf) == kLodMinusInfinity);
    CHECK(LodFromDerivatives(1e20f, 0, 0, 1) == kLodMinusInfinity);  // rho2 overflows (header note)
    // A zero axis does not hide the other one.
    CHECK(LodFromDerivatives(0, 0, 2, 0) == 256);
    CHECK(LodFromDerivatives(2, 0, 0, 0) == 256);
}

// ---------------------------------------------------------------------------------------------
// R12: level selection

TEST_CASE("texture sampler: SelectLevels steps delta by exactly 1/256 across level boundaries") {
    const int levelCount = 6, q = levelCount - 1;
    LevelSelection previous = SelectLevels(-1000, levelCount);
    int distinct = 0;
    for (int32_t lambda = -999; lambda <= 256 * q + 1000; ++lambda) {
        CAPTURE(lambda);
        const LevelSelection s = SelectLevels(lambda, levelCount);
        if (lambda <= 0) {
            CHECK(s.fine == 0);
            CHECK(s.coarse == 1);
            CHECK(s.delta == 0);
            CHECK(s.nearest == 0);
        } else if (lambda >= 256 * q) {
            CHECK(s.fine == q);
            CHECK(s.coarse == q);
            CHECK(s.delta == 0);
            CHECK(s.nearest == q);
        } else {
            // One 1/256 step further: delta + 1, or the next level with delta 0 (no snapping).
            if (previous.delta == 255) {
                CHECK(s.fine == previous.fine + 1);
                CHECK(s.delta == 0);
            } else {
                CHECK(s.fine == previous.fine);
                CHECK(s.delta == previous.delta + 1);
            }
            CHECK(256 * s.fine + s.delta == lambda);
            CHECK(s.coarse == std::min(s.fine + 1, q));
            CHECK(s.nearest == static_cast<int>(std::floor(lambda / 256.0 + 0.5)));
            ++distinct;
        }
        previous = s;
    }
    CHECK(distinct == 256 * q - 1);
    CHECK(SelectLevels(kLodMinusInfinity, levelCount).fine == 0);
    CHECK(SelectLevels(INT32_MIN, levelCount).delta == 0);
    CHECK(SelectLevels(INT32_MAX, levelCount).fine == q);
    CHECK(SelectLevels(INT32_MAX, levelCount).delta == 0);
    // Nearest rounds exact halves up (the Vulkan "alternative", R12).
    CHECK(SelectLevels(128, levelCount).nearest == 1);
    CHECK(SelectLevels(127, levelCount).nearest == 0);
    CHECK(SelectLevels(256 * q - 128, levelCount).nearest == q);
}

TEST_CASE("texture sampler: SelectLevels with one level always picks level 0") {
    for (int32_t lambda : {INT32_MIN, kLodMinusInfinity, -1, 0, 1, 127, 128, 255, 256, 1000, INT32_MAX}) {
        CAPTURE(lambda);
        const LevelSelection s = SelectLevels(lambda, 1);
        CHECK(s.fine == 0);
        CHECK(s.coarse == 0);
        CHECK(s.delta == 0);
        CHECK(s.nearest == 0);
    }
    const LevelSelection two = SelectLevels(300, 2);
    CHECK(two.fine == 1);
    CHECK(two.coarse == 1);
    CHECK(two.delta == 0);
}

// ---------------------------------------------------------------------------------------------
// R13-R15: addressing

TEST_CASE("texture sampler: Texel centres give alpha 0 and texel edges alpha 128 at level 0") {
    const int w = 37, h = 23;
    for (bool wrapU : {false, true}) {
        CAPTURE(wrapU);
        for (int i = 0; i < w; ++i) {
            CAPTURE(i);
            const int j = i % h;
            const TexelFootprint centre = AddressLevel({256 * i + 128, 256 * j + 128}, w, h, w, h, wrapU);
            CHECK(centre.i0 == i);
            CHECK(centre.alpha == 0);
            CHECK(centre.i1 == (wrapU ? (i + 1) % w : std::min(i + 1, w - 1)));
            CHECK(centre.j0 == j);
            CHECK(centre.beta == 0);
            CHECK(centre.j1 == std::min(j + 1, h - 1));

            const TexelFootprint edge = AddressLevel({256 * i, 256 * j}, w, h, w, h, wrapU);
            CHECK(edge.alpha == 128);
            CHECK(edge.beta == 128);
            CHECK(edge.i0 == (wrapU ? (i - 1 + w) % w : std::max(i - 1, 0)));
            CHECK(edge.i1 == i);
            CHECK(edge.j0 == std::max(j - 1, 0));
            CHECK(edge.j1 == j);
        }
    }
    // The sampled value at a centre is that texel, bit for bit.
    const MipChain chain(test::Panorama(w, h));
    const MipChainTexels texels(chain);
    for (int i = 0; i < w; i += 3)
        for (int j = 0; j < h; j += 2)
            CHECK(SameBits(SampleBilinearFixed(texels, 0, {256 * i + 128, 256 * j + 128}, true),
                           TexelOf(chain.Level(0), i, j)));
}

TEST_CASE("texture sampler: Texel addresses at the levels of floor and ceil chains match a long double reference") {
    std::mt19937_64 rng(7);
    int mismatches = 0, ties = 0;
    // Odd level-0 sizes never put u_l on a half; even ones do (round half up decides those).
    for (const std::array<int, 2> size0 : {std::array<int, 2>{1001, 777}, std::array<int, 2>{1000, 600}}) {
        const int w0 = size0[0], h0 = size0[1];
        std::vector<std::array<int, 2>> floorChain = FloorChain(w0, h0), ceilChain;
        for (int w = w0, h = h0;; w = (w + 1) / 2, h = (h + 1) / 2) {  // DZI-style (D5)
            ceilChain.push_back({w, h});
            if (w == 1 && h == 1) break;
        }
        REQUIRE(floorChain[3][0] == w0 / 8);
        REQUIRE(ceilChain[3][0] == (w0 + 7) / 8);
        for (const auto* chain : {&floorChain, &ceilChain}) {
            for (const std::array<int, 2>& size : *chain) {
                for (int n = 0; n < 20000; ++n) {
                    const int64_t span = int64_t{256} * 4 * w0;
                    FixedTexcoord t{static_cast<int64_t>(rng() % uint64_t(span)) - span / 4,
                                    static_cast<int64_t>(rng() % uint64_t(span)) - span / 4};
                    if (n % 4 == 0) {
                        // u = k W_0 + W_0 / 2 gives u_l = k W_l + W_l / 2: a half when W_l is odd.
                        t.u = (t.u / w0) * w0 + (n % 8 == 0 ? w0 / 2 : 0);
                        t.v = (t.v / h0) * h0 + (n % 8 == 0 ? h0 / 2 : 0);
                    }
                    if ((Int128{2} * t.u * size[0]) % (2 * w0) == w0) ++ties;
                    for (bool wrapU : {false, true}) {
                        const TexelFootprint got = AddressLevel(t, size[0], size[1], w0, h0, wrapU);
                        const TexelFootprint want = ReferenceAddress(t, size[0], size[1], w0, h0, wrapU);
                        if (!(got.i0 == want.i0 && got.i1 == want.i1 && got.j0 == want.j0 && got.j1 == want.j1 &&
                              got.alpha == want.alpha && got.beta == want.beta) &&
                            mismatches++ == 0) {
                            CAPTURE(t.u);
                            CAPTURE(t.v);
                            CAPTURE(size[0]);
                            CAPTURE(wrapU);
                            CHECK(got.i0 == want.i0);
                            CHECK(got.i1 == want.i1);
                            CHECK(got.alpha == want.alpha);
                            CHECK(got.j0 == want.j0);
                            CHECK(got.beta == want.beta);
                        }
                    }
                }
            }
        }
    }
    CHECK(mismatches == 0);
    CHECK(ties > 1000);  // the half-up rule was exercised
}

TEST_CASE("texture sampler: Texel sub-positions hold near u = 2^20 texels and beyond (D4)") {
    std::mt19937_64 rng(99);
    int mismatches = 0, exactMismatches = 0;
    // Floor chains about 5 and 4 million texels wide (odd and even): 2^20 texels is 2^28 units,
    // 2^30 units is 2^22 texels.
    for (const std::array<int, 2> size0 :
         {std::array<int, 2>{5000011, 3000017}, std::array<int, 2>{4194306, 2097154}}) {
        const int w0 = size0[0], h0 = size0[1];
        for (const std::array<int, 2>& size : FloorChain(w0, h0)) {
            for (int64_t centre : {int64_t{1} << 28, (int64_t{1} << 30) + 77, int64_t{256} * w0 - 3}) {
                for (int n = 0; n < 4000; ++n) {
                    const int64_t v = std::min<int64_t>(centre, int64_t{256} * h0);
                    const FixedTexcoord t{centre + static_cast<int64_t>(rng() % 200001) - 100000,
                                          v - static_cast<int64_t>(rng() % 100000)};
                    for (bool wrapU : {false, true}) {
                        const TexelFootprint got = AddressLevel(t, size[0], size[1], w0, h0, wrapU);
                        const TexelFootprint want = ReferenceAddress(t, size[0], size[1], w0, h0, wrapU);
                        const TexelFootprint exact = ExactAddress(t, size[0], size[1], w0, h0, wrapU);
                        auto same = [](const TexelFootprint& a, const TexelFootprint& b) {
                            return a.i0 == b.i0 && a.i1 == b.i1 && a.j0 == b.j0 && a.j1 == b.j1 && a.alpha == b.alpha &&
                                   a.beta == b.beta;
                        };
                        if (!same(got, want)) ++mismatches;
                        if (!same(got, exact)) ++exactMismatches;
                    }
                }
            }
        }
    }
    CHECK(mismatches == 0);
    CHECK(exactMismatches == 0);
}

TEST_CASE("texture sampler: Texel addresses are exact for any int64 coordinate, wrapped or clamped") {
    std::mt19937_64 rng(123);
    struct Case {
        int w0, h0;
    };
    int mismatches = 0;
    for (const Case c : {Case{1 << 24, 1 << 24}, Case{16777213, 3}, Case{1001, 777}, Case{1, 1}}) {
        const std::vector<std::array<int, 2>> chain = FloorChain(c.w0, c.h0);
        for (const std::array<int, 2>& size : chain) {
            for (int n = 0; n < 2000; ++n) {
                // Magnitudes below 2^(63 - shift), 2^1 to 2^63, both signs.
                const int shift = static_cast<int>(rng() % 63);
                const int64_t magnitude = static_cast<int64_t>(rng() >> (shift + 1));
                const int64_t u = (n & 1) ? magnitude : -magnitude - (n & 2 ? 1 : 0);
                const int64_t v = static_cast<int64_t>(rng() % (uint64_t(512) * c.h0)) - int64_t{128} * c.h0;
                const FixedTexcoord t{u, v};
                // Wrap: exact for every u.
                const TexelFootprint got = AddressLevel(t, size[0], size[1], c.w0, c.h0, true);
                const TexelFootprint want = ExactAddress(t, size[0], size[1], c.w0, c.h0, true);
                if (!(got.i0 == want.i0 && got.i1 == want.i1 && got.alpha == want.alpha && got.j0 == want.j0 &&
                      got.j1 == want.j1 && got.beta == want.beta))
                    ++mismatches;
                // Clamp: the same texels (the sub-position may saturate beyond 2^38 units).
                const TexelFootprint clamped = AddressLevel(t, size[0], size[1], c.w0, c.h0, false);
                const bool beyond = u > (int64_t{1} << 38) || u < -(int64_t{1} << 38);
                const TexelFootprint wantClamped =
                    beyond ? ExactAddress({u > 0 ? int64_t{1} << 38 : -(int64_t{1} << 38), v}, size[0], size[1],
                                          c.w0, c.h0, false)
                           : ExactAddress(t, size[0], size[1], c.w0, c.h0, false);
                if (!(clamped.i0 == wantClamped.i0 && clamped.i1 == wantClamped.i1 &&
                      clamped.alpha == wantClamped.alpha && clamped.j0 == wantClamped.j0))
                    ++mismatches;
                if (beyond) {
                    const int edge = u > 0 ? size[0] - 1 : 0;
                    if (clamped.i0 != edge || clamped.i1 != edge) ++mismatches;
                }
            }
        }
    }
    CHECK(mismatches == 0);
    const TexelFootprint extreme = AddressLevel({INT64_MIN, INT64_MAX}, 300, 200, 1 << 24, 1 << 24, true);
    const TexelFootprint exact = ExactAddress({INT64_MIN, INT64_MAX}, 300, 200, 1 << 24, 1 << 24, true);
    CHECK(extreme.i0 == exact.i0);
    CHECK(extreme.alpha == exact.alpha);
    CHECK(extreme.j0 == 199);
    CHECK(extreme.j1 == 199);
}

TEST_CASE("texture sampler: Texel indices outside the level clamp to the edge texels (R15)") {
    const int w = 19, h = 11;
    for (int64_t u : {int64_t{-1}, int64_t{-127}, int64_t{-128}, int64_t{-129}, int64_t{-256 * 5}, int64_t{-1} << 40}) {
        CAPTURE(u);
        const TexelFootprint f = AddressLevel({u, u}, w, h, w, h, false);
        CHECK(f.i0 == 0);
        CHECK(f.i1 == 0);
        CHECK(f.j0 == 0);
        CHECK(f.j1 == 0);
    }
    for (int64_t u : {int64_t{256} * w - 128, int64_t{256} * w, int64_t{256} * w * 7, int64_t{1} << 50}) {
        CAPTURE(u);
        const TexelFootprint f = AddressLevel({u, u * h / w}, w, h, w, h, false);
        CHECK(f.i0 == w - 1);
        CHECK(f.i1 == w - 1);
        CHECK(f.j0 == h - 1);
        CHECK(f.j1 == h - 1);
    }
    // Half a texel inside the edge: i0 = -1 clamps to 0 alone, i1 stays 0 (each index on its own).
    const TexelFootprint nearLeft = AddressLevel({64, 64}, w, h, w, h, false);
    CHECK(nearLeft.i0 == 0);
    CHECK(nearLeft.i1 == 0);
    CHECK(nearLeft.alpha == 192);
    const TexelFootprint nearRight = AddressLevel({256 * w - 64, 256 * h - 64}, w, h, w, h, false);
    CHECK(nearRight.i0 == w - 1);
    CHECK(nearRight.i1 == w - 1);
    CHECK(nearRight.alpha == 64);
    CHECK(nearRight.j0 == h - 1);
    // v clamps even when u wraps.
    const TexelFootprint vClamped = AddressLevel({64, -5000}, w, h, w, h, true);
    CHECK(vClamped.j0 == 0);
    CHECK(vClamped.j1 == 0);
    // The sampled value at and beyond a corner is the corner texel.
    const MipChain chain(test::Panorama(w, h));
    const MipChainTexels texels(chain);
    CHECK(SameBits(SampleBilinearFixed(texels, 0, {-100000, -3}, false), TexelOf(chain.Level(0), 0, 0)));
    CHECK(SameBits(SampleBilinearFixed(texels, 0, {int64_t{256} * w * 3, int64_t{256} * h}, false),
                   TexelOf(chain.Level(0), w - 1, h - 1)));
}

TEST_CASE("texture sampler: Texel wrap joins the last and the first column at the seam (R15)") {
    const int w0 = 40, h0 = 8;
    for (int level = 0; level < 4; ++level) {
        const int w = MipChain::LevelSize(w0, level);
        CAPTURE(w);
        for (int64_t period : {0, 1, -1, 9}) {
            CAPTURE(period);
            const TexelFootprint seam = AddressLevel({period * 256 * w0, 128}, w, h0, w0, h0, true);
            CHECK(seam.i0 == w - 1);
            CHECK(seam.i1 == 0);
            CHECK(seam.alpha == 128);
            // Just left and right of the seam.
            const TexelFootprint left = AddressLevel({period * 256 * w0 - 1, 128}, w, h0, w0, h0, true);
            CHECK(left.i0 == w - 1);
            CHECK(left.i1 == 0);
            const TexelFootprint right = AddressLevel({period * 256 * w0 + 1, 128}, w, h0, w0, h0, true);
            CHECK(right.i0 == w - 1);
            CHECK(right.i1 == 0);
        }
        // The same coordinate clamped: both at the edge.
        const TexelFootprint clamped = AddressLevel({0, 128}, w, h0, w0, h0, false);
        CHECK(clamped.i0 == 0);
        CHECK(clamped.i1 == 0);
    }
    // Wrapped sampling is periodic.
    const MipChain chain(test::Panorama(w0, h0));
    const MipChainTexels texels(chain);
    std::mt19937_64 rng(5);
    for (int n = 0; n < 500; ++n) {
        const FixedTexcoord t{static_cast<int64_t>(rng() % (256 * w0)), static_cast<int64_t>(rng() % (256 * h0))};
        const int level = n % chain.LevelCount();
        const std::array<float, 4> base = SampleBilinearFixed(texels, level, t, true);
        CHECK(SameBits(SampleBilinearFixed(texels, level, {t.u + int64_t{256} * w0 * 1000003, t.v}, true), base));
        CHECK(SameBits(SampleBilinearFixed(texels, level, {t.u - int64_t{256} * w0 * 77, t.v}, true), base));
    }
}

TEST_CASE("texture sampler: a 1x1 level returns its texel for any coordinate (R15)") {
    std::mt19937_64 rng(11);
    const MipChain chain(test::Panorama(64, 32));
    const int last = chain.LevelCount() - 1;
    REQUIRE(chain.Width(last) == 1);
    REQUIRE(chain.Height(last) == 1);
    ImageRGBA single(1, 1);
    for (int k = 0; k < 4; ++k) single.Pixel(0, 0)[k] = 0.25f * (k + 1) + 1e-3f;
    const MipChain one(std::move(single));
    REQUIRE(one.LevelCount() == 1);
    const MipChainTexels texels(chain), oneTexels(one);
    std::vector<FixedTexcoord> coordinates = {{0, 0},          {INT64_MIN, INT64_MIN}, {INT64_MAX, INT64_MAX},
                                              {INT64_MIN, 0},  {-1, -1},               {128, 128},
                                              {1 << 20, -777}};
    for (int n = 0; n < 200; ++n) coordinates.push_back({static_cast<int64_t>(rng()), static_cast<int64_t>(rng())});
    for (const FixedTexcoord& t : coordinates) {
        for (bool wrapU : {false, true}) {
            CHECK(SameBits(SampleBilinearFixed(texels, last, t, wrapU), TexelOf(chain.Level(last), 0, 0)));
            CHECK(SameBits(SampleBilinearFixed(oneTexels, 0, t, wrapU), TexelOf(one.Level(0), 0, 0)));
            CHECK(SameBits(SampleTrilinearFixed(oneTexels, SelectLevels(700, 1), t, wrapU),
                           TexelOf(one.Level(0), 0, 0)));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// R16: filtering

TEST_CASE("texture sampler: Sampler returns exactly the constant of a constant texture (D3D 7.18.16.3)") {
    std::mt19937_64 rng(31);
    for (int trial = 0; trial < 40; ++trial) {
        const std::array<float, 4> c = {RandomTexelValue(rng), RandomTexelValue(rng), RandomTexelValue(rng),
                                        RandomTexelValue(rng)};
        const MipChain chain(ConstantImage(29 + trial % 5, 17 + trial % 3, c));
        bool allConstant = true;  // the test's premise: the mip filter keeps every level constant
        for (int l = 0; l < chain.LevelCount(); ++l)
            for (int y = 0; y < chain.Height(l); ++y)
                for (int x = 0; x < chain.Width(l); ++x)
                    allConstant = allConstant && TexelOf(chain.Level(l), x, y) == c;
        REQUIRE(allConstant);
        const MipChainTexels texels(chain);
        const int q = chain.LevelCount() - 1;
        int differences = 0;
        for (int n = 0; n < 2000; ++n) {
            const FixedTexcoord t{static_cast<int64_t>(rng() % 40000) - 10000,
                                  static_cast<int64_t>(rng() % 30000) - 10000};
            const bool wrapU = n & 1;
            const std::array<float, 4> bilinear = SampleBilinearFixed(texels, n % (q + 1), t, wrapU);
            const int32_t lambda8 = static_cast<int32_t>(rng() % uint64_t(256 * q + 600)) - 300;
            const std::array<float, 4> trilinear = SampleTrilinearFixed(texels, SelectLevels(lambda8, q + 1), t, wrapU);
            if (bilinear != c || trilinear != c) ++differences;
        }
        CAPTURE(c[0]);
        CHECK(differences == 0);
    }
}

TEST_CASE("texture sampler: Sampler output stays within the range of the texels it fetches (D3D 7.18.16.3)") {
    std::mt19937_64 rng(41);
    const MipChain chain(RandomImage(41, 27, rng));
    const MipChainTexels texels(chain);
    const int q = chain.LevelCount() - 1;
    int outside = 0;
    for (int n = 0; n < 200000; ++n) {
        const FixedTexcoord t{static_cast<int64_t>(rng() % (256 * 60)) - 256 * 10,
                              static_cast<int64_t>(rng() % (256 * 40)) - 256 * 10};
        const bool wrapU = n & 1;
        const LevelSelection s = SelectLevels(static_cast<int32_t>(rng() % uint64_t(256 * q)), q + 1);
        std::array<float, 4> lo, hi;
        lo.fill(INFINITY);
        hi.fill(-INFINITY);
        for (int level : {s.fine, s.coarse}) {
            const ImageRGBA& image = chain.Level(level);
            const TexelFootprint f = ReferenceAddress(t, image.Width(), image.Height(), 41, 27, wrapU);
            for (int x : {f.i0, f.i1})
                for (int y : {f.j0, f.j1})
                    for (int k = 0; k < 4; ++k) {
                        lo[k] = std::min(lo[k], image.Pixel(x, y)[k]);
                        hi[k] = std::max(hi[k], image.Pixel(x, y)[k]);
                    }
            if (level == s.fine) {
                const std::array<float, 4> b = SampleBilinearFixed(texels, level, t, wrapU);
                for (int k = 0; k < 4; ++k)
                    if (!(b[k] >= lo[k] && b[k] <= hi[k])) ++outside;
            }
        }
        const std::array<float, 4> tri = SampleTrilinearFixed(texels, s, t, wrapU);
        for (int k = 0; k < 4; ++k)
            if (!(tri[k] >= lo[k] && tri[k] <= hi[k])) ++outside;
    }
    CHECK(outside == 0);
}

TEST_CASE("texture sampler: Sampler output is monotonic in alpha, beta and delta on two-texel ramps") {
    std::mt19937_64 rng(43);
    int violations = 0;
    for (int trial = 0; trial < 300; ++trial) {
        std::array<float, 4> a, b;
        for (int k = 0; k < 4; ++k) a[k] = RandomTexelValue(rng), b[k] = RandomTexelValue(rng);
        if (trial % 10 == 0) b = a;  // a flat ramp must stay flat
        // Along u (a 2x1 texture) and along v (1x2).
        ImageRGBA row(2, 1), column(1, 2);
        for (int k = 0; k < 4; ++k) {
            row.Pixel(0, 0)[k] = column.Pixel(0, 0)[k] = a[k];
            row.Pixel(1, 0)[k] = column.Pixel(0, 1)[k] = b[k];
        }
        const MipChain rowChain(std::move(row)), columnChain(std::move(column));
        const MipChainTexels rowTexels(rowChain), columnTexels(columnChain);
        std::array<float, 4> previousRow = a, previousColumn = a;
        for (int64_t s = 128; s <= 384; ++s) {
            const std::array<float, 4> r = SampleBilinearFixed(rowTexels, 0, {s, 128 + s % 7}, false);
            const std::array<float, 4> c = SampleBilinearFixed(columnTexels, 0, {128 + s % 5, s}, false);
            for (int k = 0; k < 4; ++k) {
                const bool up = b[k] >= a[k];
                if (up ? r[k] < previousRow[k] : r[k] > previousRow[k]) ++violations;
                if (up ? c[k] < previousColumn[k] : c[k] > previousColumn[k]) ++violations;
            }
            previousRow = r;
            previousColumn = c;
        }
        if (previousRow != b || previousColumn != b) ++violations;  // alpha 0 at texel 1's centre

        // Along delta: level 0 all a, level 1 all b.
        const TwoConstantLevels levels(a, b);
        std::array<float, 4> previous = a;
        for (int32_t lambda = 0; lambda <= 256; ++lambda) {
            const std::array<float, 4> t = SampleTrilinearFixed(levels, SelectLevels(lambda, 2), {100, 300}, false);
            for (int k = 0; k < 4; ++k) {
                const bool up = b[k] >= a[k];
                if (up ? t[k] < previous[k] : t[k] > previous[k]) ++violations;
            }
            previous = t;
        }
        if (previous != b) ++violations;
    }
    CHECK(violations == 0);
}

TEST_CASE("texture sampler: Sampler equals a scalar re-implementation of R12, R13 and R16, bit for bit") {
    std::mt19937_64 rng(47);
    for (const std::array<int, 2> size :
         {std::array<int, 2>{61, 37}, std::array<int, 2>{64, 16}, std::array<int, 2>{3, 50}}) {
        CAPTURE(size[0]);
        const MipChain panorama(test::Panorama(size[0], size[1]));
        const MipChain noise(RandomImage(size[0], size[1], rng));
        for (const MipChain* chain : {&panorama, &noise}) {
            const MipChainTexels texels(*chain);
            const int q = chain->LevelCount() - 1;
            int mismatches = 0;
            for (int n = 0; n < 50000; ++n) {
                const FixedTexcoord t{static_cast<int64_t>(rng() % uint64_t(256 * 5 * size[0])) - 256 * 2 * size[0],
                                      static_cast<int64_t>(rng() % uint64_t(256 * 3 * size[1])) - 256 * size[1]};
                const bool wrapU = n & 1;
                const int32_t lambda8 = static_cast<int32_t>(rng() % uint64_t(256 * q + 800)) - 400;
                if (!SameBits(SampleTrilinearFixed(texels, SelectLevels(lambda8, q + 1), t, wrapU),
                              ReferenceTrilinear(*chain, lambda8, t, wrapU)))
                    ++mismatches;
                const int level = n % (q + 1);
                if (!SameBits(SampleBilinearFixed(texels, level, t, wrapU), ReferenceBilinear(*chain, level, t, wrapU)))
                    ++mismatches;
            }
            CHECK(mismatches == 0);
        }
    }
}

TEST_CASE("texture sampler: Sampler fetches the coarse level only when delta is not 0, in footprint order") {
    const ProceduralTexels texels(FloorChain(1000, 600));
    const int q = texels.LevelCount() - 1;
    std::mt19937_64 rng(53);
    for (int n = 0; n < 2000; ++n) {
        const FixedTexcoord t{static_cast<int64_t>(rng() % 256000), static_cast<int64_t>(rng() % 153600)};
        const int32_t lambda8 = static_cast<int32_t>(rng() % uint64_t(256 * q + 400)) - 200;
        const LevelSelection s = SelectLevels(lambda8, q + 1);
        texels.levelsFetched.clear();
        const std::array<float, 4> c = SampleTrilinearFixed(texels, s, t, true);
        if (s.delta == 0) {
            CHECK(texels.levelsFetched == std::vector<int>{s.fine});
            CHECK(SameBits(c, SampleBilinearFixed(texels, s.fine, t, true)));
        } else {
            CHECK(texels.levelsFetched == std::vector<int>{s.fine, s.coarse});
        }
        // Level 0 at a texel centre (alpha = beta = 0): exactly texel (i, j), the footprint's first.
        const int64_t i = static_cast<int64_t>(rng() % 1000), j = static_cast<int64_t>(rng() % 600);
        const std::array<float, 4> centre = SampleBilinearFixed(texels, 0, {256 * i + 128, 256 * j + 128}, true);
        CHECK(centre[0] == static_cast<float>(i));
        CHECK(centre[1] == static_cast<float>(j));
        CHECK(centre[2] == 0.0f);
    }
    // A texel centre of a large procedural level: exactly that texel, whichever corner of the
    // footprint it is.
    const ProceduralTexels big(FloorChain(1 << 24, 1 << 23));
    for (int64_t i : {int64_t{0}, int64_t{1} << 20, (int64_t{1} << 24) - 1}) {
        const std::array<float, 4> c = SampleBilinearFixed(big, 0, {256 * i + 128, 256 * 5 + 128}, false);
        CHECK(c[0] == static_cast<float>(i));
        CHECK(c[1] == 5.0f);
    }
}

// ---------------------------------------------------------------------------------------------
// The SIMD texel-addressing kernel (texel_addressing.h) and FrameSampler::SampleQuads

namespace {

struct AddressingCase {
    int width0, height0;
};

// Offsets of one batch: mostly near a random centre (as a triangle's pixels are), some anywhere
// in +-range.
std::vector<int32_t> RandomOffsets(std::mt19937_64& rng, size_t n, int64_t range) {
    std::vector<int32_t> x(n + kAddressBlock, 0);
    const int64_t centre = static_cast<int64_t>(rng() % uint64_t(2 * range + 1)) - range;
    for (size_t k = 0; k < n; ++k) {
        const int64_t spread = rng() % 4 == 0 ? range : std::min<int64_t>(range, 4096);
        const int64_t value = rng() % 4 == 0 ? static_cast<int64_t>(rng() % uint64_t(2 * range + 1)) - range
                                             : centre + static_cast<int64_t>(rng() % uint64_t(2 * spread + 1)) - spread;
        x[k] = static_cast<int32_t>(std::clamp<int64_t>(value, -(int64_t{1} << 30), int64_t{1} << 30));
    }
    return x;
}

}  // namespace

TEST_CASE("texture sampler: the SIMD texel addressing equals AddressLevel wherever it applies, on every target") {
    const std::vector<AddressingCase> cases = {{2048, 1024}, {1000, 600}, {1 << 24, 1 << 23}, {3, 50}, {1, 1}, {64, 16}};
    size_t fast = 0, checked = 0, declined = 0, rejectedWide = 0, offsetsChecked = 0;
    const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
        std::mt19937_64 rng(4242);  // the same cases on every target
        size_t mismatches = 0;
        for (const AddressingCase& c : cases) {
            const std::vector<std::array<int, 2>> chain = FloorChain(c.width0, c.height0);
            for (int trial = 0; trial < 1500; ++trial) {
                const int level = static_cast<int>(rng() % chain.size());
                const int w = chain[size_t(level)][0], h = chain[size_t(level)][1];
                const bool wrapU = rng() & 1;
                // Mostly the offset levels triangles get, sometimes up to where the kernel declines.
                const int offsetLevel = static_cast<int>(trial % 8 == 0 ? rng() % 21 : rng() % 9);
                const int64_t period = int64_t{256} * c.width0;
                int64_t originU = static_cast<int64_t>(rng() % uint64_t(3 * period)) - period;
                int64_t originV = static_cast<int64_t>(rng() % uint64_t(3 * 256 * int64_t{c.height0})) - 256 * int64_t{c.height0};
                if (trial % 50 == 0) originU += (rng() & 1 ? 1 : -1) * (int64_t{1} << 37);  // near saturation
                if (trial % 70 == 0) originV = (rng() & 1 ? 1 : -1) * (int64_t{1} << 39);
                // Exactly at the saturation boundary of MakeLevelAddressing's precondition.
                if (trial % 90 == 0 && offsetLevel <= 14)
                    originV = (int64_t{1} << 38) - (int64_t{kAddressOffsetLimit} << offsetLevel);
                if (trial % 110 == 0) originU = originV = 0;
                // Offsets mostly within D4's range, sometimes up to the interpolation clamp.
                const int64_t range = trial % 10 == 0 ? (int64_t{1} << 30) : trial % 3 == 0 ? (int64_t{1} << 24)
                                                                                              : (int64_t{1} << 20);
                const size_t n = 1 + rng() % 70;
                const std::vector<int32_t> qu = RandomOffsets(rng, n, range), qv = RandomOffsets(rng, n, range);
                LevelAddressing addressing;
                if (!MakeLevelAddressing(originU, originV, offsetLevel, w, h, c.width0, c.height0, wrapU, &addressing)) {
                    ++declined;
                    continue;
                }
                std::vector<int32_t> buffer(6 * (n + kAddressBlock), -7);
                const size_t s = n + kAddressBlock;
                const TexelAddresses out{buffer.data(),         buffer.data() + s,     buffer.data() + 2 * s,
                                         buffer.data() + 3 * s, buffer.data() + 4 * s, buffer.data() + 5 * s};
                const bool accepted = AddressTexels(addressing, qu.data(), qv.data(), n, out);
                bool wide = false;
                for (size_t k = 0; k < n; ++k)
                    wide = wide || std::abs(qu[k]) > kAddressOffsetLimit || std::abs(qv[k]) > kAddressOffsetLimit;
                if (wide) {
                    rejectedWide += !accepted;
                    CHECK_FALSE(accepted);  // the kernel must notice offsets beyond its bound
                    continue;
                }
                // The same footprints as indices into the level's array and float weights.
                std::vector<uint32_t> offsetBuffer(4 * s, 0xFFFFFFF9u);
                std::vector<float> weightBuffer(2 * s, -7.0f);
                const TexelOffsets offsets{offsetBuffer.data(),         offsetBuffer.data() + s,
                                           offsetBuffer.data() + 2 * s, offsetBuffer.data() + 3 * s,
                                           weightBuffer.data(),         weightBuffer.data() + s};
                const bool fits = int64_t{w} * h <= (int64_t{1} << 30);
                const bool offsetsAccepted = AddressTexelOffsets(addressing, w, h, qu.data(), qv.data(), n, offsets);
                CHECK(offsetsAccepted == (accepted && fits));
                if (!accepted) continue;
                ++fast;
                for (size_t k = 0; k < n; ++k) {
                    const FixedTexcoord t{originU + (int64_t{qu[k]} << offsetLevel), originV + (int64_t{qv[k]} << offsetLevel)};
                    const TexelFootprint want = AddressLevel(t, w, h, c.width0, c.height0, wrapU);
                    const TexelFootprint got{out.i0[k], out.i1[k], out.j0[k], out.j1[k], out.alpha[k], out.beta[k]};
                    ++checked;
                    bool same = got.i0 == want.i0 && got.i1 == want.i1 && got.j0 == want.j0 && got.j1 == want.j1 &&
                                got.alpha == want.alpha && got.beta == want.beta;
                    if (offsetsAccepted) {
                        const auto index = [&](int i, int j) { return 4 * (int64_t{j} * w + i); };
                        ++offsetsChecked;
                        same = same && offsets.o00[k] == index(want.i0, want.j0) && offsets.o10[k] == index(want.i1, want.j0) &&
                               offsets.o01[k] == index(want.i0, want.j1) && offsets.o11[k] == index(want.i1, want.j1) &&
                               offsets.alpha[k] == float(want.alpha) / 256.0f && offsets.beta[k] == float(want.beta) / 256.0f;
                    }
                    if (!same && ++mismatches <= 5) {
                        MESSAGE(target << " " << c.width0 << "x" << c.height0 << " level " << level << " wrap " << wrapU
                                       << " offsetLevel " << offsetLevel << " t = (" << t.u << ", " << t.v << "): got ("
                                       << got.i0 << "," << got.i1 << "," << got.j0 << "," << got.j1 << "," << got.alpha
                                       << "," << got.beta << ") want (" << want.i0 << "," << want.i1 << "," << want.j0
                                       << "," << want.j1 << "," << want.alpha << "," << want.beta << ")");
                    }
                }
            }
        }
        // AddressLevel's +-2^38 saturation of clamped coordinates: offsets at the kernel's
        // bound, with offset levels up to where it must decline, from origins at 0 and at the
        // precondition's boundary.
        for (int offsetLevel = 8; offsetLevel <= 20; ++offsetLevel) {
            const int64_t reach = int64_t{kAddressOffsetLimit} << std::min(offsetLevel, 14);
            for (const int64_t origin : {int64_t{0}, (int64_t{1} << 38) - reach, -(int64_t{1} << 38) + reach}) {
                for (const std::array<int, 2> size : {std::array<int, 2>{1, 1}, std::array<int, 2>{32, 16}}) {
                    LevelAddressing addressing;
                    if (!MakeLevelAddressing(origin, origin, offsetLevel, size[0], size[1], 1 << 20, 1 << 19, false,
                                             &addressing))
                        continue;
                    std::vector<int32_t> x(kAddressBlock + 8, 0);
                    const int32_t edge[8] = {kAddressOffsetLimit,      kAddressOffsetLimit - 1, kAddressOffsetLimit - 77,
                                             -kAddressOffsetLimit,     -kAddressOffsetLimit + 1, -kAddressOffsetLimit + 91,
                                             kAddressOffsetLimit / 2 + 5, -kAddressOffsetLimit / 3};
                    std::copy(edge, edge + 8, x.begin());
                    std::vector<int32_t> buffer(6 * x.size());
                    const size_t s = x.size();
                    const TexelAddresses out{buffer.data(),         buffer.data() + s,     buffer.data() + 2 * s,
                                             buffer.data() + 3 * s, buffer.data() + 4 * s, buffer.data() + 5 * s};
                    if (!AddressTexels(addressing, x.data(), x.data(), 8, out)) continue;
                    for (size_t k = 0; k < 8; ++k) {
                        const FixedTexcoord t{origin + (int64_t{x[k]} << offsetLevel), origin + (int64_t{x[k]} << offsetLevel)};
                        const TexelFootprint want = AddressLevel(t, size[0], size[1], 1 << 20, 1 << 19, false);
                        ++checked;
                        if (out.i0[k] != want.i0 || out.i1[k] != want.i1 || out.j0[k] != want.j0 || out.j1[k] != want.j1 ||
                            out.alpha[k] != want.alpha || out.beta[k] != want.beta) {
                            if (++mismatches <= 5)
                                MESSAGE(target << " saturation edge: offsetLevel " << offsetLevel << " origin " << origin
                                               << " x " << x[k] << ": alpha " << out.alpha[k] << " want " << want.alpha);
                        }
                    }
                }
            }
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
    });
    MESSAGE("texel addressing ran on " << test::Join(ran) << ": " << checked << " pixels checked in " << fast
                                       << " fast batches, " << declined << " declined, " << rejectedWide
                                       << " rejected for wide offsets");
    CHECK(ran.size() > 1);
    CHECK(checked > 100000);
    CHECK(offsetsChecked > 50000);
    CHECK(offsetsChecked < checked);  // levels too large for int32 indices were declined
    CHECK(declined > 0);       // non-power-of-two levels and saturating origins
    CHECK(rejectedWide > 0);
}

TEST_CASE("texture sampler: QuadLods' estimate of 128 log2(m) + 0.5 is within its stated error for every float m with 1 <= m < 2") {
    double worst = 0;
    for (uint32_t mantissa = 0; mantissa < (uint32_t{1} << 23); ++mantissa) {
        const float m = std::bit_cast<float>(mantissa | 0x3F800000u);
        const double exact = 128.0 * std::log2(double(m)) + 0.5;
        worst = std::max(worst, std::fabs(double(LodThresholdEstimate(m)) - exact));
    }
    MESSAGE("max |estimate - 128 log2(m) - 0.5| = " << worst);
    CHECK(worst < double(LodThresholdEstimateError()));
}

TEST_CASE("texture sampler: QuadLods' estimate window flags every threshold, where the estimate alone can be wrong") {
    // At each threshold t_k and the float just below it, the count changes (k, then k - 1): the
    // window must send these to the tables, and the estimate's own floor is wrong at some, so the
    // fallback is needed. Elsewhere floor(y) is right wherever the window does not flag it.
    const Thresholds& table = LodThresholds();
    const float w = LodThresholdEstimateWindow();
    size_t flagged = 0, points = 0, wrongAlone = 0;
    for (int k = 1; k <= 128; ++k) {
        const float t = table.t[size_t(k - 1)];
        for (const float m : {t, std::nextafter(t, 0.0f)}) {
            if (m < 1.0f || m >= 2.0f) continue;
            const int count = m >= t ? k : k - 1;
            const float y = LodThresholdEstimate(m);
            ++points;
            wrongAlone += int(std::floor(y)) != count ? 1 : 0;
            const bool clear = std::floor(y - w) == std::floor(y + w);
            flagged += clear ? 0 : 1;
            if (clear) CHECK(int(std::floor(y)) == count);
        }
    }
    MESSAGE(points << " points beside thresholds: " << flagged << " flagged, " << wrongAlone
                   << " where the estimate's floor alone is wrong");
    CHECK(flagged == points);
    CHECK(wrongAlone > 0);
}

TEST_CASE("texture sampler: the SIMD QuadLods equals LodFromDerivatives and SelectLevels, on every target") {
    size_t checked = 0, declined = 0, minusInfinity = 0, blended = 0, magnified = 0;
    const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
        std::mt19937_64 rng(5150);  // the same cases on every target
        size_t mismatches = 0, wrongVerdicts = 0;
        for (int trial = 0; trial < 3000; ++trial) {
            const size_t quads = 1 + rng() % 70;
            // Every fifth batch magnified throughout (differences of at most 2^(6 - offsetLevel)
            // 1/256 texels: rho2 <= 1/8), where a whole vector can skip the LOD.
            const bool magnifiedBatch = trial % 5 == 1;
            const int offsetLevel = magnifiedBatch ? static_cast<int>(rng() % 7) : static_cast<int>(rng() % 21);
            const int levelCount = static_cast<int>(rng() % 16);
            // Offsets from near neighbours (magnified, level 0) to the whole int32 range, where
            // the differences overflow and the kernel must decline.
            const int64_t range = trial % 11 == 0 ? (int64_t{1} << 31) - 1 : int64_t{1} << (4 + rng() % 24);
            std::vector<int32_t> qu(4 * quads), qv(4 * quads);
            for (size_t q = 0; q < quads; ++q) {
                const int64_t centre = static_cast<int64_t>(rng() % uint64_t(2 * range + 1)) - range;
                const int64_t spread = magnifiedBatch ? int64_t{1} << (6 - offsetLevel) : int64_t{1} << (rng() % 30);
                for (int p = 0; p < 4; ++p) {
                    const int64_t value = p == 0 || rng() % 8 == 0 ? centre
                                                                   : centre + static_cast<int64_t>(rng() % uint64_t(2 * spread + 1)) - spread;
                    const int64_t clamped = std::clamp<int64_t>(value, INT32_MIN, INT32_MAX);
                    (p & 1 ? qv : qu)[4 * q + size_t(p)] = static_cast<int32_t>(clamped);
                    (p & 1 ? qu : qv)[4 * q + size_t(p)] = static_cast<int32_t>(std::clamp<int64_t>(centre - (value - centre), INT32_MIN, INT32_MAX));
                }
            }
            if (trial % 97 == 0) {  // differences exactly at the int32 bounds, both ways
                qu[0] = INT32_MIN, qu[1] = -1, qu[2] = INT32_MAX, qu[3] = 0;
            }
            if (trial % 500 == 0) {
                // Small u differences along x (4q + 1 + trial / 500): rho2 = d^2 2^(2 offsetLevel - 16)
                // exactly.
                for (size_t q = 0; q < quads; ++q) {
                    for (int p = 0; p < 4; ++p) {
                        qu[4 * q + size_t(p)] = (p & 1) ? int32_t(4 * q + 1 + size_t(trial / 500)) : 0;
                        qv[4 * q + size_t(p)] = 0;
                    }
                }
            }
            std::vector<int32_t> lambdas(quads, -7);
            std::vector<LevelSelection> selections(quads, LevelSelection{-7, -7, -7, -7});
            const bool accepted = QuadLods(qu.data(), qv.data(), quads, offsetLevel, levelCount, lambdas.data(), selections.data());
            // The selections alone (no lambda8 wanted: magnified vectors take the short way).
            std::vector<LevelSelection> alone(quads, LevelSelection{-7, -7, -7, -7});
            wrongVerdicts += QuadLods(qu.data(), qv.data(), quads, offsetLevel, levelCount, nullptr, alone.data()) != accepted;
            bool overflows = false;
            for (size_t q = 0; q < quads; ++q) {
                for (const std::vector<int32_t>* x : {&qu, &qv}) {
                    const int32_t* o = x->data() + 4 * q;
                    for (int p : {1, 2}) {
                        const int64_t d = int64_t{o[p]} - o[0];
                        overflows = overflows || d < INT32_MIN || d > INT32_MAX;
                    }
                }
            }
            wrongVerdicts += accepted == overflows;
            if (!accepted) {
                ++declined;
                continue;
            }
            const float scale = std::ldexp(1.0f, offsetLevel - kSubtexelBits);
            for (size_t q = 0; q < quads; ++q) {
                const int32_t* u = qu.data() + 4 * q;
                const int32_t* v = qv.data() + 4 * q;
                const int32_t want = LodFromDerivatives(float(int64_t(u[1]) - u[0]) * scale, float(int64_t(v[1]) - v[0]) * scale,
                                                        float(int64_t(u[2]) - u[0]) * scale, float(int64_t(v[2]) - v[0]) * scale);
                const LevelSelection s = SelectLevels(want, levelCount);
                const LevelSelection& got = selections[q];
                ++checked;
                minusInfinity += want == kLodMinusInfinity;
                blended += s.delta != 0;
                const LevelSelection& gotAlone = alone[q];
                // Quads of the magnified batches where the short way's coarse level (1) shows.
                magnified += magnifiedBatch && levelCount >= 2 && s.fine == 0 && s.delta == 0;
                if (lambdas[q] != want || got.fine != s.fine || got.coarse != s.coarse || got.delta != s.delta ||
                    got.nearest != s.nearest || gotAlone.fine != s.fine || gotAlone.coarse != s.coarse ||
                    gotAlone.delta != s.delta || gotAlone.nearest != s.nearest) {
                    if (++mismatches <= 5)
                        MESSAGE(target << " trial " << trial << " quad " << q << ": lambda8 " << lambdas[q] << " want " << want
                                       << ", fine " << got.fine << " want " << s.fine);
                }
            }
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
        CHECK(wrongVerdicts == 0);  // declined exactly where a difference overflows int32
    });
    MESSAGE("QuadLods ran on " << test::Join(ran) << ": " << checked << " quads checked, " << declined
                               << " batches declined, " << minusInfinity << " at -infinity, " << blended << " blended, "
                               << magnified << " magnified");
    CHECK(magnified > 0);
    CHECK(ran.size() > 1);
    CHECK(checked > 50000);
    CHECK(declined > 0);
    CHECK(minusInfinity > 0);
    CHECK(blended > checked / 10);
}

TEST_CASE("texture sampler: SampleQuads equals SampleTrilinearFixed and SampleBilinearFixed per pixel, on every target") {
    std::mt19937_64 imageRng(61);
    const MipChain pot(RandomImage(256, 128, imageRng));
    const MipChain odd(RandomImage(61, 37, imageRng));
    const MipChainTexels potTexels(pot), oddTexels(odd);
    const ProceduralTexels procedural(FloorChain(1 << 20, 1 << 19));
    const std::vector<const LevelTexels*> sources = {&potTexels, &oddTexels, &procedural};
    size_t pixels = 0;
    const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
        std::mt19937_64 rng(67);
        size_t mismatches = 0, lodMismatches = 0;
        for (const LevelTexels* texels : sources) {
            const int w0 = texels->Width(0), h0 = texels->Height(0);
            for (int trial = 0; trial < 400; ++trial) {
                const bool wrapU = trial & 1, trilinear = trial % 3 != 0;
                const FrameSampler sampler(*texels, wrapU, trilinear);
                FrameSampler::QuadBatch batch;
                batch.offsetLevel = static_cast<int>(trial % 10 == 0 ? rng() % 16 : rng() % 4);
                // Origins inside the texture, and sometimes up to a texture's size outside it.
                const int64_t spanU = 256 * int64_t{w0}, spanV = 256 * int64_t{h0};
                const bool outside = trial % 5 == 0;
                batch.originU = static_cast<int64_t>(rng() % uint64_t(outside ? 3 * spanU : spanU)) - (outside ? spanU : 0);
                batch.originV = static_cast<int64_t>(rng() % uint64_t(outside ? 3 * spanV : spanV)) - (outside ? spanV : 0);
                batch.quads = 1 + rng() % 24;
                // Quads along a row with a footprint scale that changes every few quads, so that
                // runs of one level alternate with level changes.
                std::vector<int32_t> qu(4 * batch.quads + kAddressBlock, 0), qv(qu.size(), 0);
                std::vector<uint8_t> masks(batch.quads);
                QuadFrame out(batch.quads, -1);
                double scale = std::ldexp(1.0, static_cast<int>(rng() % 12) - 3);
                for (size_t q = 0; q < batch.quads; ++q) {
                    if (rng() % 4 == 0) scale = std::ldexp(1.0, static_cast<int>(rng() % 12) - 3) * (1 + (rng() % 256) / 256.0);
                    const double x0 = double(rng() % 20000) - 10000, y0 = double(rng() % 20000) - 10000;
                    for (int p = 0; p < 4; ++p) {
                        const double dx = (p & 1) * scale * 256, dy = (p >> 1) * scale * 256;
                        qu[4 * q + size_t(p)] = static_cast<int32_t>(x0 + dx + double(rng() % 64));
                        qv[4 * q + size_t(p)] = static_cast<int32_t>(y0 + dy + double(rng() % 64));
                    }
                    masks[q] = static_cast<uint8_t>(1 + rng() % 15);
                }
                batch.qu = qu.data();
                batch.qv = qv.data();
                batch.masks = masks.data();
                batch.out = out.Out();
                std::vector<FrameSampler::QuadLod> lods(batch.quads);
                sampler.SampleQuads(batch, lods.data());
                const float scaleToTexels = std::ldexp(1.0f, batch.offsetLevel - 8);
                for (size_t q = 0; q < batch.quads; ++q) {
                    const int32_t* u = qu.data() + 4 * q;
                    const int32_t* v = qv.data() + 4 * q;
                    const int32_t lambda8 = LodFromDerivatives(
                        float(u[1] - u[0]) * scaleToTexels, float(v[1] - v[0]) * scaleToTexels,
                        float(u[2] - u[0]) * scaleToTexels, float(v[2] - v[0]) * scaleToTexels);
                    const LevelSelection s = SelectLevels(lambda8, texels->LevelCount());
                    lodMismatches += lods[q].lambda8 != lambda8 || lods[q].levels.fine != s.fine ||
                                     lods[q].levels.delta != s.delta || lods[q].levels.nearest != s.nearest;
                    for (int p = 0; p < 4; ++p) {
                        const std::array<float, 4>& got = out.At(q, p);
                        if (!(masks[q] & (1 << p))) {
                            mismatches += !SameBits(got, {-1, -1, -1, -1});  // helpers are not written
                            continue;
                        }
                        const FixedTexcoord t{batch.originU + (int64_t{u[p]} << batch.offsetLevel),
                                              batch.originV + (int64_t{v[p]} << batch.offsetLevel)};
                        const std::array<float, 4> want = trilinear ? SampleTrilinearFixed(*texels, s, t, wrapU)
                                                                    : SampleBilinearFixed(*texels, s.nearest, t, wrapU);
                        mismatches += !SameBits(got, want);
                        ++pixels;
                    }
                }
            }
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
        CHECK(lodMismatches == 0);
    });
    MESSAGE("SampleQuads ran on " << test::Join(ran) << ", " << pixels << " pixels");
    CHECK(ran.size() > 1);
}

TEST_CASE("texture sampler: SampleQuads stores nothing past the frame's end, where the next page is not mapped") {
    // A 3 x 3 frame ending at a page boundary with an inaccessible page after it: the quads of its
    // last column and row have pixels past the frame (at the last row's end, past its memory).
    // The quad filter's row stores span two pixels; there they must not be used (an AVX-512
    // masked store faulted on such a page although those lanes were masked off).
    std::mt19937_64 rng(71);
    const MipChain chain(RandomImage(64, 32, rng));
    const MipChainTexels texels(chain);
    const size_t page = size_t(sysconf(_SC_PAGESIZE));
    void* const mapping = mmap(nullptr, 2 * page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    REQUIRE(mapping != MAP_FAILED);
    REQUIRE(mprotect(static_cast<char*>(mapping) + page, page, PROT_NONE) == 0);
    constexpr int kSide = 3;
    float* const frame = reinterpret_cast<float*>(static_cast<char*>(mapping) + page) - 4 * kSide * kSide;
    // Quads at (0, 0), (2, 0), (0, 2), (2, 2), each masked to its pixels inside the frame.
    const std::vector<int32_t> x = {0, 2, 0, 2}, y = {0, 0, 2, 2};
    const std::vector<uint8_t> masks = {0xF, 0x5, 0x3, 0x1};
    std::vector<int32_t> qu(4 * x.size() + kAddressBlock, 0), qv(qu.size(), 0);
    for (size_t q = 0; q < x.size(); ++q) {
        for (int p = 0; p < 4; ++p) {
            qu[4 * q + size_t(p)] = 256 * (3 + 2 * x[q] + (p & 1)) + 77;
            qv[4 * q + size_t(p)] = 256 * (5 + 2 * y[q] + (p >> 1)) + 131;
        }
    }
    // The same quads into a frame with room to spare after it (every store kind allowed).
    std::vector<float> roomy(4 * kSide * (kSide + 2), -1.0f);
    const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
        CAPTURE(target);
        std::fill(frame, frame + 4 * kSide * kSide, -1.0f);
        std::fill(roomy.begin(), roomy.end(), -1.0f);
        const FrameSampler sampler(texels, true, false);
        FrameSampler::QuadBatch batch;
        batch.originU = 256 * 10;
        batch.originV = 256 * 7;
        batch.qu = qu.data();
        batch.qv = qv.data();
        batch.masks = masks.data();
        batch.quads = x.size();
        batch.out = {frame, 4 * kSide, x.data(), y.data(), frame + 4 * kSide * kSide};
        sampler.SampleQuads(batch);  // faults here if a store reaches the next page
        batch.out = {roomy.data(), 4 * kSide, x.data(), y.data(), roomy.data() + roomy.size()};
        sampler.SampleQuads(batch);
        size_t mismatches = 0;
        for (int k = 0; k < 4 * kSide * kSide; ++k) mismatches += std::bit_cast<uint32_t>(frame[k]) != std::bit_cast<uint32_t>(roomy[size_t(k)]);
        CHECK(mismatches == 0);
        // Every pixel of the frame is covered by one quad: nothing is left at -1.
        CHECK(std::count(frame, frame + 4 * kSide * kSide, -1.0f) == 0);
    });
    munmap(mapping, 2 * page);
    CHECK(ran.size() > 1);
}

TEST_CASE("texture sampler: a sampler made under one target samples right under another (the quad filter declines)") {
    // FrameSampler decides at construction whether the AVX-512 quad filter runs; a sampler made
    // under the best target and used under each other one must fall back to the per-pixel
    // filter, not skip the pixels (the kernel benchmark once did exactly that).
    std::mt19937_64 rng(71);
    const MipChain chain(RandomImage(128, 64, rng));
    const MipChainTexels texels(chain);
    const FrameSampler sampler(texels, /*wrapU=*/true, /*trilinear=*/true);
    constexpr size_t kQuads = 16;
    std::vector<int32_t> qu(4 * kQuads + kAddressBlock, 0), qv(qu.size(), 0);
    for (size_t q = 0; q < kQuads; ++q) {
        // LOD 0.5 and up: trilinear quads (the coarse level blended) and magnified ones.
        const int step = q % 2 ? 362 : 64;
        for (int p = 0; p < 4; ++p) {
            qu[4 * q + size_t(p)] = int32_t(int(q) * 700 + (p & 1) * step);
            qv[4 * q + size_t(p)] = int32_t(int(q) * 300 + (p >> 1) * step);
        }
    }
    const int64_t originU = 256 * 5 + 17, originV = 256 * 9 + 3;
    std::vector<uint8_t> masks(kQuads, 0xF);
    const std::vector<std::string> ran = test::ForEachSimdTarget([&](const std::string& target) {
        QuadFrame out(kQuads, std::numeric_limits<float>::quiet_NaN());
        FrameSampler::QuadBatch batch;
        batch.originU = originU;
        batch.originV = originV;
        batch.qu = qu.data();
        batch.qv = qv.data();
        batch.masks = masks.data();
        batch.out = out.Out();
        batch.quads = kQuads;
        std::vector<FrameSampler::QuadLod> lods(kQuads);
        sampler.SampleQuads(batch, lods.data());
        size_t mismatches = 0;
        for (size_t k = 0; k < 4 * kQuads; ++k) {
            const FixedTexcoord t{originU + qu[k], originV + qv[k]};
            mismatches += !SameBits(out.At(k / 4, int(k % 4)), SampleTrilinearFixed(texels, lods[k / 4].levels, t, true));
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
    });
    CHECK(ran.size() > 1);
}
