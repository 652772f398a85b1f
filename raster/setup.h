// Triangle setup for the tiled rasterizer (ALGORITHMS §3.6 path B; RASTER_RULES R1-R5;
// docs/rasterizer.md): viewport transform, snapping to 16.8 fixed point, the guard-band range
// check, winding normalisation, top-left edge classification and the exact integer edge functions.
//
// Everything after snapping is integer arithmetic, so coverage is a pure function of the snapped
// vertices: identical for every thread count, tile size and SIMD target (D1), and the same as a
// D3D11-conformant GPU's (16.8 snapping, top-left rule; RASTER_RULES §0).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

namespace softcam::raster {

/// D3D11.3 §15.16: exactly 8 sub-pixel bits; positions are 16.8 fixed point.
inline constexpr int kSubpixelBits = 8;
inline constexpr int32_t kSubpixelScale = 1 << kSubpixelBits;
/// Pixel (i, j) is sampled at its centre, (256 i + 128, 256 j + 128) in 16.8 units (D3D11.3 §3.3.1).
inline constexpr int32_t kPixelCentre = kSubpixelScale / 2;
/// Snapped coordinates satisfy |X|, |Y| <= kFixedLimit = 2^23, i.e. +-2^15 px (R3, D10,
/// D3D11.3 §15.6.1). Triangles with a vertex beyond it are refused, never wrapped or saturated.
inline constexpr int32_t kFixedLimit = 1 << 23;
/// The largest framebuffer side: pixel centres must lie inside the snapped range.
inline constexpr int kMaxFramebufferSide = 1 << 15;

/// The 16.8 coordinate of pixel index i's centre.
constexpr int64_t SampleCoordinate(int pixel) { return int64_t(pixel) * kSubpixelScale + kPixelCentre; }

/// The viewport of R1, in pixels: origin (top-left corner) and size.
struct Viewport {
    float x = 0, y = 0, width = 0, height = 0;
};
/// A homogeneous clip-space position (Vulkan convention: y_ndc = -1 is the top row).
struct ClipPosition {
    float x = 0, y = 0, z = 0, w = 1;
};
/// A position in framebuffer pixels, y down, pixel centres at +0.5.
struct ScreenPosition {
    float x = 0, y = 0;
};
/// A snapped position in 16.8 fixed point (256 units per pixel).
struct FixedPoint {
    int32_t x = 0, y = 0;
    bool operator==(const FixedPoint&) const = default;
};

/// R1: x_f = (x/w * 0.5 + 0.5) * width + viewport.x, likewise y, in float32 and in exactly this
/// order of separate operations (no FMA: the project builds with -ffp-contract=off). NDC -1 and
/// +1 map exactly to the viewport's edges. A w of 0 or NaN gives a non-finite result, which
/// snapping then refuses; clipping (a later stage) is what keeps w > 0.
ScreenPosition ViewportTransform(const Viewport& viewport, const ClipPosition& clip);

enum class SnapStatus { Ok, NotANumber, OutOfRange };
/// R2: round(pixels * 256) to nearest, ties to even (D3D11.3 §3.2.4.1), through cvtss2si, the
/// instruction Highway's NearestInt uses. It rounds in the current MXCSR mode, so call it under
/// ScopedFpEnvironment (SnapVertices does). NaN -> NotANumber (the triangle is dropped,
/// D3D11.3 §15.16.1); |result| > kFixedLimit or +-Inf -> OutOfRange.
SnapStatus SnapCoordinate(float pixels, int32_t* fixed);
/// Snaps both coordinates; NotANumber wins over OutOfRange.
SnapStatus SnapPosition(ScreenPosition position, FixedPoint* fixed);
/// Snaps a batch under ScopedFpEnvironment, whatever the caller's MXCSR (R23). The spans have
/// equal sizes; status[i] says whether fixed[i] holds a value.
void SnapVertices(std::span<const ScreenPosition> positions, std::span<FixedPoint> fixed,
                  std::span<SnapStatus> status);

/// A half-open pixel rectangle [x0, x1) x [y0, y1) (STYLE C6).
struct PixelRect {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    bool Empty() const { return x0 >= x1 || y0 >= y1; }
    int Width() const { return x1 - x0; }
    int Height() const { return y1 - y0; }
    bool operator==(const PixelRect&) const = default;
};

/// One edge function E(X, Y) = a X + b Y + c in 16.8 units (R4), positive inside the triangle.
/// |a|, |b| <= 2^24 and |E| < 2^50 anywhere in the snapped range, so int64 is exact.
struct EdgeFunction {
    int64_t a = 0, b = 0, c = 0;
    /// D3D11.3 §3.4.2.1 in y-down coordinates: a left edge (interior to its right, a > 0) or a
    /// top edge (horizontal, interior below it: a == 0, b > 0).
    bool topLeft = false;

    int64_t Evaluate(int64_t x, int64_t y) const { return a * x + b * y + c; }
    int64_t AtPixel(int i, int j) const { return Evaluate(SampleCoordinate(i), SampleCoordinate(j)); }
    /// AtPixel(i + 1, j) - AtPixel(i, j) and AtPixel(i, j + 1) - AtPixel(i, j): one pixel right, one down.
    int64_t StepX() const { return a * kSubpixelScale; }
    int64_t StepY() const { return b * kSubpixelScale; }
    /// R5 as an integer bias: a sample is inside this edge iff E > Threshold(), i.e. E > 0, or
    /// E == 0 on a top or left edge.
    int64_t Threshold() const { return topLeft ? -1 : 0; }
    bool Covers(int64_t value) const { return value > Threshold(); }
};

/// Why a triangle was not set up.
enum class SetupResult {
    Accepted,
    NotANumber,          ///< a vertex coordinate was NaN (R2)
    OutsideGuardBand,    ///< a snapped coordinate would exceed +-2^15 px (R3)
    Degenerate,          ///< zero area: coincident or collinear vertices cover nothing (R5 d)
    OutsideFramebuffer,  ///< no pixel centre of the framebuffer lies in its bounding box
};
std::string ToString(SetupResult result);

/// A triangle ready for rasterization. Winding is normalised (R4): vertex[] runs so that the
/// doubled area is positive (clockwise on a y-down screen), and edge[i] is the edge opposite
/// vertex[i], from vertex[i+1] to vertex[i+2]. For any pixel, E0 + E1 + E2 == doubleArea and
/// E_i / doubleArea is vertex[i]'s barycentric weight; because the arithmetic is exact, these
/// values do not depend on which corner was submitted first or in which winding.
struct TriangleSetup {
    uint32_t id = 0;                          ///< submission index: the sink's key for attributes
    std::array<FixedPoint, 3> vertex{};
    std::array<uint8_t, 3> sourceCorner{};    ///< vertex[i] was submitted as corner sourceCorner[i]
    std::array<EdgeFunction, 3> edge{};
    int64_t doubleArea = 0;                   ///< > 0
    bool reversed = false;                    ///< submitted with negative area (kept, never culled)
    /// Pixels whose centres lie in the vertices' bounding box, clipped to the framebuffer.
    PixelRect bounds;
    /// Coverage of this triangle may use the int32 kernel: its bounding box is at most
    /// kInt32MaxBoundsPixels on each side (llvmpipe's MAX_FIXED_LENGTH32 rule, R4) and every
    /// value the kernel can form fits, checked exactly (see docs/rasterizer.md).
    bool fitsInt32 = false;

    std::array<int64_t, 3> EdgeValuesAt(int i, int j) const {
        return {edge[0].AtPixel(i, j), edge[1].AtPixel(i, j), edge[2].AtPixel(i, j)};
    }
    bool CoversPixel(int i, int j) const {
        const std::array<int64_t, 3> e = EdgeValuesAt(i, j);
        return edge[0].Covers(e[0]) && edge[1].Covers(e[1]) && edge[2].Covers(e[2]);
    }
};

/// The int32 coverage path's conditions (R4): bounding boxes up to 128 px a side, and the
/// widest vector (16 int32 lanes = 16 quads, AVX-512) may overhang a quad row by 15 quads.
inline constexpr int kInt32MaxBoundsPixels = 128;
inline constexpr int kMaxQuadsPerVector = 16;
/// Edge values at the corners of the region the int32 kernel evaluates stay below 2^30, so that
/// differences of two values (the per-lane and per-vector steps) fit in int32 as well.
inline constexpr int64_t kInt32EdgeLimit = int64_t(1) << 30;

/// Sets up the triangle (corners in submission order) for a width x height framebuffer
/// (1..kMaxFramebufferSide each). On Accepted, *out is filled; otherwise it is left unchanged.
SetupResult SetupTriangle(const std::array<FixedPoint, 3>& corners, int width, int height,
                          uint32_t id, TriangleSetup* out);
/// Snaps the corners (under ScopedFpEnvironment) and sets up the triangle.
SetupResult SetupTriangle(const std::array<ScreenPosition, 3>& corners, int width, int height,
                          uint32_t id, TriangleSetup* out);

}  // namespace softcam::raster
