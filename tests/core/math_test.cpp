// Tests for softcam's deterministic math (core/math.h, DECISIONS D2): accuracy against glibc's libm
// (at most 2 ulp) over random arguments in several ranges per function, the C99 special values,
// exact identities, and a golden hash of the result bits (identical for every compiler, flag set
// and CPU). Set SOFTCAM_DMATH_REPORT=1 to print the measured maximum error of every range.
#include "core/math.h"

#include <doctest/doctest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <utility>

namespace dm = softcam::dmath;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDenormMin = std::numeric_limits<double>::denorm_min();
// The doubles nearest to pi, pi/2, pi/4 and 3pi/4.
constexpr double kPiD = 0x1.921fb54442d18p+1, kPio2D = 0x1.921fb54442d18p+0;
constexpr double kPio4D = 0x1.921fb54442d18p-1, k3Pio4D = 0x1.2d97c7f3321d2p+1;
constexpr int kSamples = 20000;  // per range

// Doubles in ulp order: adjacent doubles map to adjacent integers, -0 and +0 to 0.
std::int64_t Ordered(double x) {
    const auto i = std::bit_cast<std::int64_t>(x);
    return i < 0 ? std::numeric_limits<std::int64_t>::min() - i : i;
}

std::uint64_t UlpDistance(double a, double b) {
    if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b) ? 0 : UINT64_MAX;
    const std::int64_t ia = Ordered(a), ib = Ordered(b);
    return ia > ib ? static_cast<std::uint64_t>(ia) - static_cast<std::uint64_t>(ib)
                   : static_cast<std::uint64_t>(ib) - static_cast<std::uint64_t>(ia);
}

bool SameBits(double a, double b) {
    return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// Deterministic arguments from raw mt19937_64 bits (no implementation-defined distributions, no
// libm), so the same values are drawn everywhere.
class Sampler {
   public:
    explicit Sampler(const std::string& name) : rng_(0x50f7ca3u) {
        for (char c : name) rng_.seed(rng_() ^ static_cast<unsigned char>(c));
    }
    double Unit() { return static_cast<double>(rng_() >> 11) * 0x1p-53; }  // [0, 1)
    double Uniform(double a, double b) { return a + (b - a) * Unit(); }
    double Sign() { return (rng_() & 1) ? -1.0 : 1.0; }
    // |x| log-uniform over the binades [2^lo, 2^hi), with a random sign (subnormal when < 2^-1022).
    double LogUniform(int lo, int hi) {
        const int e = lo + static_cast<int>(rng_() % static_cast<std::uint64_t>(hi - lo));
        return Sign() * std::ldexp(1.0 + Unit(), e);
    }
    std::int64_t Int(std::int64_t lo, std::int64_t hi) {  // [lo, hi]
        return lo + static_cast<std::int64_t>(rng_() % static_cast<std::uint64_t>(hi - lo + 1));
    }
    // The double nearest to k pi/2 for a random k in [1, kMax] (odd k for parity 1, even for 0),
    // moved by up to `ulps` ulps.
    double NearMultipleOfHalfPi(std::int64_t kMax, int ulps, int parity = -1) {
        std::int64_t k = Int(1, kMax);
        if (parity == 1) k |= 1;
        if (parity == 0) k = (k & ~std::int64_t{1}) + 2;
        const auto x = static_cast<double>(static_cast<long double>(k) *
                                           1.57079632679489661923132169163975144L);
        const auto bits = std::bit_cast<std::int64_t>(x) + Int(-ulps, ulps);
        return Sign() * std::bit_cast<double>(bits);
    }

   private:
    std::mt19937_64 rng_;
};

const bool kReport = std::getenv("SOFTCAM_DMATH_REPORT") != nullptr;

// Max ulp distance between ours(x) and ref(x) over kSamples arguments gen(sampler); CHECKs <= 2.
template <class Ours, class Ref, class Gen>
void CheckUlp(const std::string& fn, const std::string& range, Ours ours, Ref ref, Gen gen) {
    Sampler sampler(fn + range);
    std::uint64_t worst = 0;
    double worstX = 0.0;
    for (int i = 0; i < kSamples; ++i) {
        const double x = gen(sampler);
        const std::uint64_t d = UlpDistance(ours(x), ref(x));
        if (d > worst) worst = d, worstX = x;
    }
    if (kReport) {
        std::printf("dmath %-6s %-44s max %llu ulp  (at %a)\n", fn.c_str(), range.c_str(),
                    static_cast<unsigned long long>(worst), worstX);
    }
    const std::string where = fn + " over " + range;
    CAPTURE(where);
    CAPTURE(worstX);
    CHECK(worst <= 2);
}

// Two-argument form for Atan2: gen returns (y, x).
template <class Gen>
void CheckAtan2Ulp(const std::string& range, Gen gen) {
    Sampler sampler("atan2" + range);
    std::uint64_t worst = 0;
    double worstY = 0.0, worstX = 0.0;
    for (int i = 0; i < kSamples; ++i) {
        const auto [y, x] = gen(sampler);
        const std::uint64_t d = UlpDistance(dm::Atan2(y, x), std::atan2(y, x));
        if (d > worst) worst = d, worstY = y, worstX = x;
    }
    if (kReport) {
        std::printf("dmath %-6s %-44s max %llu ulp  (at %a, %a)\n", "Atan2", range.c_str(),
                    static_cast<unsigned long long>(worst), worstY, worstX);
    }
    CAPTURE(range);
    CAPTURE(worstY);
    CAPTURE(worstX);
    CHECK(worst <= 2);
}

double Sin(double x) { return dm::Sin(x); }
double Cos(double x) { return dm::Cos(x); }
double SinOfSinCos(double x) {
    double s, c;
    dm::SinCos(x, &s, &c);
    return s;
}
double CosOfSinCos(double x) {
    double s, c;
    dm::SinCos(x, &s, &c);
    return c;
}
double LibSin(double x) { return std::sin(x); }
double LibCos(double x) { return std::cos(x); }

}  // namespace

TEST_CASE("dmath::Sin, Cos and SinCos are within 2 ulp of libm for tiny to huge arguments") {
    constexpr double kMedium = 0x1p20 * dm::kPi;
    const std::pair<const char*, double (*)(Sampler&)> ranges[] = {
        {"tiny |x| in [2^-1074, 2^-20)", [](Sampler& s) { return s.LogUniform(-1074, -20); }},
        {"[-pi/4, pi/4]", [](Sampler& s) { return s.Uniform(-dm::kPi / 4, dm::kPi / 4); }},
        {"[-2 pi, 2 pi]", [](Sampler& s) { return s.Uniform(-dm::kTwoPi, dm::kTwoPi); }},
        {"[-2^20 pi, 2^20 pi]", [](Sampler& s) { return s.Uniform(-kMedium, kMedium); }},
        {"|x| log-uniform in [2^-20, 2^21]", [](Sampler& s) { return s.LogUniform(-20, 21); }},
        {"within 50 ulp of k pi/2, k < 2^21",
         [](Sampler& s) { return s.NearMultipleOfHalfPi(1 << 21, 50); }},
        {"within 50 ulp of k pi/2, k < 100",
         [](Sampler& s) { return s.NearMultipleOfHalfPi(100, 50); }},
        {"|x| in [3.29e6, 3.30e6] (Payne-Hanek from 3294198)",
         [](Sampler& s) { return s.Sign() * s.Uniform(3.29e6, 3.30e6); }},
        {"beyond 2^20 pi: |x| in [2^21, 2^1024)",
         [](Sampler& s) { return s.LogUniform(21, 1024); }},
    };
    for (const auto& [name, gen] : ranges) {
        CheckUlp("Sin", name, Sin, LibSin, gen);
        CheckUlp("Cos", name, Cos, LibCos, gen);
        CheckUlp("SinCos", std::string(name) + " (sin)", SinOfSinCos, LibSin, gen);
        CheckUlp("SinCos", std::string(name) + " (cos)", CosOfSinCos, LibCos, gen);
    }
    // The double closest to a multiple of pi/2 (Muller, "Elementary Functions", Table 11.1). The
    // expected values are correctly rounded (mpmath, 3000 bits): glibc 2.36 is 8 ulp (cos) and 14
    // ulp (tan) off here at run time, and g++ folds std::cos of a constant with MPFR instead.
    const double hardest = std::ldexp(6381956970095103.0, 797);
    CHECK(SameBits(dm::Sin(hardest), 1.0));
    CHECK(SameBits(dm::Cos(hardest), -0x1.14ae72e6ba22fp-61));
    CHECK(SameBits(dm::Tan(hardest), -0x1.d9ba9a7975636p+60));
}

TEST_CASE("dmath::Sin, Cos and Tan are within 1 ulp of the true value where the reduction cancels most") {
    // Per binade below 2^21, the double nearest a multiple of pi/2 (found from the continued
    // fraction of pi/2), with sin, cos and tan correctly rounded by mpmath at 600 bits. |x - k pi/2|
    // goes down to 2^-60.5, which needs all three Cody-Waite rounds.
    struct Case {
        double x, sin, cos, tan;
    };
    // clang-format off
    const Case cases[] = {
        {0x1.6c6cbc45dc8dep+5, 0x1.0000000000000p+0, -0x1.6d61b58c99c43p-61, -0x1.66b9ebc4850c6p+60},
        {0x1.6c6cbc45dc8dep+6, -0x1.6d61b58c99c43p-60, -0x1.0000000000000p+0, 0x1.6d61b58c99c43p-60},
        {0x1.6c6cbc45dc8dep+7, 0x1.6d61b58c99c43p-59, 0x1.0000000000000p+0, 0x1.6d61b58c99c43p-59},
        {0x1.6c6cbc45dc8dep+8, 0x1.6d61b58c99c43p-58, 0x1.0000000000000p+0, 0x1.6d61b58c99c43p-58},
        {0x1.6c6cbc45dc8dep+9, 0x1.6d61b58c99c43p-57, 0x1.0000000000000p+0, 0x1.6d61b58c99c43p-57},
        {0x1.6c6cbc45dc8dep+10, 0x1.6d61b58c99c43p-56, 0x1.0000000000000p+0, 0x1.6d61b58c99c43p-56},
        {0x1.6c6cbc45dc8dep+11, 0x1.6d61b58c99c43p-55, 0x1.0000000000000p+0, 0x1.6d61b58c99c43p-55},
        {0x1.39c6fd67805a7p+18, -0x1.0000000000000p+0, -0x1.988efe18ff83fp-55, 0x1.40d0d167bccd6p+54},
        {0x1.9eb7148f354d6p+20, 0x1.0000000000000p+0, -0x1.d0afa32c646cap-55, -0x1.1a10d0f282028p+54},
        {0x1.921fb54442d18p+0, 0x1.0000000000000p+0, 0x1.1a62633145c07p-54, 0x1.d02967c31cdb5p+53},
        {0x1.6c6cbc45dc8dep+12, 0x1.6d61b58c99c43p-54, 0x1.0000000000000p+0, 0x1.6d61b58c99c43p-54},
        {0x1.39c6fd67805a7p+19, 0x1.988efe18ff83fp-54, -0x1.0000000000000p+0, -0x1.988efe18ff83fp-54},
    };
    // clang-format on
    for (const Case& c : cases) {
        for (double sign : {1.0, -1.0}) {
            const double x = sign * c.x;
            CAPTURE(x);
            CHECK(UlpDistance(dm::Sin(x), sign * c.sin) <= 1);
            CHECK(UlpDistance(dm::Cos(x), c.cos) <= 1);
            CHECK(UlpDistance(dm::Tan(x), sign * c.tan) <= 1);
        }
    }
}

TEST_CASE("dmath::Tan is within 2 ulp of libm, including next to its poles") {
    const auto tan = [](double x) { return dm::Tan(x); };
    const auto libTan = [](double x) { return std::tan(x); };
    const std::pair<const char*, double (*)(Sampler&)> ranges[] = {
        {"tiny |x| in [2^-1074, 2^-20)", [](Sampler& s) { return s.LogUniform(-1074, -20); }},
        {"[-pi/4, pi/4]", [](Sampler& s) { return s.Uniform(-dm::kPi / 4, dm::kPi / 4); }},
        {"[-pi/2, pi/2]", [](Sampler& s) { return s.Uniform(-dm::kHalfPi, dm::kHalfPi); }},
        {"[-2^20 pi, 2^20 pi]",
         [](Sampler& s) { return s.Uniform(-0x1p20 * dm::kPi, 0x1p20 * dm::kPi); }},
        {"poles: within 20 ulp of odd k pi/2, k < 2^21",
         [](Sampler& s) { return s.NearMultipleOfHalfPi(1 << 21, 20, 1); }},
        {"poles: within 1000 ulp of odd k pi/2, k < 8",
         [](Sampler& s) { return s.NearMultipleOfHalfPi(8, 1000, 1); }},
        {"zeros: within 20 ulp of k pi, k < 2^20",
         [](Sampler& s) { return s.NearMultipleOfHalfPi(1 << 21, 20, 0); }},
        {"|x| in [3.29e6, 3.30e6] (Payne-Hanek from 3294198)",
         [](Sampler& s) { return s.Sign() * s.Uniform(3.29e6, 3.30e6); }},
        {"beyond 2^20 pi: |x| in [2^21, 2^1024)",
         [](Sampler& s) { return s.LogUniform(21, 1024); }},
    };
    for (const auto& [name, gen] : ranges) CheckUlp("Tan", name, tan, libTan, gen);
}

TEST_CASE("dmath::Atan is within 2 ulp of libm from tiny to huge arguments") {
    const auto atan = [](double x) { return dm::Atan(x); };
    const auto libAtan = [](double x) { return std::atan(x); };
    const std::pair<const char*, double (*)(Sampler&)> ranges[] = {
        {"tiny |x| in [2^-1074, 2^-20)", [](Sampler& s) { return s.LogUniform(-1074, -20); }},
        {"[-1, 1]", [](Sampler& s) { return s.Uniform(-1.0, 1.0); }},
        {"[-3, 3] (all reduction intervals)", [](Sampler& s) { return s.Uniform(-3.0, 3.0); }},
        {"|x| log-uniform in [2^-30, 2^70)", [](Sampler& s) { return s.LogUniform(-30, 70); }},
        {"huge |x| in [2^60, 2^1024)", [](Sampler& s) { return s.LogUniform(60, 1024); }},
    };
    for (const auto& [name, gen] : ranges) CheckUlp("Atan", name, atan, libAtan, gen);
}

TEST_CASE("dmath::Atan2 is within 2 ulp of libm in all quadrants and at extreme ratios") {
    using P = std::pair<double, double>;
    CheckAtan2Ulp("all quadrants, |y|, |x| in [2^-10, 2^10)", [](Sampler& s) {
        return P{s.LogUniform(-10, 10), s.LogUniform(-10, 10)};
    });
    CheckAtan2Ulp("unit circle", [](Sampler& s) {
        const double t = s.Uniform(-dm::kPi, dm::kPi);
        return P{std::sin(t), std::cos(t)};
    });
    CheckAtan2Ulp("x = 1", [](Sampler& s) { return P{s.LogUniform(-40, 40), 1.0}; });
    CheckAtan2Ulp("near the negative x axis, |y/x| < 2^-20", [](Sampler& s) {
        return P{s.LogUniform(-80, -20), -s.Uniform(0.5, 4.0)};
    });
    CheckAtan2Ulp("near the y axis, |x/y| < 2^-20", [](Sampler& s) {
        return P{s.LogUniform(-2, 2), s.LogUniform(-80, -22)};
    });
    CheckAtan2Ulp("|y|, |x| anywhere in [2^-1074, 2^1024)", [](Sampler& s) {
        return P{s.LogUniform(-1074, 1024), s.LogUniform(-1074, 1024)};
    });
}

TEST_CASE("dmath::Asin and Acos are within 2 ulp of libm on [-1, 1], also next to +-1") {
    const auto asin = [](double x) { return dm::Asin(x); };
    const auto acos = [](double x) { return dm::Acos(x); };
    const auto libAsin = [](double x) { return std::asin(x); };
    const auto libAcos = [](double x) { return std::acos(x); };
    const std::pair<const char*, double (*)(Sampler&)> ranges[] = {
        {"tiny |x| in [2^-1074, 2^-20)", [](Sampler& s) { return s.LogUniform(-1074, -20); }},
        {"[-0.5, 0.5]", [](Sampler& s) { return s.Uniform(-0.5, 0.5); }},
        {"|x| in [0.5, 0.975]", [](Sampler& s) { return s.Sign() * s.Uniform(0.5, 0.975); }},
        {"[-1, 1]", [](Sampler& s) { return s.Uniform(-1.0, 1.0); }},
        {"near +-1: 1 - |x| in [2^-53, 2^-5)",
         [](Sampler& s) { return s.Sign() * (1.0 - std::fabs(s.LogUniform(-53, -5))); }},
    };
    for (const auto& [name, gen] : ranges) {
        CheckUlp("Asin", name, asin, libAsin, gen);
        CheckUlp("Acos", name, acos, libAcos, gen);
    }
}

TEST_CASE(
    "dmath::Exp2 and Exp are within 2 ulp of libm up to overflow and through the subnormals") {
    const auto exp2 = [](double x) { return dm::Exp2(x); };
    const auto exp = [](double x) { return dm::Exp(x); };
    const auto libExp2 = [](double x) { return std::exp2(x); };
    const auto libExp = [](double x) { return std::exp(x); };
    const std::pair<const char*, double (*)(Sampler&)> ranges2[] = {
        {"tiny |x| in [2^-1074, 2^-20)", [](Sampler& s) { return s.LogUniform(-1074, -20); }},
        {"[-1, 1]", [](Sampler& s) { return s.Uniform(-1.0, 1.0); }},
        {"[-1022, 1024)", [](Sampler& s) { return s.Uniform(-1022.0, 1024.0); }},
        {"near overflow [1020, 1024)", [](Sampler& s) { return s.Uniform(1020.0, 1024.0); }},
        {"subnormal results [-1076, -1020)",
         [](Sampler& s) { return s.Uniform(-1076.0, -1020.0); }},
    };
    for (const auto& [name, gen] : ranges2) CheckUlp("Exp2", name, exp2, libExp2, gen);
    const std::pair<const char*, double (*)(Sampler&)> ranges[] = {
        {"tiny |x| in [2^-1074, 2^-20)", [](Sampler& s) { return s.LogUniform(-1074, -20); }},
        {"[-1, 1]", [](Sampler& s) { return s.Uniform(-1.0, 1.0); }},
        {"[-708, 709.7]", [](Sampler& s) { return s.Uniform(-708.0, 709.7); }},
        {"near overflow [705, 709.79)", [](Sampler& s) { return s.Uniform(705.0, 709.79); }},
        {"subnormal results [-745.2, -705)", [](Sampler& s) { return s.Uniform(-745.2, -705.0); }},
    };
    for (const auto& [name, gen] : ranges) CheckUlp("Exp", name, exp, libExp, gen);
}

TEST_CASE(
    "dmath::Log2 and Log are within 2 ulp of libm near 1, over all normals and for subnormals") {
    const auto log2 = [](double x) { return dm::Log2(x); };
    const auto log = [](double x) { return dm::Log(x); };
    const auto libLog2 = [](double x) { return std::log2(x); };
    const auto libLog = [](double x) { return std::log(x); };
    const std::pair<const char*, double (*)(Sampler&)> ranges[] = {
        {"near 1: 1 + d, |d| in [2^-53, 2^-4)",
         [](Sampler& s) { return 1.0 + s.LogUniform(-53, -4); }},
        {"[0.5, 2]", [](Sampler& s) { return s.Uniform(0.5, 2.0); }},
        {"(0, 10]", [](Sampler& s) { return 10.0 - s.Uniform(0.0, 10.0); }},
        {"normals [2^-1022, 2^1024)",
         [](Sampler& s) { return std::fabs(s.LogUniform(-1022, 1024)); }},
        {"subnormals [2^-1074, 2^-1022)",
         [](Sampler& s) { return std::fabs(s.LogUniform(-1074, -1022)); }},
    };
    for (const auto& [name, gen] : ranges) {
        CheckUlp("Log2", name, log2, libLog2, gen);
        CheckUlp("Log", name, log, libLog, gen);
    }
}

TEST_CASE("dmath trigonometric functions follow C99 for zeros, infinities and NaN") {
    for (double z : {0.0, -0.0}) {
        CHECK(SameBits(dm::Sin(z), z));
        CHECK(SameBits(dm::Tan(z), z));
        CHECK(SameBits(dm::Atan(z), z));
        CHECK(SameBits(dm::Asin(z), z));
        CHECK(dm::Cos(z) == 1.0);
        double s = 1, c = 0;
        dm::SinCos(z, &s, &c);
        CHECK(SameBits(s, z));
        CHECK(c == 1.0);
        CHECK(SameBits(dm::Sin(z * kDenormMin), z * kDenormMin));
    }
    CHECK(SameBits(dm::Sin(kDenormMin), kDenormMin));
    CHECK(SameBits(dm::Tan(-kDenormMin), -kDenormMin));
    for (double v : {kInf, -kInf, kNaN}) {
        CHECK(std::isnan(dm::Sin(v)));
        CHECK(std::isnan(dm::Cos(v)));
        CHECK(std::isnan(dm::Tan(v)));
        double s = 0, c = 0;
        dm::SinCos(v, &s, &c);
        CHECK(std::isnan(s));
        CHECK(std::isnan(c));
    }
    CHECK(SameBits(dm::Atan(kInf), kPio2D));
    CHECK(SameBits(dm::Atan(-kInf), -kPio2D));
    CHECK(std::isnan(dm::Atan(kNaN)));
    for (double v : {1.0000000000000002, -1.0000000000000002, 2.0, -1e300, kInf, -kInf, kNaN}) {
        CAPTURE(v);
        CHECK(std::isnan(dm::Asin(v)));
        CHECK(std::isnan(dm::Acos(v)));
    }
    CHECK(SameBits(dm::Asin(1.0), kPio2D));
    CHECK(SameBits(dm::Asin(-1.0), -kPio2D));
    CHECK(SameBits(dm::Acos(1.0), 0.0));
    CHECK(SameBits(dm::Acos(-1.0), kPiD));
    CHECK(SameBits(dm::Acos(0.0), kPio2D));
    CHECK(SameBits(dm::Acos(-0.0), kPio2D));
}

TEST_CASE("dmath::Atan2 follows C99 Annex F on the axes and at infinities") {
    struct Case {
        double y, x, expected;
    };
    const Case cases[] = {
        {0.0, 1.0, 0.0},          {-0.0, 1.0, -0.0},        {0.0, 0.0, 0.0},
        {-0.0, 0.0, -0.0},        {0.0, -0.0, kPiD},        {-0.0, -0.0, -kPiD},
        {0.0, -1.0, kPiD},        {-0.0, -1.0, -kPiD},      {0.0, 5e-324, 0.0},
        {-0.0, -1e300, -kPiD},    {1.0, 0.0, kPio2D},       {1.0, -0.0, kPio2D},
        {-1.0, 0.0, -kPio2D},     {-1e-300, -0.0, -kPio2D}, {1.0, kInf, 0.0},
        {-1.0, kInf, -0.0},       {1.0, -kInf, kPiD},       {-1.0, -kInf, -kPiD},
        {kInf, 1.0, kPio2D},      {kInf, -1.0, kPio2D},     {-kInf, 1e300, -kPio2D},
        {kInf, kInf, kPio4D},     {-kInf, kInf, -kPio4D},   {kInf, -kInf, k3Pio4D},
        {-kInf, -kInf, -k3Pio4D}, {0.0, kInf, 0.0},         {-0.0, -kInf, -kPiD},
        {kInf, 0.0, kPio2D},      {1.0, 1.0, kPio4D},       {-1.0, -1.0, -k3Pio4D},
        {1e300, 1e-300, kPio2D},  {-1e-300, 1e300, -0.0},   {1e-300, -1e300, kPiD},
    };
    for (const Case& c : cases) {
        CAPTURE(c.y);
        CAPTURE(c.x);
        CHECK(SameBits(dm::Atan2(c.y, c.x), c.expected));
        CHECK(SameBits(dm::Atan2(c.y, c.x), std::atan2(c.y, c.x)));
    }
    for (double v : {0.0, 1.0, -kInf}) {
        CHECK(std::isnan(dm::Atan2(kNaN, v)));
        CHECK(std::isnan(dm::Atan2(v, kNaN)));
    }
}

TEST_CASE("dmath exponentials and logarithms follow C99 at the ends of their domains") {
    CHECK(std::isnan(dm::Exp2(kNaN)));
    CHECK(std::isnan(dm::Exp(kNaN)));
    CHECK(dm::Exp2(kInf) == kInf);
    CHECK(dm::Exp(kInf) == kInf);
    CHECK(SameBits(dm::Exp2(-kInf), 0.0));
    CHECK(SameBits(dm::Exp(-kInf), 0.0));
    CHECK(dm::Exp2(1024.0) == kInf);
    CHECK(dm::Exp2(1e300) == kInf);
    CHECK(dm::Exp(709.8) == kInf);
    CHECK(dm::Exp(1e300) == kInf);
    CHECK(dm::Exp2(1023.9999999999999) == std::exp2(1023.9999999999999));  // finite, near DBL_MAX
    CHECK(dm::Exp(709.78) == std::exp(709.78));
    CHECK(dm::Exp2(-1074.0) == kDenormMin);
    CHECK(dm::Exp2(-1074.5) == kDenormMin);   // 2^-1074.5 rounds up
    CHECK(SameBits(dm::Exp2(-1075.0), 0.0));  // tie to even
    CHECK(SameBits(dm::Exp2(-1076.0), 0.0));
    CHECK(SameBits(dm::Exp2(-1e300), 0.0));
    CHECK(dm::Exp(-745.1) == kDenormMin);
    CHECK(SameBits(dm::Exp(-746.0), 0.0));
    CHECK(SameBits(dm::Exp(-1e300), 0.0));
    CHECK(dm::Exp2(0.0) == 1.0);
    CHECK(dm::Exp2(-0.0) == 1.0);
    CHECK(dm::Exp(0.0) == 1.0);
    CHECK(dm::Exp(-0.0) == 1.0);

    for (auto* log : {&dm::Log2, &dm::Log}) {
        CHECK(log(0.0) == -kInf);
        CHECK(log(-0.0) == -kInf);
        CHECK(log(kInf) == kInf);
        CHECK(std::isnan(log(kNaN)));
        CHECK(std::isnan(log(-1.0)));
        CHECK(std::isnan(log(-kDenormMin)));
        CHECK(std::isnan(log(-kInf)));
        CHECK(SameBits(log(1.0), 0.0));
    }
    CHECK(dm::Log2(kDenormMin) == -1074.0);
    CHECK(UlpDistance(dm::Log2(std::numeric_limits<double>::max()), 1024.0) <= 1);
    CHECK(UlpDistance(dm::Log(kDenormMin), std::log(kDenormMin)) <= 1);
}

TEST_CASE("dmath::Exp2 of integers and dmath::Log2 of powers of two are exact") {
    for (int n = -1074; n <= 1023; ++n) {
        CAPTURE(n);
        const double p = std::ldexp(1.0, n);
        REQUIRE(dm::Exp2(static_cast<double>(n)) == p);
        REQUIRE(dm::Log2(p) == static_cast<double>(n));
    }
    CHECK(dm::Exp2(1.0) == 2.0);
    CHECK(dm::Exp2(-1.0) == 0.5);
}

TEST_CASE("dmath gives the exact doubles nearest pi, pi/2 and pi/4 where they are the answer") {
    CHECK(SameBits(dm::Sin(0.0), 0.0));
    CHECK(dm::Cos(0.0) == 1.0);
    CHECK(SameBits(dm::Atan2(0.0, 1.0), 0.0));
    CHECK(SameBits(dm::Atan2(1.0, 0.0), kPio2D));
    CHECK(SameBits(dm::Atan2(0.0, -1.0), kPiD));
    CHECK(SameBits(dm::Atan(1.0), kPio4D));
    CHECK(SameBits(dm::Atan(-1.0), -kPio4D));
    CHECK(SameBits(dm::Asin(1.0), kPio2D));
    CHECK(SameBits(dm::Acos(-1.0), kPiD));
    CHECK(SameBits(dm::Acos(0.0), kPio2D));
    CHECK(dm::kPi == kPiD);
    CHECK(dm::kHalfPi == kPio2D);
    CHECK(dm::Exp(1.0) == std::exp(1.0));
    CHECK(dm::Log(0x1.5bf0a8b145769p+1) == 1.0);  // ln(e) with e the double nearest
}

TEST_CASE("dmath::Sin^2 + Cos^2 is 1 within 2 ulp and |Sin|, |Cos| never exceed 1") {
    Sampler sampler("pythagoras");
    double worst = 0.0;
    for (int i = 0; i < kSamples; ++i) {
        const double x = i % 2 ? sampler.Uniform(-0x1p20 * dm::kPi, 0x1p20 * dm::kPi)
                               : sampler.LogUniform(-30, 1024);
        double s, c;
        dm::SinCos(x, &s, &c);
        REQUIRE(SameBits(s, dm::Sin(x)));  // SinCos shares the reduction, not the result
        REQUIRE(SameBits(c, dm::Cos(x)));
        REQUIRE(std::fabs(s) <= 1.0);
        REQUIRE(std::fabs(c) <= 1.0);
        worst = std::fmax(worst, std::fabs((s * s + c * c) - 1.0));
    }
    if (kReport) std::printf("dmath |sin^2 + cos^2 - 1| max %a\n", worst);
    CHECK(worst <= 0x1p-52);
}

TEST_CASE("dmath::Asin(Sin(x)) and Atan(Tan(x)) give back x on [-pi/2, pi/2]") {
    Sampler sampler("round trip");
    for (int i = 0; i < kSamples; ++i) {
        const double x = sampler.Uniform(-dm::kHalfPi, dm::kHalfPi);
        CAPTURE(x);
        // asin is ill-conditioned next to +-1: an ulp in sin(x) moves asin by ulp/cos(x), at most
        // by sqrt(2 ulp) ~ 2^-26 (cos x ~ 2^-26 there).
        const double tol = 4.0 * std::ldexp(1.0, std::ilogb(x) - 52) +
                           std::fmin(0x1p-51 / std::fabs(std::cos(x)), 0x1p-25);
        CHECK(std::fabs(dm::Asin(dm::Sin(x)) - x) <= tol);
        CHECK(std::fabs(dm::Atan(dm::Tan(x)) - x) <= 4.0 * std::ldexp(1.0, std::ilogb(x) - 52));
    }
}

TEST_CASE(
    "dmath results match the golden hash, so every compiler and flag set gives the same bits") {
    // FNV-1a over the result bits of every function on fixed arguments. A change here means the
    // results changed: on purpose (update the hash) or by a compiler/flag difference (a bug, D2).
    std::uint64_t hash = 0xcbf29ce484222325ull;
    const auto add = [&](double v) {
        std::uint64_t bits = std::bit_cast<std::uint64_t>(v);
        for (int b = 0; b < 8; ++b, bits >>= 8) hash = (hash ^ (bits & 0xff)) * 0x100000001b3ull;
    };
    Sampler sampler("golden");
    for (int i = 0; i < 4000; ++i) {
        const double a = sampler.LogUniform(-40, 40), u = sampler.Uniform(-1.0, 1.0);
        const double big = sampler.LogUniform(20, 1024), e = sampler.Uniform(-1080.0, 1030.0);
        double s, c;
        dm::SinCos(a, &s, &c);
        for (double v : {dm::Sin(a),
                         dm::Cos(a),
                         s,
                         c,
                         dm::Tan(a),
                         dm::Sin(big),
                         dm::Cos(big),
                         dm::Tan(big),
                         dm::Atan(a),
                         dm::Atan2(a, u),
                         dm::Atan2(u, a),
                         dm::Asin(u),
                         dm::Acos(u),
                         dm::Exp2(e),
                         dm::Exp(e * 0.69),
                         dm::Exp(u),
                         dm::Log2(std::fabs(a)),
                         dm::Log(std::fabs(a)),
                         dm::Log2(std::fabs(big)),
                         dm::Log(1.0 + u * 0x1p-20)}) {
            add(v);
        }
    }
    if (kReport)
        std::printf("dmath golden hash 0x%016llx\n", static_cast<unsigned long long>(hash));
    CHECK(hash == 0x5a314548fcfc1d3aull);
}
