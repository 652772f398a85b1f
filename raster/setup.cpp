#include "raster/setup.h"

#include <xmmintrin.h>

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/fp_env.h"

namespace softcam::raster {

ScreenPosition ViewportTransform(const Viewport& viewport, const ClipPosition& clip) {
    // One operation per statement, in R1's order; -ffp-contract=off keeps them unfused.
    const float ndcX = clip.x / clip.w;
    const float ndcY = clip.y / clip.w;
    const float halfX = ndcX * 0.5f;
    const float halfY = ndcY * 0.5f;
    const float unitX = halfX + 0.5f;
    const float unitY = halfY + 0.5f;
    const float scaledX = unitX * viewport.width;
    const float scaledY = unitY * viewport.height;
    return {scaledX + viewport.x, scaledY + viewport.y};
}

SnapStatus SnapCoordinate(float pixels, int32_t* fixed) {
    if (std::isnan(pixels)) return SnapStatus::NotANumber;
    // Scaling by a power of two is exact (an overflow gives +-Inf, refused below), so the only
    // rounding is the conversion itself.
    const float scaled = pixels * float(kSubpixelScale);
    if (!(std::fabs(scaled) <= float(kFixedLimit))) return SnapStatus::OutOfRange;
    // cvtss2si rounds in the MXCSR mode: nearest-even under ScopedFpEnvironment (R2). Within
    // +-2^23 the result is exact in int32 and cannot round past the limit (2^23 is even).
    *fixed = _mm_cvtss_si32(_mm_set_ss(scaled));
    return SnapStatus::Ok;
}

SnapStatus SnapPosition(ScreenPosition position, FixedPoint* fixed) {
    FixedPoint snapped;
    const SnapStatus sx = SnapCoordinate(position.x, &snapped.x);
    const SnapStatus sy = SnapCoordinate(position.y, &snapped.y);
    if (sx == SnapStatus::NotANumber || sy == SnapStatus::NotANumber) return SnapStatus::NotANumber;
    if (sx != SnapStatus::Ok || sy != SnapStatus::Ok) return SnapStatus::OutOfRange;
    *fixed = snapped;
    return SnapStatus::Ok;
}

void SnapVertices(std::span<const ScreenPosition> positions, std::span<FixedPoint> fixed,
                  std::span<SnapStatus> status) {
    SOFTCAM_CHECK_EQ(positions.size(), fixed.size());
    SOFTCAM_CHECK_EQ(positions.size(), status.size());
    ScopedFpEnvironment fp;
    for (size_t i = 0; i < positions.size(); ++i) status[i] = SnapPosition(positions[i], &fixed[i]);
}

std::string ToString(SetupResult result) {
    switch (result) {
        case SetupResult::Accepted: return "accepted";
        case SetupResult::NotANumber: return "not a number";
        case SetupResult::OutsideGuardBand: return "outside the guard band";
        case SetupResult::Degenerate: return "degenerate";
        case SetupResult::OutsideFramebuffer: return "outside the framebuffer";
    }
    return "unknown";
}

namespace {

// floor(value / 256) and ceil(value / 256) for any sign: >> is arithmetic in C++20.
int64_t FloorDivSubpixel(int64_t value) { return value >> kSubpixelBits; }
int64_t CeilDivSubpixel(int64_t value) { return -((-value) >> kSubpixelBits); }

// The edge from `from` to `to`, oriented so that it is positive on the side where a triangle
// with positive doubled area has its interior.
EdgeFunction MakeEdge(FixedPoint from, FixedPoint to) {
    EdgeFunction e;
    e.a = int64_t(from.y) - to.y;
    e.b = int64_t(to.x) - from.x;
    e.c = -(e.a * from.x + e.b * from.y);
    // y down: the interior lies to the right of an edge with a > 0 (a left edge) and below a
    // horizontal edge with b > 0 (a top edge).
    e.topLeft = e.a > 0 || (e.a == 0 && e.b > 0);
    return e;
}

// Whether the int32 kernel may rasterize the triangle: R4's bound on the bounding box, then an
// exact check. The kernel evaluates the edge functions at pixel centres of quads inside the
// quad-aligned bounds, plus up to kMaxQuadsPerVector - 1 quads of vector overhang to the right.
// An edge function is linear, so its extremes over that rectangle are at the corners: if the
// corners stay within +-2^30, every value and every difference of two values the kernel forms
// (lane offsets, pixel offsets, the step between vectors) fits in int32.
bool FitsInt32(const TriangleSetup& t) {
    if (t.bounds.Width() > kInt32MaxBoundsPixels || t.bounds.Height() > kInt32MaxBoundsPixels) return false;
    const int x0 = t.bounds.x0 & ~1, y0 = t.bounds.y0 & ~1;
    const int x1 = ((t.bounds.x1 + 1) & ~1) - 1 + 2 * (kMaxQuadsPerVector - 1);  // last pixel, inclusive
    const int y1 = ((t.bounds.y1 + 1) & ~1) - 1;
    for (const EdgeFunction& e : t.edge) {
        for (const int64_t value : {e.AtPixel(x0, y0), e.AtPixel(x1, y0), e.AtPixel(x0, y1), e.AtPixel(x1, y1)}) {
            if (value >= kInt32EdgeLimit || value <= -kInt32EdgeLimit) return false;
        }
    }
    return true;
}

}  // namespace

SetupResult SetupTriangle(const std::array<FixedPoint, 3>& corners, int width, int height,
                          uint32_t id, TriangleSetup* out) {
    SOFTCAM_CHECK(width >= 1 && width <= kMaxFramebufferSide);
    SOFTCAM_CHECK(height >= 1 && height <= kMaxFramebufferSide);
    for (const FixedPoint& p : corners) {
        if (std::abs(p.x) > kFixedLimit || std::abs(p.y) > kFixedLimit) return SetupResult::OutsideGuardBand;
    }
    const FixedPoint& p0 = corners[0];
    const FixedPoint& p1 = corners[1];
    const FixedPoint& p2 = corners[2];
    const int64_t signedArea = (int64_t(p1.x) - p0.x) * (int64_t(p2.y) - p0.y) -
                               (int64_t(p1.y) - p0.y) * (int64_t(p2.x) - p0.x);
    // Coincident and collinear vertices: no pixel is inside (R5 d). Dropping them here also
    // keeps the rasterizer from ever seeing a triangle whose three edges could all be "top-left".
    if (signedArea == 0) return SetupResult::Degenerate;

    TriangleSetup t;
    t.id = id;
    // R4: normalise the winding first, then classify the edges.
    t.reversed = signedArea < 0;
    t.sourceCorner = t.reversed ? std::array<uint8_t, 3>{0, 2, 1} : std::array<uint8_t, 3>{0, 1, 2};
    for (int i = 0; i < 3; ++i) t.vertex[i] = corners[t.sourceCorner[i]];
    t.doubleArea = t.reversed ? -signedArea : signedArea;
    for (int i = 0; i < 3; ++i) t.edge[i] = MakeEdge(t.vertex[(i + 1) % 3], t.vertex[(i + 2) % 3]);

    // Pixel i is a candidate iff its centre 256 i + 128 lies in [minX, maxX].
    int64_t minX = t.vertex[0].x, maxX = minX, minY = t.vertex[0].y, maxY = minY;
    for (const FixedPoint& p : t.vertex) {
        minX = std::min<int64_t>(minX, p.x);
        maxX = std::max<int64_t>(maxX, p.x);
        minY = std::min<int64_t>(minY, p.y);
        maxY = std::max<int64_t>(maxY, p.y);
    }
    t.bounds.x0 = int(std::max<int64_t>(0, CeilDivSubpixel(minX - kPixelCentre)));
    t.bounds.y0 = int(std::max<int64_t>(0, CeilDivSubpixel(minY - kPixelCentre)));
    t.bounds.x1 = int(std::min<int64_t>(width, FloorDivSubpixel(maxX - kPixelCentre) + 1));
    t.bounds.y1 = int(std::min<int64_t>(height, FloorDivSubpixel(maxY - kPixelCentre) + 1));
    if (t.bounds.Empty()) return SetupResult::OutsideFramebuffer;

    t.fitsInt32 = FitsInt32(t);
    *out = t;
    return SetupResult::Accepted;
}

SetupResult SetupTriangle(const std::array<ScreenPosition, 3>& corners, int width, int height,
                          uint32_t id, TriangleSetup* out) {
    std::array<FixedPoint, 3> fixed;
    std::array<SnapStatus, 3> status;
    SnapVertices(corners, fixed, status);
    for (const SnapStatus s : status) {
        if (s == SnapStatus::NotANumber) return SetupResult::NotANumber;
    }
    for (const SnapStatus s : status) {
        if (s != SnapStatus::Ok) return SetupResult::OutsideGuardBand;
    }
    return SetupTriangle(fixed, width, height, id, out);
}

}  // namespace softcam::raster
