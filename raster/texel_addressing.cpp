// The texel-addressing kernel (texel_addressing.h), compiled once per Highway target (D25)
// through the foreach_target re-inclusion pattern (STYLE C2). Lanes are pixels; every operation
// is int32 Add, Sub, Mul (of products that fit), And, shifts by a per-call count, Min, Max and
// compares (the texel offsets: uint32 Mul, Add and shift, of values that fit), and the weights'
// exact int-to-float conversion and scaling by 1/256: exact on every
// target, so the lane count cannot change a result (R9), and nothing R21 bans.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "raster/texel_addressing.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "raster/texel_addressing.h"

HWY_BEFORE_NAMESPACE();
namespace softcam::raster {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

template <class D>
struct AxisVectors {
    hn::Vec<D> c, fraction, base, size, last, byteMask, zero, one;
    int shiftLeft, shiftRight;
    bool wrap;
};

template <class D>
HWY_INLINE AxisVectors<D> Broadcast(D d, const AxisAddressing& a) {
    return {hn::Set(d, a.c),        hn::Set(d, a.fraction), hn::Set(d, a.base), hn::Set(d, a.size),
            hn::Set(d, a.size - 1), hn::Set(d, 255),        hn::Zero(d),        hn::Set(d, 1),
            a.shiftLeft,            a.shiftRight,           a.wrap};
}

// One axis of one vector of pixels: the texel indices i0, i1 and the weight (header). `outside`
// collects the lanes the fast path cannot take.
template <class D, class V = hn::Vec<D>>
HWY_INLINE void AddressAxis(D d, const AxisVectors<D>& a, V x, V* i0, V* i1, V* weight, hn::Mask<D>* outside) {
    const V limit = hn::Set(d, kAddressOffsetLimit);
    *outside = hn::Or(*outside, hn::Or(hn::Gt(x, limit), hn::Lt(x, hn::Neg(limit))));
    const V r = hn::ShiftRightSame(hn::ShiftLeftSame(hn::Add(a.c, x), a.shiftLeft), a.shiftRight);
    const V w = hn::Add(a.fraction, r);
    *weight = hn::And(w, a.byteMask);
    const V i = hn::Add(a.base, hn::ShiftRight<8>(w));
    if (a.wrap) {
        // One period either way is reduced exactly; further is left to the scalar path.
        *outside = hn::Or(*outside, hn::Or(hn::Lt(i, hn::Neg(a.size)), hn::Gt(i, hn::Add(a.last, a.size))));
        const V up = hn::IfThenElse(hn::Lt(i, a.zero), hn::Add(i, a.size), i);
        const V reduced = hn::IfThenElse(hn::Gt(up, a.last), hn::Sub(up, a.size), up);
        const V next = hn::Add(reduced, a.one);
        *i0 = reduced;
        *i1 = hn::IfThenElse(hn::Gt(next, a.last), a.zero, next);
    } else {
        *i0 = hn::Min(hn::Max(i, a.zero), a.last);  // R15: each index on its own
        *i1 = hn::Min(hn::Max(hn::Add(i, a.one), a.zero), a.last);
    }
}

using DI = hn::ScalableTag<int32_t>;
using VI = hn::Vec<DI>;

// Addresses the pixels [0, n) vector by vector and hands each vector's footprints to
// store(i, i0, i1, j0, j1, alpha, beta), i its first pixel; false where the fast path does not
// apply (the header's conditions).
template <class Store>
HWY_INLINE bool ForEachAddressedVector(const LevelAddressing& level, const int32_t* qu, const int32_t* qv, size_t n,
                                       const Store& store) {
    static_assert(hn::MaxLanes(DI()) <= kAddressBlock, "kAddressBlock must cover a vector");
    const DI d;
    const size_t lanes = hn::Lanes(d);
    const AxisVectors<DI> u = Broadcast(d, level.u), v = Broadcast(d, level.v);
    auto outside = hn::FirstN(d, 0);
    for (size_t i = 0; i < n; i += lanes) {
        VI i0, i1, j0, j1, alpha, beta;
        AddressAxis(d, u, hn::LoadU(d, qu + i), &i0, &i1, &alpha, &outside);
        AddressAxis(d, v, hn::LoadU(d, qv + i), &j0, &j1, &beta, &outside);
        store(i, i0, i1, j0, j1, alpha, beta);
    }
    return hn::AllFalse(d, outside);
}

bool AddressTexelsKernel(const LevelAddressing& level, const int32_t* qu, const int32_t* qv, size_t n,
                         const TexelAddresses& out) {
    const DI d;
    return ForEachAddressedVector(level, qu, qv, n, [&](size_t i, VI i0, VI i1, VI j0, VI j1, VI alpha, VI beta) {
        hn::StoreU(i0, d, out.i0 + i);
        hn::StoreU(i1, d, out.i1 + i);
        hn::StoreU(j0, d, out.j0 + i);
        hn::StoreU(j1, d, out.j1 + i);
        hn::StoreU(alpha, d, out.alpha + i);
        hn::StoreU(beta, d, out.beta + i);
    });
}

bool AddressTexelOffsetsKernel(const LevelAddressing& level, int32_t levelWidth, const int32_t* qu,
                               const int32_t* qv, size_t n, const TexelOffsets& out) {
    const hn::RebindToUnsigned<DI> du;
    const hn::Rebind<float, DI> df;
    const auto width4 = hn::Set(du, 4 * uint32_t(levelWidth));  // levelWidth <= 2^28
    const auto step = hn::Set(df, 1.0f / 256.0f);
    return ForEachAddressedVector(level, qu, qv, n, [&](size_t i, VI i0, VI i1, VI j0, VI j1, VI alpha, VI beta) {
        // 0 <= j < levelHeight and 0 <= i < levelWidth: 4 (j * width + i) < 4 width height <= 2^32,
        // exact in uint32 lanes.
        const auto row0 = hn::Mul(hn::BitCast(du, j0), width4), row1 = hn::Mul(hn::BitCast(du, j1), width4);
        const auto column0 = hn::ShiftLeft<2>(hn::BitCast(du, i0)), column1 = hn::ShiftLeft<2>(hn::BitCast(du, i1));
        hn::StoreU(hn::Add(row0, column0), du, out.o00 + i);
        hn::StoreU(hn::Add(row0, column1), du, out.o10 + i);
        hn::StoreU(hn::Add(row1, column0), du, out.o01 + i);
        hn::StoreU(hn::Add(row1, column1), du, out.o11 + i);
        hn::StoreU(hn::Mul(hn::ConvertTo(df, alpha), step), df, out.alpha + i);
        hn::StoreU(hn::Mul(hn::ConvertTo(df, beta), step), df, out.beta + i);
    });
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::raster
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#include <algorithm>
#include <bit>

namespace softcam::raster {

HWY_EXPORT(AddressTexelsKernel);
HWY_EXPORT(AddressTexelOffsetsKernel);

namespace {
// n rounded up to whole blocks: the kernels address (and the buffers hold) that many.
size_t WholeBlocks(size_t n) { return (n + kAddressBlock - 1) / kAddressBlock * kAddressBlock; }
}  // namespace

bool AddressTexels(const LevelAddressing& level, const int32_t* qu, const int32_t* qv, size_t n,
                   const TexelAddresses& out) {
    if (n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(AddressTexelsKernel)(level, qu, qv, WholeBlocks(n), out);
}

bool AddressTexelOffsets(const LevelAddressing& level, int levelWidth, int levelHeight, const int32_t* qu,
                         const int32_t* qv, size_t n, const TexelOffsets& out) {
    if (int64_t{levelWidth} * levelHeight > (int64_t{1} << 30)) return false;
    if (n == 0) return true;
    return HWY_DYNAMIC_DISPATCH(AddressTexelOffsetsKernel)(level, levelWidth, qu, qv, WholeBlocks(n), out);
}

namespace {

// The header's derivation for one axis. origin: 1/256 level-0 texels (already reduced modulo the
// period for a wrapped axis); s: S_0 = S_l << s.
bool MakeAxis(int64_t origin, int offsetLevel, int s, int size, bool wrap, AxisAddressing* a) {
    const int64_t h = s > 0 ? int64_t{1} << (s - 1) : 0;
    const int64_t shifted = origin + h;
    const int64_t A = shifted >> s;
    if (offsetLevel >= s) {
        a->c = 0;
        a->shiftLeft = offsetLevel - s;
        a->shiftRight = 0;
        // |x| <= 2^24, so |r| <= 2^(24 + L) < 2^30.
        if (a->shiftLeft > 5) return false;
    } else {
        a->shiftLeft = 0;
        a->shiftRight = s - offsetLevel;
        // < 2^(s - o) <= 2^30 (sizes are int, so s <= 30): C + x fits int32 for |x| <= 2^24.
        a->c = int32_t((shifted & ((int64_t{1} << s) - 1)) >> offsetLevel);
    }
    const int64_t G = A - 128;
    const int64_t E = G >> 8;
    if (E < -(int64_t{1} << 28) || E > (int64_t{1} << 28)) return false;
    a->base = int32_t(E);
    a->fraction = int32_t(G & 255);
    a->size = size;
    a->wrap = wrap;
    return true;
}

}  // namespace

int PowerOfTwoShift(int size, int size0) {
    const int s = std::bit_width(unsigned(size0)) - std::bit_width(unsigned(size));
    return s >= 0 && (int64_t{size} << s) == size0 ? s : -1;
}

bool MakeLevelAddressing(int64_t originU, int64_t originV, int offsetLevel, int levelWidth, int levelHeight,
                         int width0, int height0, bool wrapU, LevelAddressing* out) {
    if (levelWidth < 1 || levelHeight < 1 || width0 < 1 || height0 < 1) return false;
    // Beyond 14, |x| 2^offsetLevel could pass AddressLevel's +-2^38 saturation with any origin.
    if (offsetLevel < 0 || offsetLevel > 14) return false;
    // Sizes up to 2^28 keep i + S and i - S (the wrap's reduction) inside int32.
    if (levelWidth > (1 << 28) || levelHeight > (1 << 28)) return false;
    const int su = PowerOfTwoShift(levelWidth, width0), sv = PowerOfTwoShift(levelHeight, height0);
    if (su < 0 || sv < 0) return false;
    // AddressLevel saturates a clamped coordinate at +-2^38 first: the fast path takes only
    // triangles whose coordinates cannot reach it, |origin| + 2^24 2^offsetLevel <= 2^38.
    const int64_t saturation = int64_t{1} << 38;
    const int64_t reach = int64_t{kAddressOffsetLimit} << offsetLevel;  // <= 2^38
    const auto unsaturated = [&](int64_t o) { return o >= -(saturation - reach) && o <= saturation - reach; };
    if (!unsaturated(originV)) return false;
    int64_t u = originU;
    if (wrapU) {
        // One level-0 period moves every level's index by whole periods (texture_sampler.cpp).
        const int64_t period = int64_t{256} * width0;
        u %= period;
        if (u < 0) u += period;
    } else if (!unsaturated(u)) {
        return false;
    }
    return MakeAxis(u, offsetLevel, su, levelWidth, wrapU, &out->u) &&
           MakeAxis(originV, offsetLevel, sv, levelHeight, false, &out->v);
}

}  // namespace softcam::raster
#endif  // HWY_ONCE
