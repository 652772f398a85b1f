// Tests of the attribute interpolation kernel (R6, R9, R21-R23): the SIMD kernel equals the scalar
// reference bit for bit on every compiled target, reads and writes exactly n elements, reproduces
// vertex values, stays within its rounding bound of the exact interpolant, ignores the caller's
// MXCSR; and EdgeShiftFor's boundaries.
#include "raster/interpolation.h"

#include <doctest/doctest.h>
#include <sys/mman.h>
#include <unistd.h>
#include <xmmintrin.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/fp_env.h"
#include "raster/setup.h"
#include "tests/test_util.h"

using namespace softcam::raster;

namespace {

constexpr int32_t kLimit = int32_t(1) << 30;  // the clamp on u * 256
constexpr float kInf = std::numeric_limits<float>::infinity();

// A batch of pixels of one triangle: its planes and the shifted edge values (SoA).
struct Batch {
    std::string name;
    AttributePlanes planes;
    std::array<std::vector<int32_t>, 3> e;
    size_t Size() const { return e[0].size(); }
    void Add(int32_t e0, int32_t e1, int32_t e2) {
        e[0].push_back(e0);
        e[1].push_back(e1);
        e[2].push_back(e2);
    }
};

struct Quantised {
    std::vector<int32_t> qu, qv;
    bool operator==(const Quantised&) const = default;
};

Quantised Reference(const Batch& b) {
    Quantised q{std::vector<int32_t>(b.Size()), std::vector<int32_t>(b.Size())};
    InterpolateTexcoordsScalar(b.planes, b.e[0].data(), b.e[1].data(), b.e[2].data(), b.Size(),
                               q.qu.data(), q.qv.data());
    return q;
}
Quantised Kernel(const Batch& b) {
    Quantised q{std::vector<int32_t>(b.Size()), std::vector<int32_t>(b.Size())};
    InterpolateTexcoords(b.planes, b.e[0].data(), b.e[1].data(), b.e[2].data(), b.Size(), q.qu.data(),
                         q.qv.data());
    return q;
}

// Pages whose end is followed by an inaccessible page: an array placed at End(n) makes any read
// past its n elements fault.
class GuardedPages {
public:
    GuardedPages() : page_(size_t(sysconf(_SC_PAGESIZE))) {
        void* p = mmap(nullptr, 2 * page_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        REQUIRE(p != MAP_FAILED);
        base_ = static_cast<char*>(p);
        REQUIRE(mprotect(base_ + page_, page_, PROT_NONE) == 0);
    }
    ~GuardedPages() { munmap(base_, 2 * page_); }
    GuardedPages(const GuardedPages&) = delete;
    GuardedPages& operator=(const GuardedPages&) = delete;
    int32_t* End(size_t n) { return reinterpret_cast<int32_t*>(base_ + page_) - n; }

private:
    size_t page_;
    char* base_ = nullptr;
};

float Uniform(std::mt19937_64& rng, float lo, float hi) { return std::uniform_real_distribution<float>(lo, hi)(rng); }
int64_t UniformInt(std::mt19937_64& rng, int64_t lo, int64_t hi) {
    return std::uniform_int_distribution<int64_t>(lo, hi)(rng);
}

// Planes of a triangle with texcoord offsets in [-maxAbs, maxAbs]: perspective (r_i in
// [2^-8, 2^8), p_i = f_i * r_i in float) or screen-linear (r_i = 1, p_i = f_i).
struct Vertices {
    std::array<float, 3> u{}, v{};
};
AttributePlanes MakePlanes(const Vertices& t, const std::array<float, 3>& r) {
    AttributePlanes p;
    for (int i = 0; i < 3; ++i) {
        p.r[i] = r[i];
        p.pu[i] = t.u[i] * r[i];
        p.pv[i] = t.v[i] * r[i];
    }
    return p;
}
std::array<float, 3> RandomR(std::mt19937_64& rng, bool perspective) {
    std::array<float, 3> r{1, 1, 1};
    if (perspective) {
        for (float& x : r) {
            const float mantissa = Uniform(rng, 1.0f, 2.0f);  // separate statements: a fixed order of draws
            x = std::ldexp(mantissa, int(UniformInt(rng, -8, 7)));
        }
    }
    return r;
}
Vertices RandomVertices(std::mt19937_64& rng, float maxAbs) {
    Vertices t;
    for (int i = 0; i < 3; ++i) {
        t.u[i] = Uniform(rng, -maxAbs, maxAbs);
        t.v[i] = Uniform(rng, -maxAbs, maxAbs);
    }
    return t;
}

// Edge values E_i of pixels of a triangle with doubled area A (E0 + E1 + E2 = A): inside pixels
// (all E_i >= 0) or helpers just outside (one E_i < 0), then shifted by the batch's EdgeShiftFor.
void AddRandomPixels(std::mt19937_64& rng, size_t n, bool helpers, Batch* b) {
    const double scale = std::ldexp(1.0, int(UniformInt(rng, 0, 49)));
    const int64_t area = int64_t(scale * Uniform(rng, 1.0f, 2.0f));
    std::vector<std::array<int64_t, 3>> values;
    int64_t maxAbs = 0;
    for (size_t k = 0; k < n; ++k) {
        std::array<int64_t, 3> e{};
        if (helpers && k % 2 == 1) {
            e[0] = -UniformInt(rng, 1, std::max<int64_t>(1, area / 4));
            e[1] = UniformInt(rng, 0, area - e[0]);
        } else {
            e[0] = UniformInt(rng, 0, area);
            e[1] = UniformInt(rng, 0, area - e[0]);
        }
        e[2] = area - e[0] - e[1];
        std::shuffle(e.begin(), e.end(), rng);
        for (int64_t x : e) maxAbs = std::max(maxAbs, x < 0 ? -x : x);
        values.push_back(e);
    }
    const int shift = EdgeShiftFor(maxAbs);
    for (const auto& e : values) b->Add(int32_t(e[0] >> shift), int32_t(e[1] >> shift), int32_t(e[2] >> shift));
}

// A row of a real triangle's bounding box, one pixel wider on each side (so that it has helpers
// and pixels outside), with E exactly as the rasterizer computes them.
bool AddTriangleRow(std::mt19937_64& rng, size_t n, Batch* b) {
    const int side = 256;
    std::array<FixedPoint, 3> corners;
    for (FixedPoint& c : corners) {
        c = {int32_t(UniformInt(rng, 0, side * kSubpixelScale)), int32_t(UniformInt(rng, 0, side * kSubpixelScale))};
    }
    TriangleSetup t;
    if (SetupTriangle(corners, side, side, 0, &t) != SetupResult::Accepted) return false;
    const int y = int(UniformInt(rng, t.bounds.y0, t.bounds.y1 - 1));
    const int x0 = t.bounds.x0 - 1;
    std::vector<std::array<int64_t, 3>> values;
    int64_t maxAbs = 0;
    for (size_t k = 0; k < n; ++k) {
        const auto e = t.EdgeValuesAt(x0 + int(k % size_t(t.bounds.Width() + 2)), y);
        for (int64_t x : e) maxAbs = std::max(maxAbs, x < 0 ? -x : x);
        values.push_back(e);
    }
    const int shift = EdgeShiftFor(maxAbs);
    for (const auto& e : values) b->Add(int32_t(e[0] >> shift), int32_t(e[1] >> shift), int32_t(e[2] >> shift));
    return true;
}

// Random batches of every length 0..70 (partial vectors on every target) and of each kind.
std::vector<Batch> RandomBatches(uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<Batch> batches;
    for (size_t n = 0; n <= 70; ++n) {
        for (const bool perspective : {true, false}) {
            for (int kind = 0; kind < 3; ++kind) {
                Batch b;
                b.name = std::string(perspective ? "perspective" : "linear") +
                         (kind == 0 ? " inside" : kind == 1 ? " helpers" : " triangle row");
                const Vertices vertices = RandomVertices(rng, 4096.0f);
                b.planes = MakePlanes(vertices, RandomR(rng, perspective));
                if (kind == 2) {
                    while (!AddTriangleRow(rng, n, &b)) {}
                } else {
                    AddRandomPixels(rng, n, kind == 1, &b);
                }
                batches.push_back(std::move(b));
            }
        }
    }
    return batches;
}

// Planes and pixels chosen to reach NaN, Inf, clamping, ties, subnormals, and u * 256 next to
// half-integers and +-0.5 (where an emulated NearestInt, trunc(x +- 0.5) with a ties fix as on
// SCALAR and EMU128, is most fragile).
std::vector<Batch> AdversarialBatches() {
    std::vector<Batch> batches;
    const auto add = [&](const std::string& name, const AttributePlanes& planes,
                         const std::vector<std::array<int32_t, 3>>& pixels) {
        Batch b;
        b.name = name;
        b.planes = planes;
        for (const auto& e : pixels) b.Add(e[0], e[1], e[2]);
        batches.push_back(std::move(b));
    };
    const std::vector<std::array<int32_t, 3>> mixed = {
        {0, 0, 0}, {1, -1, 0}, {-1, 1, 0}, {0, 1, -1}, {kLimit, 0, 0}, {0, kLimit, 0}, {0, 0, kLimit},
        {kLimit - 1, 1, 0}, {-kLimit, kLimit, kLimit}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1},
        {3, 5, -7}, {1 << 20, -(1 << 20), 0}, {-1, -1, -1}, {kLimit, -kLimit, 1}, {7, 0, 0},
    };
    AttributePlanes linear;
    linear.pu = {10.0f, -20.0f, 0.25f};
    linear.pv = {1e20f, -1e20f, 3.0f};
    add("den = 0 gives NaN or Inf", linear, mixed);
    AttributePlanes huge;
    huge.r = {1e-30f, 1.0f, 1e-30f};
    huge.pu = {1e30f, -1e30f, 3e38f};
    huge.pv = {-3e38f, 3e38f, 1e-30f};
    add("overflow to Inf and Inf - Inf", huge, mixed);
    AttributePlanes inf;
    inf.r = {1.0f, 2.0f, 4.0f};
    inf.pu = {kInf, 0.0f, -kInf};
    inf.pv = {std::numeric_limits<float>::quiet_NaN(), 1.0f, 1.0f};
    add("Inf and NaN planes", inf, mixed);
    AttributePlanes tiny;
    tiny.r = {1e-40f, 1e-40f, 1e-40f};  // subnormal
    tiny.pu = {1e-40f, 2e-40f, -1e-40f};
    tiny.pv = {1e-38f, 1.0f, 1e-45f};
    add("subnormal planes", tiny, mixed);
    // u * 256 exactly at or next to half-integers: vertex weights (A, 0, 0) with A a power of two
    // keep u = p exactly (linear planes).
    const float halfMinus = std::nextafter(0.5f, 0.0f);  // 0.49999997
    const std::vector<float> near = {halfMinus, 0.5f, std::nextafter(0.5f, 1.0f), 1.5f, 2.5f,
                                     std::nextafter(1.5f, 0.0f), 1e-3f, 8388607.5f, 4194304.5f,
                                     std::nextafter(float(kLimit), 0.0f), float(kLimit), 2e9f};
    for (const float sign : {1.0f, -1.0f}) {
        for (const float x : near) {
            AttributePlanes p;
            p.pu = {sign * x / 256.0f, 0.0f, -sign * x / 256.0f};
            p.pv = {0.0f, sign * x / 256.0f, sign * x / 256.0f};
            add("u * 256 near a half-integer", p, {{1, 0, 0}, {0, 1, 0}, {0, 0, 1 << 29}, {1 << 12, 0, 0}, {0, 0, 0}});
        }
    }
    return batches;
}

int32_t NearestEven(double x) { return int32_t(std::nearbyint(x)); }  // RNE: the default mode

}  // namespace

TEST_CASE("interpolation: the kernel equals the scalar reference on every compiled SIMD target (R9, R22)") {
    std::vector<Batch> batches = RandomBatches(2024);
    const size_t firstAdversarial = batches.size();
    for (Batch& b : AdversarialBatches()) batches.push_back(std::move(b));
    std::vector<Quantised> reference;
    for (const Batch& b : batches) reference.push_back(Reference(b));

    // The reference's own answers for the cases the header defines.
    REQUIRE(batches[firstAdversarial].name == "den = 0 gives NaN or Inf");
    const Quantised& q0 = reference[firstAdversarial];
    CHECK(q0.qu[0] == 0);        // 0/0
    CHECK(q0.qu[1] == kLimit);   // 30/0 = +Inf
    CHECK(q0.qu[2] == -kLimit);  // -30/0
    CHECK(q0.qv[0] == 0);
    CHECK(q0.qv[4] == kLimit);   // 1e20 * 256 clamped
    CHECK(q0.qu[4] == 2560);
    for (size_t i = 0; i < reference.size(); ++i) {
        if (batches[i].name != "u * 256 near a half-integer") continue;
        const int32_t q = reference[i].qu[0], expected = NearestEven(double(batches[i].planes.pu[0]) * 256.0);
        CHECK(q == std::clamp(expected, -kLimit, kLimit));
    }

    GuardedPages pages[3];
    size_t checked = 0;
    const std::vector<std::string> ran = softcam::test::ForEachSimdTarget([&](const std::string& target) {
        size_t mismatches = 0, overwrites = 0, guardedMismatches = 0;
        for (size_t i = 0; i < batches.size(); ++i) {
            const Batch& b = batches[i];
            const size_t n = b.Size();
            // Unaligned inputs (offset by one element) and outputs with sentinels after n.
            constexpr int32_t kSentinel = 0x5A5A5A5A;
            std::array<std::vector<int32_t>, 3> in;
            for (int k = 0; k < 3; ++k) {
                in[k].assign(n + 1, 0);
                std::copy(b.e[k].begin(), b.e[k].end(), in[k].begin() + 1);
            }
            std::vector<int32_t> qu(n + 33, kSentinel), qv(n + 33, kSentinel);
            InterpolateTexcoords(b.planes, in[0].data() + 1, in[1].data() + 1, in[2].data() + 1, n,
                                 qu.data() + 1, qv.data() + 1);
            overwrites += qu[0] != kSentinel || qv[0] != kSentinel;
            for (size_t j = n + 1; j < qu.size(); ++j) overwrites += qu[j] != kSentinel || qv[j] != kSentinel;
            for (size_t j = 0; j < n; ++j) {
                const bool differs = qu[j + 1] != reference[i].qu[j] || qv[j + 1] != reference[i].qv[j];
                if (differs && ++mismatches <= 10) {
                    MESSAGE(target << " " << b.name << " n=" << n << " pixel " << j << ": e = (" << b.e[0][j]
                                   << ", " << b.e[1][j] << ", " << b.e[2][j] << ") kernel (" << qu[j + 1]
                                   << ", " << qv[j + 1] << ") reference (" << reference[i].qu[j] << ", "
                                   << reference[i].qv[j] << ")");
                }
            }
            // Inputs that end where an inaccessible page begins: a read past n would fault.
            int32_t* e[3];
            for (int k = 0; k < 3; ++k) {
                e[k] = pages[k].End(n);
                std::copy(b.e[k].begin(), b.e[k].end(), e[k]);
            }
            std::vector<int32_t> gu(n), gv(n);
            InterpolateTexcoords(b.planes, e[0], e[1], e[2], n, gu.data(), gv.data());
            guardedMismatches += gu != reference[i].qu || gv != reference[i].qv;
            checked += n;
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
        CHECK(overwrites == 0);
        CHECK(guardedMismatches == 0);
    });
    MESSAGE("interpolation kernel ran on: " << softcam::test::Join(ran));
    CHECK(ran.size() > 1);
    CHECK(checked > 10000);
}

TEST_CASE("interpolation: QuadPixelEdges gives every quad pixel's exact edge values on every compiled SIMD target") {
    // Triangles of every size anywhere in the largest frame (far from the origin E's constant term
    // is far beyond int32: the kernel's arithmetic modulo 2^32 must still give the exact value),
    // each with quads at random even positions over its bounds widened by the quad alignment
    // (helpers included), in batches of every length 0..40 (partial vectors on every target).
    constexpr int kFrame = kMaxFramebufferSide;
    std::mt19937_64 rng(4242);
    struct Case {
        TriangleSetup triangle;
        std::vector<int32_t> x, y;
        std::array<std::vector<int32_t>, 3> expected;
    };
    std::vector<Case> cases;
    size_t skippedShifted = 0, farFromOrigin = 0;
    while (cases.size() < 600) {
        const int size = int(UniformInt(rng, 1, 300));
        const int cx = int(UniformInt(rng, size, kFrame - size)), cy = int(UniformInt(rng, size, kFrame - size));
        std::array<FixedPoint, 3> corners;
        for (FixedPoint& c : corners) {
            c = {int32_t(UniformInt(rng, (cx - size) * kSubpixelScale, (cx + size) * kSubpixelScale)),
                 int32_t(UniformInt(rng, (cy - size) * kSubpixelScale, (cy + size) * kSubpixelScale))};
        }
        Case c;
        if (SetupTriangle(corners, kFrame, kFrame, 0, &c.triangle) != SetupResult::Accepted) continue;
        const TriangleSetup& t = c.triangle;
        // The renderer's condition for the kernel: shift 0 over the widened bounds.
        int64_t atOrigin = 0;
        for (const EdgeFunction& e : t.edge) atOrigin = std::max(atOrigin, std::abs(e.AtPixel(0, 0)));
        if (TriangleEdgeShift(t) != 0) {
            ++skippedShifted;
            continue;
        }
        farFromOrigin += atOrigin > std::numeric_limits<int32_t>::max();
        const size_t n = cases.size() % 41;
        for (size_t k = 0; k < n; ++k) {
            c.x.push_back(int32_t(UniformInt(rng, (t.bounds.x0 - 1) / 2, (t.bounds.x1 - 1) / 2) * 2));
            c.y.push_back(int32_t(UniformInt(rng, (t.bounds.y0 - 1) / 2, (t.bounds.y1 - 1) / 2) * 2));
        }
        for (int i = 0; i < 3; ++i) c.expected[size_t(i)].resize(4 * n);
        QuadPixelEdgesScalar(t, c.x.data(), c.y.data(), n, c.expected[0].data(), c.expected[1].data(),
                             c.expected[2].data());
        for (size_t k = 0; k < n; ++k) {
            for (int p = 0; p < 4; ++p) {
                const std::array<int64_t, 3> exact = t.EdgeValuesAt(c.x[k] + (p & 1), c.y[k] + (p >> 1));
                for (size_t i = 0; i < 3; ++i) REQUIRE(c.expected[i][4 * k + size_t(p)] == exact[i]);  // fits int32
            }
        }
        cases.push_back(std::move(c));
    }
    CHECK(farFromOrigin > 300);
    MESSAGE("triangles of shift > 0, not the kernel's: " << skippedShifted);

    size_t checked = 0;
    const std::vector<std::string> ran = softcam::test::ForEachSimdTarget([&](const std::string& target) {
        size_t mismatches = 0, overwrites = 0;
        for (const Case& c : cases) {
            const size_t n = c.x.size();
            constexpr int32_t kSentinel = 0x5A5A5A5A;
            std::array<std::vector<int32_t>, 3> e;
            for (std::vector<int32_t>& v : e) v.assign(4 * n + 80, kSentinel);
            QuadPixelEdges(QuadEdgeEquationsOf(c.triangle), c.x.data(), c.y.data(), n, e[0].data(), e[1].data(),
                           e[2].data());
            for (size_t i = 0; i < 3; ++i) {
                for (size_t j = 0; j < 4 * n; ++j) mismatches += e[i][j] != c.expected[i][j];
                for (size_t j = 4 * n; j < e[i].size(); ++j) overwrites += e[i][j] != kSentinel;
            }
            checked += n;
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
        CHECK(overwrites == 0);
    });
    MESSAGE("quad pixel edge kernel ran on: " << softcam::test::Join(ran));
    CHECK(ran.size() > 1);
    CHECK(checked > 10000);
}

TEST_CASE("interpolation: at a vertex the result is that vertex's value, quantised (R6)") {
    std::mt19937_64 rng(7);
    constexpr double kUnit = 0x1p-24;                 // float's unit roundoff
    constexpr double kGamma4 = 4 * kUnit / (1 - 4 * kUnit);
    size_t exact = 0, grid = 0, ambiguous = 0, roundedAway = 0, total = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        const bool perspective = trial % 2 == 0;
        const Vertices t = RandomVertices(rng, 4096.0f);
        Vertices snapped = t;  // vertex values on the 1/256 grid
        for (int i = 0; i < 3; ++i) {
            snapped.u[i] = std::round(t.u[i] * 256.0f) / 256.0f;
            snapped.v[i] = std::round(t.v[i] * 256.0f) / 256.0f;
        }
        const std::array<float, 3> r = RandomR(rng, perspective);
        for (const bool onGrid : {false, true}) {
            const Vertices& values = onGrid ? snapped : t;
            const AttributePlanes planes = MakePlanes(values, r);
            // The three vertices, with a random doubled area A (already shifted: A < 2^30) and a
            // power of two (A * p and A * r exact).
            const int32_t area = int32_t(UniformInt(rng, 1, kLimit - 1));
            const int32_t power = int32_t(1) << UniformInt(rng, 0, 29);
            for (const int32_t a : {area, power}) {
                const int32_t e0[3] = {a, 0, 0}, e1[3] = {0, a, 0}, e2[3] = {0, 0, a};
                int32_t qu[3], qv[3], su[3], sv[3];
                InterpolateTexcoords(planes, e0, e1, e2, 3, qu, qv);
                InterpolateTexcoordsScalar(planes, e0, e1, e2, 3, su, sv);
                for (int i = 0; i < 3; ++i) {
                    CHECK(qu[i] == su[i]);
                    CHECK(qv[i] == sv[i]);
                    for (const auto& [q, f] : {std::pair{qu[i], values.u[i]}, std::pair{qv[i], values.v[i]}}) {
                        ++total;
                        const double scaled = double(f) * 256.0;  // exact
                        const int32_t expected = NearestEven(scaled);
                        if (!perspective && a == power) {
                            CHECK(q == expected);  // u = p exactly, ties included
                            ++exact;
                        } else if (onGrid) {
                            CHECK(q == expected);  // error < 0.2 of a step from an integer
                            ++grid;
                        } else {
                            // u = f (1 + d), |d| <= gamma4 (p_i = f r_i, A p_i, A r_i, the division;
                            // float(A) cancels): exact unless 256 f is that close to a half-integer.
                            const double toHalf = std::abs(std::abs(scaled - std::floor(scaled)) - 0.5);
                            if (toHalf > std::abs(scaled) * kGamma4 * 1.001) {
                                CHECK(q == expected);
                            } else {
                                // Within rounding of a tie: either neighbour of it.
                                const double below = std::floor(scaled);
                                CHECK((q == below || q == below + 1));
                                ++ambiguous;
                                roundedAway += q != expected;
                            }
                        }
                    }
                }
            }
        }
    }
    MESSAGE("vertex values: " << total << " checked, " << exact << " exact by construction, " << grid
                              << " on the 1/256 grid, " << ambiguous << " within rounding of a tie (of which "
                              << roundedAway << " went to the other neighbour)");
    CHECK(ambiguous * 5 < total);
}

TEST_CASE("interpolation: the scalar reference is within its float rounding bound of the exact interpolant") {
    // With N = sum e_i p_i, D = sum e_i r_i and S_N, S_D the sums of |terms| (all exact in long
    // double: e_i has 31 bits, p_i 24), the float evaluation has |dN| <= g4 S_N, |dD| <= g4 S_D
    // (each term sees float(e_i), a product and at most two sums: 4 roundings), and the division one
    // more rounding u. Then
    //     |u_float - N/D| <= (g4 S_N |D| (1 + u) + |N| |D| u + |N| g4 S_D) / (|D| (|D| - g4 S_D)),
    // * 256 is exact, and NearestInt adds at most 0.5. Inside pixels (all e_i >= 0, r_i > 0) have
    // S_D = D and S_N / D <= max |f_i|, so the bound is about 0.5 + 256 * 9 u max|f_i|: at most 1
    // for |f_i| <= 2^11 texels.
    constexpr long double kUnit = 0x1p-24L;
    constexpr long double kGamma4 = 4 * kUnit / (1 - 4 * kUnit);
    std::mt19937_64 rng(99);
    size_t checked = 0, insideChecked = 0;
    long double worst = 0, worstInside = 0;
    for (int trial = 0; trial < 4000; ++trial) {
        const bool perspective = trial % 2 == 0;
        const float maxAbs = trial % 4 < 2 ? 2048.0f : 4096.0f;
        Batch b;
        const Vertices vertices = RandomVertices(rng, maxAbs);
        b.planes = MakePlanes(vertices, RandomR(rng, perspective));
        const bool helpers = trial % 3 == 0;
        if (trial % 5 == 0) {
            while (!AddTriangleRow(rng, 32, &b)) {}
        } else {
            AddRandomPixels(rng, 32, helpers, &b);
        }
        const Quantised q = Reference(b);
        for (size_t j = 0; j < b.Size(); ++j) {
            for (const bool isU : {true, false}) {
                const auto& p = isU ? b.planes.pu : b.planes.pv;
                long double n = 0, d = 0, sn = 0, sd = 0, maxF = 0;
                bool inside = true;
                for (int i = 0; i < 3; ++i) {
                    const long double e = b.e[i][j];
                    n += e * p[i];
                    d += e * b.planes.r[i];
                    sn += std::fabs(e * p[i]);
                    sd += std::fabs(e * b.planes.r[i]);
                    maxF = std::max(maxF, std::fabs((long double)p[i] / b.planes.r[i]));
                    inside = inside && b.e[i][j] >= 0;
                }
                if (!(std::fabs(d) > 2 * kGamma4 * sd)) continue;  // den lost to cancellation
                const long double exact = n / d;
                const long double boundU =
                    (kGamma4 * sn * std::fabs(d) * (1 + kUnit) + std::fabs(n) * std::fabs(d) * kUnit +
                     std::fabs(n) * kGamma4 * sd) /
                    (std::fabs(d) * (std::fabs(d) - kGamma4 * sd));
                const long double bound = 0.5L + 256 * boundU * (1 + 1e-6L) + 1e-9L;
                if (std::fabs(256 * exact) + bound >= kLimit) continue;  // clamped
                const long double error = std::fabs((isU ? q.qu[j] : q.qv[j]) - 256 * exact);
                CHECK(error <= bound);
                worst = std::max(worst, error);
                ++checked;
                if (inside && maxF <= 2048.001L) {
                    CHECK(error <= 1);
                    worstInside = std::max(worstInside, error);
                    ++insideChecked;
                }
            }
        }
    }
    MESSAGE("reference vs exact interpolant: " << checked << " values, worst |q - 256 u| = " << double(worst)
                                               << "; inside, |f| <= 2^11: " << insideChecked << " values, worst "
                                               << double(worstInside));
    CHECK(checked > 100000);
    CHECK(insideChecked > 50000);
}

TEST_CASE("interpolation: a host MXCSR of round-up with FTZ and DAZ changes nothing (R23)") {
    std::vector<Batch> batches = AdversarialBatches();
    for (Batch& b : RandomBatches(31)) batches.push_back(std::move(b));
    // Exact ties of u * 256 (linear planes, power-of-two weights) that round-up would move.
    Batch ties;
    ties.name = "ties";
    ties.planes.pu = {2.5f / 256, -3.5f / 256, 0.5f / 256};
    ties.planes.pv = {-0.5f / 256, 1024.5f / 256, 7.5f / 256};
    for (int k = 0; k < 30; ++k) {
        ties.Add(1 << k, 0, 0);
        ties.Add(0, 1 << k, 0);
        ties.Add(0, 0, 1 << k);
    }
    batches.push_back(ties);

    std::vector<Quantised> expected;
    for (const Batch& b : batches) expected.push_back(Reference(b));

    constexpr unsigned kRoundUp = 0x4000, kFlushToZero = 0x8000, kDenormalsAreZero = 0x0040;
    const unsigned hostMxcsr = softcam::ScopedFpEnvironment::kMxcsr | kRoundUp | kFlushToZero | kDenormalsAreZero;
    const unsigned saved = _mm_getcsr();
    _mm_setcsr(hostMxcsr);
    volatile float tie = 2.5f;
    const int32_t roundedUp = _mm_cvtss_si32(_mm_set_ss(tie));  // the host mode is in effect
    std::vector<Quantised> scalar;
    for (const Batch& b : batches) scalar.push_back(Reference(b));
    const unsigned afterScalar = _mm_getcsr();
    std::vector<std::vector<Quantised>> simd;
    const std::vector<std::string> ran = softcam::test::ForEachSimdTarget([&](const std::string&) {
        simd.emplace_back();
        for (const Batch& b : batches) simd.back().push_back(Kernel(b));
    });
    const unsigned afterKernel = _mm_getcsr();
    _mm_setcsr(saved);

    CHECK(roundedUp == 3);
    constexpr unsigned kFlags = 0x3F;  // sticky exception flags (the tie above set "inexact")
    CHECK((afterScalar & ~kFlags) == hostMxcsr);  // restored on exit
    CHECK((afterKernel & ~kFlags) == hostMxcsr);
    CHECK(scalar == expected);
    CHECK(simd.size() == ran.size());
    for (size_t t = 0; t < simd.size(); ++t) {
        CAPTURE(ran[t]);
        CHECK(simd[t] == expected);
    }
    // The ties are ties: round-to-nearest-even gives the even neighbour.
    const Quantised& q = expected.back();
    CHECK(q.qu[0] == 2);
    CHECK(q.qu[1] == -4);
    CHECK(q.qu[2] == 0);
    CHECK(q.qv[0] == 0);
    CHECK(q.qv[1] == 1024);
    CHECK(q.qv[2] == 8);
}

TEST_CASE("interpolation: EdgeShiftFor gives the smallest shift that fits |E >> s| below 2^30") {
    constexpr int64_t k30 = int64_t(1) << 30;
    CHECK(EdgeShiftFor(0) == 0);
    CHECK(EdgeShiftFor(1) == 0);
    CHECK(EdgeShiftFor(k30 - 1) == 0);
    CHECK(EdgeShiftFor(k30) == 1);
    CHECK(EdgeShiftFor(2 * k30 - 1) == 1);
    CHECK(EdgeShiftFor(2 * k30) == 2);
    CHECK(EdgeShiftFor(int64_t(1) << 50) == 21);
    CHECK(EdgeShiftFor((int64_t(1) << 50) - 1) == 20);
    CHECK(EdgeShiftFor(std::numeric_limits<int64_t>::max()) == 33);
    std::mt19937_64 rng(5);
    for (int i = 0; i < 10000; ++i) {
        const int bits = int(UniformInt(rng, 1, 63));
        const int64_t m = int64_t(rng() >> bits);
        const int s = EdgeShiftFor(m);
        CHECK((m >> s) < k30);
        if (s > 0) CHECK((m >> (s - 1)) >= k30);
        // Every E with |E| <= m then fits int32 after the shift, negative ones included.
        CHECK((-m >> s) >= -k30);
    }
}
