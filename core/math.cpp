// softcam's deterministic double-precision math (DECISIONS D2); the contract is in core/math.h.
//
// Where things come from. The kernels, their minimax polynomial coefficients and the special-case
// logic follow Sun's fdlibm 5.3, in the forms kept by FreeBSD msun and musl (file names below).
// Its notice, which we preserve as it asks:
//   Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//   Developed at SunPro, a Sun Microsystems, Inc. business.
//   Permission to use, copy, modify, and distribute this software is freely granted,
//   provided that this notice is preserved.
// Each coefficient is written as a hex float with exactly the bits of fdlibm's decimal literal (and
// of the hex words in its comments). Exp/Exp2 and the large-argument reduction are our own; their
// constants (the 2/pi bits, 2^(j/32), the pi/2 and ln2 splits) were generated with mpmath at 2000
// bits, and the Exp polynomial is plain Taylor (1/k!).
//
// Why the bits are the same everywhere: only +, -, *, /, sqrt and integer/bit operations, each
// rounded on its own (the build uses -ffp-contract=off and no -ffast-math; nothing here calls fma
// or a libm transcendental), evaluated in the order written. x86-64 doubles are SSE2, so no
// compiler, optimisation level or CPU can change a result under the default rounding mode.
// FTZ/DAZ (RASTER_RULES R23) only affect subnormal arguments and results.
#include "core/math.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

namespace softcam::dmath {
namespace {

using U32 = std::uint32_t;
using U64 = std::uint64_t;
__extension__ typedef unsigned __int128 U128;  // GCC and clang on x86-64

U64 Bits(double x) { return std::bit_cast<U64>(x); }
double FromBits(U64 b) { return std::bit_cast<double>(b); }
// fdlibm's (high word & 0x7fffffff): |x| compared by ranges of its top 32 bits.
U32 HighAbs(double x) { return static_cast<U32>(Bits(x) >> 32) & 0x7fffffffu; }
int BiasedExponent(double x) { return static_cast<int>(Bits(x) >> 52) & 0x7ff; }
double ClearLow32(double x) { return FromBits(Bits(x) & 0xffffffff00000000ull); }
double Pow2(int e) { return FromBits(static_cast<U64>(e + 1023) << 52); }  // e in [-1022, 1023]
constexpr double kInf = std::numeric_limits<double>::infinity();
// (v + kRoundMagic) - kRoundMagic is v rounded to the nearest integer (ties to even), |v| < 2^51.
constexpr double kRoundMagic = 0x1.8p52;
constexpr double kPio2Hi = 0x1.921fb54442d18p+0;  // pi/2 = kPio2Hi + kPio2Lo
constexpr double kPio2Lo = 0x1.1a62633145c07p-54;

// ---- Reduction x = n pi/2 + (y[0] + y[1]), |y[0] + y[1]| <= ~pi/4 (fdlibm e_rem_pio2.c) ----

// Cody-Waite: P1, P2, P3 are the first three 32-bit pieces of pi/2, so fn*Pk is exact for
// |fn| < 2^21, i.e. |x| < 2^20 pi; PkT is the double nearest pi/2 - (P1 + ... + Pk).
constexpr double kInvPio2 = 0x1.45f306dc9c883p-1;
constexpr double kP1 = 0x1.921fb544p+0, kP1t = 0x1.0b4611a626331p-34;
constexpr double kP2 = 0x1.0b4611a6p-34, kP2t = 0x1.3198a2e037073p-69;
constexpr double kP3 = 0x1.3198a2ep-69, kP3t = 0x1.b839a252049c1p-104;
constexpr double kMediumLimit = 3294198.0;  // < 2^20 pi = 3294198.99...

// Bits of 2/pi = sum over i >= 1 of b_i 2^-i, 64 per word after a leading zero word, so that bit
// i sits at bit position i + 63 of the array (position 0 = top bit of word 0).
// clang-format off
constexpr U64 kTwoOverPi[20] = {
    0x0000000000000000, 0xa2f9836e4e441529, 0xfc2757d1f534ddc0, 0xdb6295993c439041,
    0xfe5163abdebbc561, 0xb7246e3a424dd2e0, 0x06492eea09d1921c, 0xfe1deb1cb129a73e,
    0xe88235f52ebb4484, 0xe99c7026b45f7e41, 0x3991d639835339f4, 0x9c845f8bbdf9283b,
    0x1ff897ffde05980f, 0xef2f118b5a0a6d1f, 0x6d367ecf27cb09b7, 0x4f463f669e5fea2d,
    0x7527bac7ebe5f17b, 0x3d0739f78a5292ea, 0x6bfb5fb11f8d5d08, 0x56033046fc7b6bab};
// clang-format on
constexpr double kQ1 = 0x1.921fb54p+0, kQ2 = 0x1.10b4611a62633p-30;  // pi/2, 27 bits + rest

// Payne-Hanek for finite |x| >= kMediumLimit: exact to ~2^-128 in the fraction, so every finite
// double is reduced correctly (the closest double to a multiple of pi/2 leaves |y| ~ 2^-61).
// |x| = m 2^e with m < 2^53. Bit i of 2/pi contributes m 2^(e-i), a multiple of 4 (a whole
// turn) when i <= e - 2, so a 192-bit window B from bit s = e - 1 gives x 2/pi mod 4 =
// (m B mod 2^192) 2^-190, up to < 2^-137 from the bits after the window.
int RemPio2Large(double x, double* y) {
    const U64 bits = Bits(x);
    const int e = BiasedExponent(x) - 1075;  // >= -31 here
    const U64 m = (bits & ((U64{1} << 52) - 1)) | (U64{1} << 52);
    const int pos = e - 1 + 63, j = pos >> 6, sh = pos & 63;  // j <= 16
    auto word = [&](int k) {
        return sh == 0 ? kTwoOverPi[k] : (kTwoOverPi[k] << sh) | (kTwoOverPi[k + 1] >> (64 - sh));
    };
    const U128 t0 = static_cast<U128>(m) * word(j + 2);
    const U128 t1 = static_cast<U128>(m) * word(j + 1) + (t0 >> 64);
    const U64 r2 = m * word(j) + static_cast<U64>(t1 >> 64);  // mod 2^64
    const U64 r1 = static_cast<U64>(t1), r0 = static_cast<U64>(t0);
    int n = static_cast<int>(r2 >> 62);
    // The next 128 bits are the fraction of a quadrant, f 2^-128 in [0, 1); round n to nearest.
    U128 f = (static_cast<U128>((r2 << 2) | (r1 >> 62)) << 64) | ((r1 << 2) | (r0 >> 62));
    const bool negative = (f >> 127) != 0;
    if (negative) {
        n += 1;
        f = ~f + 1;  // |fraction - 1|
    }
    double y0 = 0.0, y1 = 0.0;
    if (f != 0) {
        const U64 fhi = static_cast<U64>(f >> 64);
        const int lz =
            fhi != 0 ? std::countl_zero(fhi) : 64 + std::countl_zero(static_cast<U64>(f));
        f <<= lz;
        // fraction = fh + fl, fh with 26 bits so that fh*kQ1 is exact, fl the next 53 bits.
        const double fh = std::ldexp(static_cast<double>(static_cast<U64>(f >> 102)), -26 - lz);
        const double fl = std::ldexp(
            static_cast<double>(static_cast<U64>(f >> 49) & ((U64{1} << 53) - 1)), -79 - lz);
        const double hi = fh * kQ1, lo = fh * kQ2 + fl * kPio2Hi;
        y0 = hi + lo;
        y1 = (hi - y0) + lo;
    }
    const bool flip = negative != (x < 0);
    y[0] = flip ? -y0 : y0;
    y[1] = flip ? -y1 : y1;
    return x < 0 ? -n : n;
}

// For |x| > pi/4, finite. Below kMediumLimit: fdlibm's medium case with up to three Cody-Waite
// rounds (85, 117, ~150 bits of pi/2). x - fn*P1 is exact (fn*P1 is exact and within a factor 2
// of x). A round is only wrong by cancellation, seen as y[0] being much smaller than x: more than
// 2^16 (round 1) or 2^49 (round 2) below it, the next round is taken; each leaves a relative
// error below 2^-65 in y.
int RemPio2(double x, double* y) {
    if (!(std::fabs(x) < kMediumLimit)) return RemPio2Large(x, y);
    const double fn = (x * kInvPio2 + kRoundMagic) - kRoundMagic;
    const int ex = BiasedExponent(x);
    double r = x - fn * kP1;
    double w = fn * kP1t;
    y[0] = r - w;
    if (ex - BiasedExponent(y[0]) > 16) {
        double t = r;
        w = fn * kP2;
        r = t - w;
        w = fn * kP2t - ((t - r) - w);
        y[0] = r - w;
        if (ex - BiasedExponent(y[0]) > 49) {
            t = r;
            w = fn * kP3;
            r = t - w;
            w = fn * kP3t - ((t - r) - w);
            y[0] = r - w;
        }
    }
    y[1] = (r - y[0]) - w;
    return static_cast<int>(fn);
}

// ---- Kernels on [-pi/4, pi/4]; y is the tail of the reduced argument ----

// sin: fdlibm k_sin.c. sin(x) ~ x + S1 x^3 + ... + S6 x^13 (minimax, |error| <= 2^-58 on
// [-pi/4, pi/4]), plus the first-order tail correction y cos(x) ~ y (1 - x^2/2).
double KernelSin(double x, double y) {
    constexpr double kS1 = -0x1.5555555555549p-3, kS2 = 0x1.111111110f8a6p-7,
                     kS3 = -0x1.a01a019c161d5p-13, kS4 = 0x1.71de357b1fe7dp-19,
                     kS5 = -0x1.ae5e68a2b9cebp-26, kS6 = 0x1.5d93a5acfd57cp-33;
    const double z = x * x, v = z * x;
    const double r = kS2 + z * (kS3 + z * (kS4 + z * (kS5 + z * kS6)));
    return x - ((z * (0.5 * y - v * r) - y) - v * kS1);
}

// cos: fdlibm k_cos.c (FreeBSD's revision). cos(x) ~ 1 - x^2/2 + C1 x^4 + ... + C6 x^14 (minimax,
// |error| <= 2^-58), with 1 - x^2/2 summed in two parts to keep the last bit.
double KernelCos(double x, double y) {
    constexpr double kC1 = 0x1.555555555554cp-5, kC2 = -0x1.6c16c16c15177p-10,
                     kC3 = 0x1.a01a019cb1590p-16, kC4 = -0x1.27e4f809c52adp-22,
                     kC5 = 0x1.1ee9ebdb4b1c4p-29, kC6 = -0x1.8fae9be8838d4p-37;
    const double z = x * x, w = z * z;
    const double r = z * (kC1 + z * (kC2 + z * kC3)) + w * w * (kC4 + z * (kC5 + z * kC6));
    const double hz = 0.5 * z, one = 1.0 - hz;
    return one + (((1.0 - one) - hz) + (z * r - x * y));
}

// tan (odd = 0) or -1/tan (odd = 1): fdlibm k_tan.c as revised in musl. tan(x) ~ x + T0 x^3 +
// ... + T12 x^27 (minimax on [0, 0.67434], |error| <= 2^-59.2); above 0.6744 it uses
// tan(pi/4 - x') = (1 - tan x')/(1 + tan x'). -1/(x + r) is formed from split parts so that it
// too stays within 1 ulp. Near a pole (tiny reduced argument) the result is large but finite.
double KernelTan(double x, double y, int odd) {
    constexpr double kT[13] = {0x1.5555555555563p-2,  0x1.111111110fe7ap-3,  0x1.ba1ba1bb341fep-5,
                               0x1.664f48406d637p-6,  0x1.226e3e96e8493p-7,  0x1.d6d22c9560328p-9,
                               0x1.7dbc8fee08315p-10, 0x1.344d8f2f26501p-11, 0x1.026f71a8d1068p-12,
                               0x1.47e88a03792a6p-14, 0x1.2b80f32f0a7e9p-14, -0x1.375cbdb605373p-16,
                               0x1.b2a7074bf7ad4p-16};
    constexpr double kPio4 = 0x1.921fb54442d18p-1, kPio4Lo = 0x1.1a62633145c07p-55;
    const bool big = HighAbs(x) >= 0x3fe59428;  // |x| >= 0.6744
    const bool sign = x < 0;
    if (big) {
        if (sign) {
            x = -x;
            y = -y;
        }
        x = (kPio4 - x) + (kPio4Lo - y);
        y = 0.0;
    }
    const double z = x * x, w = z * z;
    double r = kT[1] + w * (kT[3] + w * (kT[5] + w * (kT[7] + w * (kT[9] + w * kT[11]))));
    double v = z * (kT[2] + w * (kT[4] + w * (kT[6] + w * (kT[8] + w * (kT[10] + w * kT[12])))));
    const double s = z * x;
    r = y + z * (s * (r + v) + y) + s * kT[0];
    const double t = x + r;
    if (big) {
        const double one = odd ? -1.0 : 1.0;
        v = one - 2.0 * (x + (r - t * t / (t + one)));
        return sign ? -v : v;
    }
    if (!odd) return t;
    const double t0 = ClearLow32(t);
    v = r - (t0 - x);  // t0 + v = x + r
    const double a = -1.0 / t, a0 = ClearLow32(a);
    return a0 + a * (1.0 + a0 * t0 + a0 * v);
}

// asin/acos rational kernel (fdlibm e_asin.c): asin(x) = x + x^3 R(x^2), R = P/Q a minimax fit
// with |error| < 2^-58.75 on [0, 0.25].
double AsinR(double z) {
    constexpr double kPS0 = 0x1.5555555555555p-3, kPS1 = -0x1.4d61203eb6f7dp-2,
                     kPS2 = 0x1.9c1550e884455p-3, kPS3 = -0x1.48228b5688f3bp-5,
                     kPS4 = 0x1.9efe07501b288p-11, kPS5 = 0x1.23de10dfdf709p-15;
    constexpr double kQS1 = -0x1.33a271c8a2d4bp+1, kQS2 = 0x1.02ae59c598ac8p+1,
                     kQS3 = -0x1.6066c1b8d0159p-1, kQS4 = 0x1.3b8c5b12e9282p-4;
    const double p = z * (kPS0 + z * (kPS1 + z * (kPS2 + z * (kPS3 + z * (kPS4 + z * kPS5)))));
    const double q = 1.0 + z * (kQS1 + z * (kQS2 + z * (kQS3 + z * kQS4)));
    return p / q;
}

// 2^(k/32) e^r for |r| <= ~ln2/64. 2^(j/32) comes from a table (value + the next 53 bits),
// e^r - 1 from its Taylor series to r^6 (truncation < 2^-64), and 2^floor(k/32) is applied in two
// steps so that overflow to +inf and gradual underflow round once.
double ExpCore(double kd, double r) {
    // clang-format off
    // 2^(j/32) = kHi[j] + kLo[j].
    static constexpr double kHi[32] = {
        0x1.0000000000000p+0, 0x1.059b0d3158574p+0, 0x1.0b5586cf9890fp+0, 0x1.11301d0125b51p+0,
        0x1.172b83c7d517bp+0, 0x1.1d4873168b9aap+0, 0x1.2387a6e756238p+0, 0x1.29e9df51fdee1p+0,
        0x1.306fe0a31b715p+0, 0x1.371a7373aa9cbp+0, 0x1.3dea64c123422p+0, 0x1.44e086061892dp+0,
        0x1.4bfdad5362a27p+0, 0x1.5342b569d4f82p+0, 0x1.5ab07dd485429p+0, 0x1.6247eb03a5585p+0,
        0x1.6a09e667f3bcdp+0, 0x1.71f75e8ec5f74p+0, 0x1.7a11473eb0187p+0, 0x1.82589994cce13p+0,
        0x1.8ace5422aa0dbp+0, 0x1.93737b0cdc5e5p+0, 0x1.9c49182a3f090p+0, 0x1.a5503b23e255dp+0,
        0x1.ae89f995ad3adp+0, 0x1.b7f76f2fb5e47p+0, 0x1.c199bdd85529cp+0, 0x1.cb720dcef9069p+0,
        0x1.d5818dcfba487p+0, 0x1.dfc97337b9b5fp+0, 0x1.ea4afa2a490dap+0, 0x1.f50765b6e4540p+0};
    static constexpr double kLo[32] = {
         0x0.0p+0,  0x1.d73e2a475b465p-55,  0x1.8a62e4adc610bp-54,
        -0x1.6c51039449b3ap-54, -0x1.19041b9d78a76p-55,  0x1.e016e00a2643cp-54,
         0x1.9b07eb6c70573p-54,  0x1.612e8afad1255p-55,  0x1.6f46ad23182e4p-55,
        -0x1.63aeabf42eae2p-54,  0x1.ada0911f09ebcp-55,  0x1.89b7a04ef80d0p-59,
         0x1.d4397afec42e2p-56, -0x1.07abe1db13cadp-55,  0x1.6324c054647adp-54,
        -0x1.383c17e40b497p-54, -0x1.bdd3413b26456p-54, -0x1.16e4786887a99p-55,
        -0x1.41577ee04992fp-55, -0x1.d4c1dd41532d8p-54,  0x1.6e9f156864b27p-54,
        -0x1.75fc781b57ebcp-57,  0x1.c7c46b071f2bep-56, -0x1.d2f6edb8d41e1p-54,
         0x1.7a1cd345dcc81p-54, -0x1.5584f7e54ac3bp-56,  0x1.11065895048ddp-55,
         0x1.503cbd1e949dbp-56,  0x1.2ed02d75b3707p-55, -0x1.1a5cd4f184b5cp-54,
        -0x1.e9c23179c2893p-54,  0x1.9d3e12dd8a18bp-54};
    // clang-format on
    constexpr double kC3 = 0x1.5555555555555p-3, kC4 = 0x1.5555555555555p-5;   // 1/3!, 1/4!
    constexpr double kC5 = 0x1.1111111111111p-7, kC6 = 0x1.6c16c16c16c17p-10;  // 1/5!, 1/6!
    const auto k = static_cast<std::int64_t>(kd);
    const int j = static_cast<int>(k & 31), e = static_cast<int>(k >> 5);  // k = 32 e + j
    const double p = r + (r * r) * (0.5 + r * (kC3 + r * (kC4 + r * (kC5 + r * kC6))));
    const double t = kHi[j];
    const double mant = t + (kLo[j] + t * p);
    const int e1 = e / 2;  // e in [-1080, 1024]: both halves are normal exponents
    return mant * Pow2(e1) * Pow2(e - e1);
}

// Shared by Log and Log2 (fdlibm e_log.c): x = 2^k (1 + f) with 1 + f in [sqrt2/2, sqrt2), and
// log(1+f) = f - f^2/2 + s (f^2/2 + R(s^2)), s = f/(2+f), with R = Lg1 s^2 + ... + Lg7 s^14 the
// minimax fit of the series of log((1+s)/(1-s)) (|error| < 2^-58.45). Sets hfsq = f^2/2 and
// returns s (f^2/2 + R).
double LogReduce(double x, int* k, double* f, double* hfsq) {
    constexpr double kLg1 = 0x1.5555555555593p-1, kLg2 = 0x1.999999997fa04p-2,
                     kLg3 = 0x1.2492494229359p-2, kLg4 = 0x1.c71c51d8e78afp-3,
                     kLg5 = 0x1.7466496cb03dep-3, kLg6 = 0x1.39a09d078c69fp-3,
                     kLg7 = 0x1.2f112df3e5244p-3;
    *k = 0;
    if (Bits(x) < (U64{1} << 52)) {  // subnormal: scale into the normal range (exact)
        x *= 0x1p54;
        *k = -54;
    }
    const U64 bits = Bits(x);
    U32 hx = static_cast<U32>(bits >> 32) + (0x3ff00000 - 0x3fe6a09e);
    *k += static_cast<int>(hx >> 20) - 0x3ff;
    hx = (hx & 0x000fffff) + 0x3fe6a09e;
    *f = FromBits((static_cast<U64>(hx) << 32) | (bits & 0xffffffff)) - 1.0;
    const double fv = *f, s = fv / (2.0 + fv), z = s * s, w = z * z;
    const double t1 = w * (kLg2 + w * (kLg4 + w * kLg6));
    const double t2 = z * (kLg1 + w * (kLg3 + w * (kLg5 + w * kLg7)));
    *hfsq = 0.5 * fv * fv;
    return s * (*hfsq + (t2 + t1));
}

}  // namespace

// ---- Trigonometric: sin, cos, tan (fdlibm s_sin.c, s_cos.c, s_tan.c) ----

double Sin(double x) {
    const U32 ix = HighAbs(x);
    if (ix <= 0x3fe921fb) return ix < 0x3e500000 ? x : KernelSin(x, 0.0);  // |x| < 2^-26: x
    if (ix >= 0x7ff00000) return x - x;                                    // inf, NaN: NaN
    double y[2];
    switch (RemPio2(x, y) & 3) {
        case 0: return KernelSin(y[0], y[1]);
        case 1: return KernelCos(y[0], y[1]);
        case 2: return -KernelSin(y[0], y[1]);
        default: return -KernelCos(y[0], y[1]);
    }
}

double Cos(double x) {
    const U32 ix = HighAbs(x);
    if (ix <= 0x3fe921fb) return ix < 0x3e46a09e ? 1.0 : KernelCos(x, 0.0);  // |x| < 2^-27 sqrt2
    if (ix >= 0x7ff00000) return x - x;
    double y[2];
    switch (RemPio2(x, y) & 3) {
        case 0: return KernelCos(y[0], y[1]);
        case 1: return -KernelSin(y[0], y[1]);
        case 2: return -KernelCos(y[0], y[1]);
        default: return KernelSin(y[0], y[1]);
    }
}

void SinCos(double x, double* s, double* c) {
    const U32 ix = HighAbs(x);
    if (ix <= 0x3fe921fb) {
        *s = ix < 0x3e500000 ? x : KernelSin(x, 0.0);
        *c = ix < 0x3e46a09e ? 1.0 : KernelCos(x, 0.0);
        return;
    }
    if (ix >= 0x7ff00000) {
        *s = *c = x - x;
        return;
    }
    double y[2];
    const int n = RemPio2(x, y);
    const double sn = KernelSin(y[0], y[1]), cs = KernelCos(y[0], y[1]);
    switch (n & 3) {
        case 0:
            *s = sn;
            *c = cs;
            break;
        case 1:
            *s = cs;
            *c = -sn;
            break;
        case 2:
            *s = -sn;
            *c = -cs;
            break;
        default:
            *s = -cs;
            *c = sn;
            break;
    }
}

double Tan(double x) {
    const U32 ix = HighAbs(x);
    if (ix <= 0x3fe921fb) return ix < 0x3e400000 ? x : KernelTan(x, 0.0, 0);  // |x| < 2^-27: x
    if (ix >= 0x7ff00000) return x - x;
    double y[2];
    const int n = RemPio2(x, y);
    return KernelTan(y[0], y[1], n & 1);
}

// ---- Inverse trigonometric ----

// fdlibm s_atan.c: reduce |x| to |t| <= 7/16 with atan(x) = atan(c) + atan((x - c)/(1 + c x)) for
// c in {0.5, 1, 1.5, inf}, then atan(t) ~ t - t^3 (aT0 + aT1 t^2 + ... + aT10 t^20), a minimax fit
// with |error| <= 2^-66 on [0, 7/16]. atan(c) is stored as hi + lo.
double Atan(double x) {
    constexpr double kAtanHi[4] = {0x1.dac670561bb4fp-2, 0x1.921fb54442d18p-1, 0x1.f730bd281f69bp-1,
                                   0x1.921fb54442d18p+0};
    constexpr double kAtanLo[4] = {0x1.a2b7f222f65e2p-56, 0x1.1a62633145c07p-55,
                                   0x1.007887af0cbbdp-56, 0x1.1a62633145c07p-54};
    constexpr double kAT[11] = {0x1.555555555550dp-2,  -0x1.999999998ebc4p-3, 0x1.24924920083ffp-3,
                                -0x1.c71c6fe231671p-4, 0x1.745cdc54c206ep-4,  -0x1.3b0f2af749a6dp-4,
                                0x1.10d66a0d03d51p-4,  -0x1.dde2d52defd9ap-5, 0x1.97b4b24760debp-5,
                                -0x1.2b4442c6a6c2fp-5, 0x1.0ad3ae322da11p-6};
    const U32 ix = HighAbs(x);
    const bool negative = x < 0;
    int id = -1;
    if (ix >= 0x44100000) {  // |x| >= 2^66, inf or NaN
        if (std::isnan(x)) return x + x;
        return negative ? -kAtanHi[3] - kAtanLo[3] : kAtanHi[3] + kAtanLo[3];  // rounds to pi/2
    }
    if (ix < 0x3fdc0000) {              // |x| < 7/16
        if (ix < 0x3e400000) return x;  // |x| < 2^-27 (keeps -0)
    } else {
        const double ax = std::fabs(x);
        if (ix < 0x3ff30000) {      // |x| < 19/16
            if (ix < 0x3fe60000) {  // 7/16 <= |x| < 11/16
                id = 0;
                x = (2.0 * ax - 1.0) / (2.0 + ax);
            } else {  // 11/16 <= |x| < 19/16
                id = 1;
                x = (ax - 1.0) / (ax + 1.0);
            }
        } else if (ix < 0x40038000) {  // 19/16 <= |x| < 39/16
            id = 2;
            x = (ax - 1.5) / (1.0 + 1.5 * ax);
        } else {  // 39/16 <= |x| < 2^66
            id = 3;
            x = -1.0 / ax;
        }
    }
    const double z = x * x, w = z * z;
    const double s1 =
        z * (kAT[0] + w * (kAT[2] + w * (kAT[4] + w * (kAT[6] + w * (kAT[8] + w * kAT[10])))));
    const double s2 = w * (kAT[1] + w * (kAT[3] + w * (kAT[5] + w * (kAT[7] + w * kAT[9]))));
    if (id < 0) return x - x * (s1 + s2);
    const double r = kAtanHi[id] - ((x * (s1 + s2) - kAtanLo[id]) - x);
    return negative ? -r : r;
}

// fdlibm e_atan2.c (musl's form): the C99 zero/infinity cases, then atan(|y/x|) moved to the
// right quadrant. pi - (z - kPiLo) adds pi's low part before the final rounding.
double Atan2(double y, double x) {
    constexpr double kPiLo = 0x1.1a62633145c07p-53;  // pi = kPi (math.h) + kPiLo
    constexpr double kPio4 = 0x1.921fb54442d18p-1, k3Pio4 = 0x1.2d97c7f3321d2p+1;
    if (std::isnan(x) || std::isnan(y)) return x + y;
    if (x == 1.0) return Atan(y);
    const int m = (std::signbit(y) ? 1 : 0) | (std::signbit(x) ? 2 : 0);  // 2 sign(x) + sign(y)
    if (y == 0.0)
        return m < 2 ? y : (m == 2 ? kPi : -kPi);  // atan2(+-0, +x) = +-0, (+-0, -x) = +-pi
    if (x == 0.0) return m & 1 ? -kPio2Hi : kPio2Hi;
    const bool xInf = std::isinf(x), yInf = std::isinf(y);
    if (xInf) {
        if (yInf) return m == 0 ? kPio4 : m == 1 ? -kPio4 : m == 2 ? k3Pio4 : -k3Pio4;
        return m == 0 ? 0.0 : m == 1 ? -0.0 : m == 2 ? kPi : -kPi;
    }
    const int ex = BiasedExponent(x), ey = BiasedExponent(y);
    if (yInf || ey - ex > 64) return m & 1 ? -kPio2Hi : kPio2Hi;  // |y/x| > 2^64
    // |y/x| < 2^-64 with x < 0: the result is +-pi, skip the (possibly underflowing) division.
    const double z = (m & 2) && ex - ey > 64 ? 0.0 : Atan(std::fabs(y / x));
    switch (m) {
        case 0: return z;
        case 1: return -z;
        case 2: return kPi - (z - kPiLo);
        default: return (z - kPiLo) - kPi;
    }
}

// fdlibm e_asin.c. |x| < 0.5: x + x^3 R(x^2). Otherwise asin(x) = pi/2 - 2 asin(sqrt((1-|x|)/2)),
// with sqrt split as f + c (f its top 32 bits) below 0.975 so that the subtraction keeps the bits.
double Asin(double x) {
    const U32 ix = HighAbs(x);
    const double ax = std::fabs(x);
    if (!(ax < 1.0)) return ax == 1.0 ? x * kPio2Hi : (x - x) / (x - x);     // +-pi/2; NaN outside
    if (ix < 0x3fe00000) return ix < 0x3e500000 ? x : x + x * AsinR(x * x);  // |x| < 2^-26: x
    const double z = (1.0 - ax) * 0.5, s = std::sqrt(z), r = AsinR(z);
    double t;
    if (ix >= 0x3fef3333) {  // |x| > 0.975
        t = kPio2Hi - (2.0 * (s + s * r) - kPio2Lo);
    } else {
        const double f = ClearLow32(s), c = (z - f * f) / (s + f);  // f + c = sqrt(z)
        t = 0.5 * kPio2Hi - (2.0 * s * r - (kPio2Lo - 2.0 * c) - (0.5 * kPio2Hi - 2.0 * f));
    }
    return x < 0 ? -t : t;
}

// fdlibm e_acos.c: acos(x) = pi/2 - asin(x) for |x| < 0.5, else 2 asin(sqrt((1-|x|)/2)) (x > 0)
// or pi - that (x < 0), with the same R and, for x > 0.5, the same split sqrt.
double Acos(double x) {
    const U32 ix = HighAbs(x);
    const double ax = std::fabs(x);
    if (!(ax < 1.0)) {
        if (ax == 1.0) return x > 0 ? 0.0 : 2.0 * kPio2Hi;  // acos(1) = +0, acos(-1) = pi
        return (x - x) / (x - x);
    }
    if (ix < 0x3fe00000) {                     // |x| < 0.5
        if (ix <= 0x3c600000) return kPio2Hi;  // |x| <= 2^-57
        return kPio2Hi - (x - (kPio2Lo - x * AsinR(x * x)));
    }
    if (x < 0) {
        const double z = (1.0 + x) * 0.5, s = std::sqrt(z), w = AsinR(z) * s - kPio2Lo;
        return 2.0 * (kPio2Hi - (s + w));
    }
    const double z = (1.0 - x) * 0.5, s = std::sqrt(z);
    const double f = ClearLow32(s), c = (z - f * f) / (s + f);
    return 2.0 * (f + (AsinR(z) * s + c));
}

// ---- Exponentials and logarithms ----

// 2^x = 2^(k/32) 2^r with k = round(32 x): r = x - k/32 is exact, |r| <= 1/64, and is scaled to
// e^(r ln2); the rounding of r ln2 moves the result by < 2^-59 relative (< 0.01 ulp).
double Exp2(double x) {
    if (std::isnan(x)) return x + x;
    if (x >= 1024.0) return kInf;
    if (x < -1080.0) return 0.0;  // far below 2^-1075
    const double kd = (x * 32.0 + kRoundMagic) - kRoundMagic;
    return ExpCore(kd, (x - kd * 0x1p-5) * kLn2);
}

// e^x = 2^(k/32) e^r with k = round(32 x/ln2) and r = x - k ln2/32 by Cody-Waite: ln2/32 =
// kL1 + kL2 with kL1 holding 37 bits, so k*kL1 is exact (|k| < 2^16) and x - k*kL1 too.
double Exp(double x) {
    constexpr double kInvL = 0x1.71547652b82fep+5, kL1 = 0x1.62e42fefa0000p-6,
                     kL2 = 0x1.cf79abc9e3b3ap-45;
    if (std::isnan(x)) return x + x;
    if (x > 709.8) return kInf;  // e^709.79 > DBL_MAX
    if (x < -746.0) return 0.0;  // e^-745.2 < 2^-1075
    const double kd = (x * kInvL + kRoundMagic) - kRoundMagic;
    return ExpCore(kd, (x - kd * kL1) - kd * kL2);
}

// fdlibm e_log2.c (FreeBSD): log(1+f) as hi + lo with hi = the top 21 bits of f - f^2/2, each
// scaled by 1/ln2 = kIvln2Hi + kIvln2Lo (kIvln2Hi with 32 bits, so hi*kIvln2Hi is exact), then k
// added exactly. Powers of two give f = 0 and therefore exactly k.
double Log2(double x) {
    constexpr double kIvln2Hi = 0x1.7154765200000p+0, kIvln2Lo = 0x1.705fc2eefa200p-33;
    if (std::isnan(x) || x == kInf) return x + x;
    if (x == 0.0) return -kInf;
    if (x < 0.0) return (x - x) / (x - x);
    int k;
    double f, hfsq;
    const double sr = LogReduce(x, &k, &f, &hfsq);
    const double hi = ClearLow32(f - hfsq);
    const double lo = ((f - hi) - hfsq) + sr;
    const double valHi = hi * kIvln2Hi;
    double valLo = (lo + hi) * kIvln2Lo + lo * kIvln2Hi;
    const double dk = k, w = dk + valHi;
    valLo += (dk - w) + valHi;
    return valLo + w;
}

// fdlibm e_log.c: log(x) = k ln2 + log(1+f) with ln2 = kLn2Hi + kLn2Lo (kLn2Hi with 32 bits, so
// k*kLn2Hi is exact), summed from the smallest term up.
double Log(double x) {
    constexpr double kLn2Hi = 0x1.62e42fee00000p-1, kLn2Lo = 0x1.a39ef35793c76p-33;
    if (std::isnan(x) || x == kInf) return x + x;
    if (x == 0.0) return -kInf;
    if (x < 0.0) return (x - x) / (x - x);
    int k;
    double f, hfsq;
    const double sr = LogReduce(x, &k, &f, &hfsq);
    const double dk = k;
    return sr + dk * kLn2Lo - hfsq + f + dk * kLn2Hi;
}

}  // namespace softcam::dmath
