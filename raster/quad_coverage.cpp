// The quad-row coverage kernel, compiled once per Highway target (D25) through the
// foreach_target re-inclusion pattern (STYLE C2), with its scalar reference below.
//
// Lanes are quads: lane k of a vector holds quad q + k. Each of the quad's four pixels is its own
// comparison of E + offset against the edge's threshold, so every lane does exactly what the
// scalar reference does for that quad, whatever the lane count (R9). Only integer Add, compare,
// mask logic, IfThenElseZero, Or, BitCast, DemoteTo and TruncateTo are used: nothing R21 bans, and all of
// it exists on HWY_SCALAR (the g++ 12 fallback) and EMU128. CompactQuads (below) adds Iota,
// PromoteTo, FirstN, Compress and CountTrue, integer ops as well.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "raster/quad_coverage.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "raster/quad_coverage.h"

HWY_BEFORE_NAMESPACE();
namespace softcam::raster {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// Narrows a vector of masks (values 0..15) to bytes and stores it. int32 lanes go through
// DemoteTo (saturating, exact for 0..15): Highway 1.0.3's TruncateTo from 16 uint32 lanes to
// uint8 on AVX3_DL permutes with _mm512_permutexvar_epi32 where it needs the _epi8 form, and
// returns wrong bytes (found by this kernel's every-target test). DemoteTo from int64 does not
// exist in 1.0.3; TruncateTo from uint64 is correct on every target.
template <class D>
HWY_INLINE void StoreMaskBytes(D /*d*/, hn::Vec<D> masks, uint8_t* HWY_RESTRICT out) {
    const hn::Rebind<uint8_t, D> d8;
    if constexpr (sizeof(hn::TFromD<D>) == 4) {
        hn::StoreU(hn::DemoteTo(d8, masks), d8, out);
    } else {
        const hn::RebindToUnsigned<D> du;
        hn::StoreU(hn::TruncateTo(d8, hn::BitCast(du, masks)), d8, out);
    }
}

// `rows` quad rows, row r's edges at P0 of quad 0 being start + r * 2 * stepY (the rows two
// pixels apart), row r's masks at masks + r * stride. The constants are set up once for all rows.
template <typename T>
void QuadRowsCoverageKernel(const QuadRowEdges<T>& edges, size_t rows, size_t quadCount, size_t stride,
                            uint8_t* HWY_RESTRICT masks) {
    if (quadCount == 0) return;
    const hn::ScalableTag<T> d;
    using V = hn::Vec<decltype(d)>;
    const size_t lanes = hn::Lanes(d);
    HWY_DASSERT(lanes <= kMaxQuadsPerVector);  // the overhang FitsInt32 allows for

    V laneOffset[3], toP1[3], toP2[3], toP3[3], threshold[3], vectorStep[3];
    for (int e = 0; e < 3; ++e) {
        // Lane k starts at quad k: E + k * 2 * stepX. The constants are formed in int64 and then
        // narrowed; for int32 rows each is a difference of two edge values inside the region
        // FitsInt32 checked, so the narrowing keeps it exact. (The step between vectors is only
        // added when the next vector starts inside the row, i.e. inside that region too.)
        const int64_t quadStep = 2 * int64_t(edges.stepX[e]);
        HWY_ALIGN T offsets[kMaxQuadsPerVector];
        for (size_t k = 0; k < lanes; ++k) offsets[k] = T(int64_t(k) * quadStep);
        laneOffset[e] = hn::Load(d, offsets);
        toP1[e] = hn::Set(d, edges.stepX[e]);
        toP2[e] = hn::Set(d, edges.stepY[e]);
        toP3[e] = hn::Set(d, T(int64_t(edges.stepX[e]) + edges.stepY[e]));
        threshold[e] = hn::Set(d, edges.threshold[e]);
        vectorStep[e] = hn::Set(d, T(int64_t(lanes) * quadStep));
    }
    const V zero = hn::Zero(d);
    const V zeroOffset[3] = {zero, zero, zero};
    const V bit0 = hn::Set(d, T(1)), bit1 = hn::Set(d, T(2)), bit2 = hn::Set(d, T(4)), bit3 = hn::Set(d, T(8));

    for (size_t r = 0; r < rows; ++r) {
        // The row's start in int64, then narrowed: a value inside the region, like the others.
        V atP0[3];
        for (int e = 0; e < 3; ++e) {
            const int64_t start = int64_t(edges.start[e]) + int64_t(r) * 2 * int64_t(edges.stepY[e]);
            atP0[e] = hn::Add(hn::Set(d, T(start)), laneOffset[e]);
        }
        const auto inside = [&](const V (&offset)[3]) {
            const auto in0 = hn::Add(atP0[0], offset[0]) > threshold[0];
            const auto in1 = hn::Add(atP0[1], offset[1]) > threshold[1];
            const auto in2 = hn::Add(atP0[2], offset[2]) > threshold[2];
            return hn::And(hn::And(in0, in1), in2);
        };
        uint8_t* const rowMasks = masks + r * stride;
        for (size_t q = 0;;) {
            const V mask01 = hn::Or(hn::IfThenElseZero(inside(zeroOffset), bit0), hn::IfThenElseZero(inside(toP1), bit1));
            const V mask23 = hn::Or(hn::IfThenElseZero(inside(toP2), bit2), hn::IfThenElseZero(inside(toP3), bit3));
            StoreMaskBytes(d, hn::Or(mask01, mask23), rowMasks + q);
            q += lanes;
            // Step only when another vector follows, so that no value beyond the overhang is formed.
            if (q >= quadCount) break;
            for (int e = 0; e < 3; ++e) atP0[e] = hn::Add(atP0[e], vectorStep[e]);
        }
    }
}

// CompactQuads: lanes are quads again, quad q + k of a row in lane k. The scissor is two masks
// (the row's, and the right edge's where a lane's x reaches it); then the lanes with a pixel
// left are kept, in order, at the running count: by Compress and whole-vector stores on AVX-512
// (and HWY_SCALAR), lane by lane on the x86 targets between (below).
CompactedQuads CompactQuadsKernel(const uint8_t* HWY_RESTRICT masks, size_t rows, size_t quadCount, size_t stride,
                                  int x0, int y0, int xLimit, int yLimit, int32_t* HWY_RESTRICT outX,
                                  int32_t* HWY_RESTRICT outY, uint8_t* HWY_RESTRICT outMasks) {
    const hn::ScalableTag<int32_t> d;
    const hn::Rebind<uint8_t, decltype(d)> d8;
    using V = hn::Vec<decltype(d)>;
    const size_t lanes = hn::Lanes(d);
    static_assert(hn::MaxLanes(decltype(d)()) <= kMaxQuadsPerVector, "the lane buffers below, the callers' padding");
    const V laneX = hn::Add(hn::Set(d, x0), hn::ShiftLeft<1>(hn::Iota(d, 0)));  // x0 + 2k
    // A quad whose P1 lies at or beyond xLimit (x + 1 >= xLimit) keeps only its left pixels.
    const V lastColumn = hn::Set(d, xLimit - 2);
    const V leftPixels = hn::Set(d, 0b0101), one = hn::Set(d, 1), zero = hn::Zero(d);
    V bits = zero;  // per lane, the kept masks' set bits (at most 4 per quad: no overflow below 2^29 quads)
    size_t count = 0;
    for (size_t r = 0; r < rows; ++r) {
        const int y = y0 + 2 * int(r);
        const V rowScissor = hn::Set(d, y + 1 < yLimit ? 0b1111 : 0b0011);
        const uint8_t* const rowMasks = masks + r * stride;
        for (size_t q = 0; q < quadCount; q += lanes) {
            const V x = hn::Add(laneX, hn::Set(d, int32_t(2 * q)));
            V mask = hn::And(hn::PromoteTo(d, hn::LoadU(d8, rowMasks + q)), rowScissor);
            mask = hn::IfThenElse(hn::Gt(x, lastColumn), hn::And(mask, leftPixels), mask);
            const auto keep = hn::And(hn::FirstN(d, quadCount - q), hn::Ne(mask, zero));
            const V kept = hn::IfThenElseZero(keep, mask);
#if HWY_ARCH_X86 && HWY_TARGET > HWY_AVX3 && HWY_TARGET != HWY_SCALAR
            // AVX2 to SSSE3: Highway 1.0.3's Compress of 32-bit lanes builds its 1 KiB index
            // table on the stack at every call under GCC (a constexpr local: `rep movsq` took 60%
            // of this kernel, 5.7 ns a quad on AVX2), so the lanes go one by one, branch-free:
            // every lane written at the running count, which advances past the kept ones.
            HWY_ALIGN int32_t laneMasks[kMaxQuadsPerVector];
            hn::Store(kept, d, laneMasks);
            for (size_t k = 0; k < lanes; ++k) {
                outX[count] = x0 + 2 * int32_t(q + k);
                outY[count] = y;
                outMasks[count] = uint8_t(laneMasks[k]);
                count += laneMasks[k] != 0;
            }
#else
            // AVX-512: vpcompressd. (HWY_SCALAR: one lane, nothing to move.)
            hn::StoreU(hn::Compress(x, keep), d, outX + count);
            hn::StoreU(hn::Set(d, y), d, outY + count);
            hn::StoreU(hn::DemoteTo(d8, hn::Compress(mask, keep)), d8, outMasks + count);
            count += hn::CountTrue(d, keep);
#endif
            bits = hn::Add(bits, hn::Add(hn::Add(hn::And(kept, one), hn::And(hn::ShiftRight<1>(kept), one)),
                                         hn::Add(hn::And(hn::ShiftRight<2>(kept), one), hn::ShiftRight<3>(kept))));
        }
    }
    HWY_ALIGN int32_t perLane[kMaxQuadsPerVector];
    hn::Store(bits, d, perLane);
    CompactedQuads result;
    result.quads = count;
    for (size_t k = 0; k < lanes; ++k) result.coveredPixels += size_t(perLane[k]);
    return result;
}

void QuadRowsCoverage32(const QuadRowEdges<int32_t>& edges, size_t rows, size_t quadCount, size_t stride,
                        uint8_t* masks) {
    QuadRowsCoverageKernel(edges, rows, quadCount, stride, masks);
}
void QuadRowsCoverage64(const QuadRowEdges<int64_t>& edges, size_t rows, size_t quadCount, size_t stride,
                        uint8_t* masks) {
    QuadRowsCoverageKernel(edges, rows, quadCount, stride, masks);
}

}  // namespace HWY_NAMESPACE
}  // namespace softcam::raster
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace softcam::raster {

HWY_EXPORT(QuadRowsCoverage32);
HWY_EXPORT(QuadRowsCoverage64);
HWY_EXPORT(CompactQuadsKernel);

void QuadRowCoverage(const QuadRowEdges<int64_t>& edges, size_t quadCount, uint8_t* masks) {
    HWY_DYNAMIC_DISPATCH(QuadRowsCoverage64)(edges, 1, quadCount, 0, masks);
}
void QuadRowCoverage(const QuadRowEdges<int32_t>& edges, size_t quadCount, uint8_t* masks) {
    HWY_DYNAMIC_DISPATCH(QuadRowsCoverage32)(edges, 1, quadCount, 0, masks);
}
void QuadRowsCoverage(const QuadRowEdges<int64_t>& edges, size_t rows, size_t quadCount, size_t stride,
                      uint8_t* masks) {
    HWY_DYNAMIC_DISPATCH(QuadRowsCoverage64)(edges, rows, quadCount, stride, masks);
}
void QuadRowsCoverage(const QuadRowEdges<int32_t>& edges, size_t rows, size_t quadCount, size_t stride,
                      uint8_t* masks) {
    HWY_DYNAMIC_DISPATCH(QuadRowsCoverage32)(edges, rows, quadCount, stride, masks);
}

CompactedQuads CompactQuads(const uint8_t* masks, size_t rows, size_t quadCount, size_t stride, int x0, int y0,
                            int xLimit, int yLimit, int32_t* x, int32_t* y, uint8_t* quadMasks) {
    return HWY_DYNAMIC_DISPATCH(CompactQuadsKernel)(masks, rows, quadCount, stride, x0, y0, xLimit, yLimit, x, y,
                                                    quadMasks);
}

CompactedQuads CompactQuadsScalar(const uint8_t* masks, size_t rows, size_t quadCount, size_t stride, int x0,
                                  int y0, int xLimit, int yLimit, int32_t* x, int32_t* y, uint8_t* quadMasks) {
    CompactedQuads result;
    for (size_t r = 0; r < rows; ++r) {
        const int qy = y0 + 2 * int(r);
        for (size_t q = 0; q < quadCount; ++q) {
            const int qx = x0 + 2 * int(q);
            unsigned mask = masks[r * stride + q];
            if (qx + 1 >= xLimit) mask &= 0b0101u;  // P1, P3 beyond the right edge
            if (qy + 1 >= yLimit) mask &= 0b0011u;  // P2, P3 beyond the bottom edge
            if (mask == 0) continue;
            x[result.quads] = qx;
            y[result.quads] = qy;
            quadMasks[result.quads] = uint8_t(mask);
            ++result.quads;
            for (int p = 0; p < 4; ++p) result.coveredPixels += (mask >> p) & 1u;
        }
    }
    return result;
}

namespace {
template <typename T>
void ScalarReference(const QuadRowEdges<T>& edges, size_t quadCount, uint8_t* masks) {
    for (size_t q = 0; q < quadCount; ++q) {
        uint8_t mask = 0;
        for (int p = 0; p < 4; ++p) {
            const int64_t dx = int64_t(2 * q) + (p & 1), dy = p >> 1;
            bool in = true;
            for (int e = 0; e < 3; ++e) {
                const int64_t value = int64_t(edges.start[e]) + dx * edges.stepX[e] + dy * edges.stepY[e];
                in = in && value > edges.threshold[e];
            }
            if (in) mask = uint8_t(mask | (1u << p));
        }
        masks[q] = mask;
    }
}
}  // namespace

void QuadRowCoverageScalar(const QuadRowEdges<int64_t>& edges, size_t quadCount, uint8_t* masks) {
    ScalarReference(edges, quadCount, masks);
}
void QuadRowCoverageScalar(const QuadRowEdges<int32_t>& edges, size_t quadCount, uint8_t* masks) {
    ScalarReference(edges, quadCount, masks);
}

QuadRowEdges<int64_t> MakeQuadRowEdges(const TriangleSetup& triangle, int x0, int y) {
    QuadRowEdges<int64_t> row;
    for (int e = 0; e < 3; ++e) {
        const EdgeFunction& edge = triangle.edge[e];
        row.start[e] = edge.AtPixel(x0, y);
        row.stepX[e] = edge.StepX();
        row.stepY[e] = edge.StepY();
        row.threshold[e] = edge.Threshold();
    }
    return row;
}

QuadRowEdges<int32_t> NarrowQuadRowEdges(const QuadRowEdges<int64_t>& edges) {
    QuadRowEdges<int32_t> row;
    for (int e = 0; e < 3; ++e) {
        row.start[e] = int32_t(edges.start[e]);
        row.stepX[e] = int32_t(edges.stepX[e]);
        row.stepY[e] = int32_t(edges.stepY[e]);
        row.threshold[e] = int32_t(edges.threshold[e]);
    }
    return row;
}

}  // namespace softcam::raster
#endif  // HWY_ONCE
