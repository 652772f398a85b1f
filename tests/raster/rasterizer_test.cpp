// Tests of the triangle rasterizer core: setup (R1-R5), the coverage kernel on every SIMD target
// (R9, R22), binning and tiles (R7, R8). docs/rasterizer.md states the rules tested here.
#include <doctest/doctest.h>
#include <xmmintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/fp_env.h"
#include "raster/flat_hash.h"
#include "raster/interpolation.h"
#include "raster/quad_coverage.h"
#include "raster/rasterizer.h"
#include "raster/setup.h"
#include "tests/test_util.h"

using namespace softcam::raster;

namespace {

using Corners = std::array<ScreenPosition, 3>;

// What the last triangle to cover a pixel left there, keyed so that submission order of the
// corners and winding do not matter: the edge value of each vertex, vertices sorted by position.
struct PixelRecord {
    int64_t id = -1;
    int count = 0;
    std::array<FixedPoint, 3> vertex{};
    std::array<int64_t, 3> edge{};
    bool operator==(const PixelRecord&) const = default;
};

PixelRecord MakeRecord(const TriangleSetup& t, const std::array<int64_t, 3>& edge, int count) {
    std::array<int, 3> order = {0, 1, 2};
    std::sort(order.begin(), order.end(), [&](int a, int b) {
        return t.vertex[a].y != t.vertex[b].y ? t.vertex[a].y < t.vertex[b].y : t.vertex[a].x < t.vertex[b].x;
    });
    PixelRecord r;
    r.id = t.id;
    r.count = count;
    for (int k = 0; k < 3; ++k) {
        r.vertex[k] = t.vertex[order[k]];
        r.edge[k] = edge[order[k]];
    }
    return r;
}

// Records every covered pixel and checks, on the fly, what the sink interface promises. Checks
// run on worker threads, so failures are counted and asserted afterwards.
class RecordingSink : public QuadSink {
public:
    RecordingSink(int width, int height) : width_(width), pixels_(size_t(width) * height) {}

    void Shade(const TriangleSetup& t, const QuadList& quads, const PixelRect& tile) override {
        // The sampling sink's edge values (QuadPixelEdges, for triangles whose |E| over the bounds
        // widened by the quads stays below 2^30: shift 0) from this very QuadList, its padding
        // included, against the exact ones below.
        const bool kernelEdges = TriangleEdgeShift(t) == 0;
        std::array<std::vector<int32_t>, 3> edges;
        if (kernelEdges) {
            for (std::vector<int32_t>& e : edges) e.resize(4 * quads.size());
            QuadPixelEdges(QuadEdgeEquationsOf(t), quads.x, quads.y, quads.size(), edges[0].data(), edges[1].data(),
                           edges[2].data());
            kernelQuads += quads.size();
        }
        for (size_t k = 0; k < quads.size(); ++k) {
            const QuadFragment quad = quads[k];
            // Row-major order (the interface's promise).
            if (k > 0 && (quads.y[k] < quads.y[k - 1] || (quads.y[k] == quads.y[k - 1] && quads.x[k] <= quads.x[k - 1]))) {
                ++violations;
            }
            if (quad.x % 2 != 0 || quad.y % 2 != 0 || quad.mask == 0 || quad.mask > 15) ++violations;
            for (int p = 0; p < 4; ++p) {
                const int x = quad.x + (p & 1), y = quad.y + (p >> 1);
                // Every pixel, helpers included, gets its exact edge values (R8).
                const std::array<int64_t, 3> exact = t.EdgeValuesAt(x, y);
                if (exact[0] + exact[1] + exact[2] != t.doubleArea) ++violations;
                for (size_t i = 0; kernelEdges && i < 3; ++i) violations += edges[i][4 * k + size_t(p)] != exact[i];
                const bool inTile = x >= tile.x0 && x < tile.x1 && y >= tile.y0 && y < tile.y1;
                const bool covered = (quad.mask >> p) & 1;
                if (covered != (inTile && t.CoversPixel(x, y))) ++violations;
                if (!covered) continue;
                PixelRecord& record = pixels_[size_t(y) * width_ + x];
                record = MakeRecord(t, exact, record.count + 1);
            }
        }
    }
    const std::vector<PixelRecord>& Pixels() const { return pixels_; }
    int Count(int x, int y) const { return pixels_[size_t(y) * width_ + x].count; }
    int64_t Owner(int x, int y) const { return pixels_[size_t(y) * width_ + x].id; }
    int MaxCount() const {
        int m = 0;
        for (const PixelRecord& r : pixels_) m = std::max(m, r.count);
        return m;
    }
    std::atomic<int> violations{0};
    std::atomic<size_t> kernelQuads{0};  ///< quads whose edge values QuadPixelEdges gave

private:
    int width_;
    std::vector<PixelRecord> pixels_;
};

// Sets up triangles in submission order; id = submission index. Refused triangles are skipped.
std::vector<TriangleSetup> SetUp(const std::vector<Corners>& triangles, int width, int height) {
    std::vector<TriangleSetup> result;
    for (size_t i = 0; i < triangles.size(); ++i) {
        TriangleSetup t;
        if (SetupTriangle(triangles[i], width, height, uint32_t(i), &t) == SetupResult::Accepted) result.push_back(t);
    }
    return result;
}

struct Rendered {
    std::vector<PixelRecord> pixels;
    RasterStats stats;
    int maxCount = 0;
    int violations = 0;
    size_t kernelQuads = 0;
};

Rendered Render(const std::vector<TriangleSetup>& triangles, int width, int height, const RasterOptions& options = {}) {
    RecordingSink sink(width, height);
    Rendered r;
    r.stats = Rasterize(triangles, width, height, options, sink);
    r.pixels = sink.Pixels();
    r.maxCount = sink.MaxCount();
    r.violations = sink.violations.load();
    r.kernelQuads = sink.kernelQuads.load();
    return r;
}

// The rules applied directly: for every pixel, every triangle in order, the scalar edge test.
std::vector<PixelRecord> BruteForce(const std::vector<TriangleSetup>& triangles, int width, int height) {
    std::vector<PixelRecord> pixels(size_t(width) * height);
    for (const TriangleSetup& t : triangles) {
        for (int y = 0; y < height; ++y) {
            for (int x = 0; x < width; ++x) {
                if (!t.CoversPixel(x, y)) continue;
                PixelRecord& record = pixels[size_t(y) * width + x];
                record = MakeRecord(t, t.EdgeValuesAt(x, y), record.count + 1);
            }
        }
    }
    return pixels;
}

// Random overlapping triangles of every size: specks, tens of pixels, and huge ones reaching far
// outside the framebuffer (int64 territory), in random windings.
std::vector<Corners> RandomTriangles(int count, int width, int height, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::vector<Corners> result;
    for (int i = 0; i < count; ++i) {
        const float cx = unit(rng) * width, cy = unit(rng) * height;
        const float kind = unit(rng);
        const float size = kind < 0.4f ? 4.0f : kind < 0.8f ? 60.0f : kind < 0.95f ? 400.0f : 40000.0f;
        Corners c;
        for (ScreenPosition& p : c) {
            p.x = std::clamp(cx + (unit(rng) - 0.5f) * size, -32000.0f, 32000.0f);
            p.y = std::clamp(cy + (unit(rng) - 0.5f) * size, -32000.0f, 32000.0f);
        }
        result.push_back(c);
    }
    return result;
}

// A hemisphere of radius `radius` centred at (cx, cy), orthographically projected from a
// latitude/longitude grid (poles included, so the pole rows hold degenerate triangles as a proxy
// mesh's do). Interior vertices are then moved in screen space, by at most 0.15 of the smallest
// altitude of the triangles around them so that no triangle folds over: a third of them onto the
// half-pixel lattice (pixel centres and corners, to provoke ties) where that is close enough, the
// others by random jitter. Vertices are shared by index (D11: never recomputed). Returns the
// triangles and the silhouette, in order.
struct Mesh {
    std::vector<ScreenPosition> vertices;
    std::vector<std::array<int, 3>> triangles;
    std::vector<int> silhouette;
    int latticeVertices = 0;  ///< vertices moved onto the half-pixel lattice
};

Mesh Hemisphere(float cx, float cy, float radius, int rows, int columns, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> jitter(-0.5, 0.5);
    Mesh mesh;
    const double pi = 3.14159265358979323846;
    std::vector<std::array<double, 2>> exact;
    for (int r = 0; r <= rows; ++r) {
        for (int c = 0; c <= columns; ++c) {
            const double lat = double(r) / rows * pi - pi / 2, lon = double(c) / columns * pi - pi / 2;
            exact.push_back({cx + radius * std::cos(lat) * std::sin(lon), cy + radius * std::sin(lat)});
        }
    }
    const auto index = [&](int r, int c) { return r * (columns + 1) + c; };
    for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < columns; ++c) {
            mesh.triangles.push_back({index(r, c), index(r, c + 1), index(r + 1, c + 1)});
            mesh.triangles.push_back({index(r, c), index(r + 1, c + 1), index(r + 1, c)});
        }
    }
    std::vector<double> minAltitude(exact.size(), 1e30);
    for (const std::array<int, 3>& t : mesh.triangles) {
        const auto& a = exact[t[0]];
        const auto& b = exact[t[1]];
        const auto& c = exact[t[2]];
        const double area2 = std::fabs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
        if (area2 < 1e-9) continue;  // a pole triangle
        const double longest = std::max({std::hypot(b[0] - a[0], b[1] - a[1]), std::hypot(c[0] - b[0], c[1] - b[1]),
                                         std::hypot(a[0] - c[0], a[1] - c[1])});
        for (const int v : t) minAltitude[v] = std::min(minAltitude[v], area2 / longest);
    }
    for (int r = 0; r <= rows; ++r) {
        for (int c = 0; c <= columns; ++c) {
            const int v = index(r, c);
            double x = exact[v][0], y = exact[v][1];
            const bool interior = r > 0 && r < rows && c > 0 && c < columns;
            const double reach = 0.15 * minAltitude[v];
            if (interior) {
                const double latticeX = std::round(x * 2) / 2, latticeY = std::round(y * 2) / 2;
                if (v % 3 == 0 && std::hypot(latticeX - x, latticeY - y) <= reach) {
                    x = latticeX;
                    y = latticeY;
                    ++mesh.latticeVertices;
                } else {
                    x += jitter(rng) * reach;
                    y += jitter(rng) * reach;
                }
            }
            mesh.vertices.push_back({float(x), float(y)});
        }
    }
    for (int r = 0; r <= rows; ++r) mesh.silhouette.push_back(index(r, columns));
    for (int r = rows; r >= 0; --r) mesh.silhouette.push_back(index(r, 0));
    return mesh;
}

// The mesh's triangles; `order` picks, per triangle, a rotation of its corners (0-2) and whether
// to reverse its winding (bit 2).
std::vector<Corners> MeshTriangles(const Mesh& mesh, const std::vector<int>& order) {
    std::vector<Corners> result;
    for (size_t i = 0; i < mesh.triangles.size(); ++i) {
        std::array<int, 3> t = mesh.triangles[i];
        const int o = order.empty() ? 0 : order[i];
        std::rotate(t.begin(), t.begin() + (o % 3), t.end());
        if (o & 4) std::swap(t[1], t[2]);
        result.push_back({mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]});
    }
    return result;
}

// Exact even-odd test of a pixel centre against a polygon of snapped vertices: +1 inside,
// -1 outside, 0 exactly on the boundary.
int InsidePolygon(const std::vector<FixedPoint>& polygon, int px, int py) {
    const int64_t x = SampleCoordinate(px), y = SampleCoordinate(py);
    bool inside = false;
    for (size_t i = 0; i < polygon.size(); ++i) {
        const FixedPoint a = polygon[i], b = polygon[(i + 1) % polygon.size()];
        const int64_t cross = (int64_t(b.x) - a.x) * (y - a.y) - (x - a.x) * (int64_t(b.y) - a.y);
        const bool withinY = std::min(a.y, b.y) <= y && y <= std::max(a.y, b.y);
        const bool withinX = std::min(a.x, b.x) <= x && x <= std::max(a.x, b.x);
        if (cross == 0 && withinX && withinY) return 0;
        if ((a.y > y) != (b.y > y)) {
            // The crossing lies right of x iff cross has the sign of (b.y - a.y).
            if ((cross > 0) == (b.y > a.y)) inside = !inside;
        }
    }
    return inside ? 1 : -1;
}

FixedPoint Snap(ScreenPosition p) {
    FixedPoint f;
    softcam::ScopedFpEnvironment fp;
    REQUIRE(SnapPosition(p, &f) == SnapStatus::Ok);
    return f;
}

}  // namespace

TEST_CASE("ViewportTransform maps NDC -1 and +1 exactly onto the viewport's edges (R1)") {
    const Viewport viewport{3.0f, 5.0f, 1920.0f, 1080.0f};
    const ScreenPosition topLeft = ViewportTransform(viewport, {-1.0f, -1.0f, 0.0f, 1.0f});
    const ScreenPosition bottomRight = ViewportTransform(viewport, {2.0f, 2.0f, 0.0f, 2.0f});
    const ScreenPosition centre = ViewportTransform(viewport, {0.0f, 0.0f, 0.5f, 7.0f});
    CHECK(topLeft.x == 3.0f);
    CHECK(topLeft.y == 5.0f);
    CHECK(bottomRight.x == 1923.0f);
    CHECK(bottomRight.y == 1085.0f);
    CHECK(centre.x == 963.0f);
    CHECK(centre.y == 545.0f);
    // The documented order of operations, written out in float: nothing fused or reordered.
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> ndc(-1.5f, 1.5f), w(0.1f, 10.0f);
    for (int i = 0; i < 100; ++i) {
        const ClipPosition clip{ndc(rng), ndc(rng), 0.0f, w(rng)};
        const ScreenPosition s = ViewportTransform(viewport, clip);
        volatile float x = clip.x / clip.w;
        x = x * 0.5f;
        x = x + 0.5f;
        x = x * viewport.width;
        x = x + viewport.x;
        CHECK(s.x == x);
    }
}

TEST_CASE("SnapCoordinate rounds exact ties to the even 1/256 neighbour (R2)") {
    std::vector<ScreenPosition> ties;
    std::vector<int32_t> expected;
    for (const int k : {-32000, -1000, -3, -1, 0, 1, 17, 1023, 32000}) {
        for (int m = 0; m < 256; ++m) {
            // k + (2m + 1)/512 is exact in float and lies halfway between 256k + m and 256k + m + 1.
            const float x = float(k) + float(2 * m + 1) / 512.0f;
            const int32_t below = 256 * k + m;
            ties.push_back({x, -x});
            expected.push_back(below % 2 == 0 ? below : below + 1);
        }
    }
    std::vector<FixedPoint> fixed(ties.size());
    std::vector<SnapStatus> status(ties.size());
    SUBCASE("under the render environment") {
        SnapVertices(ties, fixed, status);
    }
    SUBCASE("whatever rounding mode and flush-to-zero the host left set (R23)") {
        const unsigned saved = _mm_getcsr();
        _mm_setcsr(0x1F80 | 0x4000 /* round up */ | 0x8000 /* FTZ */ | 0x0040 /* DAZ */);
        SnapVertices(ties, fixed, status);
        const unsigned after = _mm_getcsr();
        _mm_setcsr(saved);
        CHECK(after == (0x1F80u | 0x4000u | 0x8000u | 0x0040u));  // and it was restored
    }
    for (size_t i = 0; i < ties.size(); ++i) {
        CAPTURE(ties[i].x);
        REQUIRE(status[i] == SnapStatus::Ok);
        CHECK(fixed[i].x == expected[i]);
        // -x lies between -(256k + m + 1) and -(256k + m); the even one is -expected.
        CHECK(fixed[i].y == -expected[i]);
    }
}

TEST_CASE("SnapCoordinate keeps +-2^15 px and refuses what lies beyond or is not a number (R2, R3)") {
    softcam::ScopedFpEnvironment fp;
    int32_t value = 0;
    CHECK(SnapCoordinate(32768.0f, &value) == SnapStatus::Ok);
    CHECK(value == kFixedLimit);
    CHECK(SnapCoordinate(-32768.0f, &value) == SnapStatus::Ok);
    CHECK(value == -kFixedLimit);
    CHECK(SnapCoordinate(32768.0f + 1.0f / 256.0f, &value) == SnapStatus::OutOfRange);
    CHECK(SnapCoordinate(-1e30f, &value) == SnapStatus::OutOfRange);
    CHECK(SnapCoordinate(std::numeric_limits<float>::infinity(), &value) == SnapStatus::OutOfRange);
    CHECK(SnapCoordinate(std::numeric_limits<float>::quiet_NaN(), &value) == SnapStatus::NotANumber);
    CHECK(SnapCoordinate(1e-40f, &value) == SnapStatus::Ok);  // a subnormal snaps to 0
    CHECK(value == 0);
}

TEST_CASE("A triangle with a NaN vertex is dropped, one beyond the guard band is refused (R2, R3)") {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const Corners good = {{{1.0f, 1.0f}, {30.0f, 2.0f}, {5.0f, 25.0f}}};
    TriangleSetup t;
    REQUIRE(SetupTriangle(good, 32, 32, 0, &t) == SetupResult::Accepted);
    for (int corner = 0; corner < 3; ++corner) {
        for (int axis = 0; axis < 2; ++axis) {
            Corners bad = good;
            (axis == 0 ? bad[corner].x : bad[corner].y) = nan;
            CHECK(SetupTriangle(bad, 32, 32, 0, &t) == SetupResult::NotANumber);
            (axis == 0 ? bad[corner].x : bad[corner].y) = 40000.0f;
            CHECK(SetupTriangle(bad, 32, 32, 0, &t) == SetupResult::OutsideGuardBand);
        }
    }
    const Corners offscreen = {{{-50.0f, 1.0f}, {-10.0f, 2.0f}, {-30.0f, 25.0f}}};
    CHECK(SetupTriangle(offscreen, 32, 32, 0, &t) == SetupResult::OutsideFramebuffer);
    // Through the whole pipeline: a NaN triangle never reaches the framebuffer.
    std::vector<Corners> scene = {good, good};
    scene[1][2].y = nan;
    const std::vector<TriangleSetup> setUp = SetUp(scene, 32, 32);
    REQUIRE(setUp.size() == 1);
    const Rendered r = Render(setUp, 32, 32);
    for (const PixelRecord& p : r.pixels) CHECK(p.id != 1);
}

TEST_CASE("Shared edges through pixel centres are covered exactly once, by the top-left rule (R5 a)") {
    const int size = 8;
    std::vector<Corners> scene;
    // Which triangles must own the shared edge's pixels, and which pixels those are.
    std::vector<int> owners;
    std::vector<std::pair<int, int>> edgePixels;
    SUBCASE("horizontal: the row belongs to the lower triangle") {
        scene = {{{{0, 0}, {8, 0}, {8, 4.5f}}}, {{{0, 0}, {8, 4.5f}, {0, 4.5f}}},
                 {{{0, 4.5f}, {8, 4.5f}, {8, 8}}}, {{{0, 4.5f}, {8, 8}, {0, 8}}}};
        owners = {2, 3};
        for (int x = 0; x < size; ++x) edgePixels.push_back({x, 4});
    }
    SUBCASE("vertical: the column belongs to the right triangle") {
        scene = {{{{0, 0}, {4.5f, 0}, {4.5f, 8}}}, {{{0, 0}, {4.5f, 8}, {0, 8}}},
                 {{{4.5f, 0}, {8, 0}, {8, 8}}}, {{{4.5f, 0}, {8, 8}, {4.5f, 8}}}};
        owners = {2, 3};
        for (int y = 0; y < size; ++y) edgePixels.push_back({4, y});
    }
    SUBCASE("diagonal: the pixels belong to the triangle whose left edge it is") {
        scene = {{{{0, 0}, {8, 0}, {8, 8}}}, {{{0, 0}, {8, 8}, {0, 8}}}};
        owners = {0};
        for (int i = 0; i < size; ++i) edgePixels.push_back({i, i});
    }
    SUBCASE("anti-diagonal: likewise") {
        scene = {{{{0, 0}, {8, 0}, {0, 8}}}, {{{8, 0}, {8, 8}, {0, 8}}}};
        owners = {1};
        for (int i = 0; i < size; ++i) edgePixels.push_back({i, size - 1 - i});
    }
    // The same in the other winding: ownership is a property of the geometry (R4).
    for (const bool reverse : {false, true}) {
        std::vector<Corners> submitted = scene;
        if (reverse) {
            for (Corners& c : submitted) std::swap(c[1], c[2]);
        }
        const std::vector<TriangleSetup> triangles = SetUp(submitted, size, size);
        REQUIRE(triangles.size() == submitted.size());
        for (const int tileSize : {2, 4, 8}) {
            RecordingSink sink(size, size);
            Rasterize(triangles, size, size, {tileSize, 1, false}, sink);
            CHECK(sink.violations == 0);
            for (int y = 0; y < size; ++y) {
                for (int x = 0; x < size; ++x) {
                    CAPTURE(x);
                    CAPTURE(y);
                    CHECK(sink.Count(x, y) == 1);
                }
            }
            for (const std::pair<int, int>& pixel : edgePixels) {
                CAPTURE(pixel.first);
                CAPTURE(pixel.second);
                CHECK(std::find(owners.begin(), owners.end(), sink.Owner(pixel.first, pixel.second)) != owners.end());
            }
        }
    }
}

TEST_CASE("A fan of triangles around a vertex on a pixel centre covers that centre exactly once (R5 b)") {
    const int size = 40;
    const ScreenPosition centre{20.5f, 20.5f};
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> jitter(-0.3, 0.3);
    std::uniform_int_distribution<int> order(0, 7);
    const double pi = 3.14159265358979323846;
    for (const int count : {8, 9, 12, 16, 31, 64}) {
        for (const bool jittered : {false, true}) {
            CAPTURE(count);
            CAPTURE(jittered);
            // Unjittered fans with 4 | count have edges exactly horizontal and vertical through the
            // centre, and diagonals through centres when 8 | count.
            std::vector<ScreenPosition> rim;
            for (int k = 0; k < count; ++k) {
                const double angle = (k + (jittered ? jitter(rng) : 0.0)) * 2 * pi / count;
                const double radius = 15.0;
                rim.push_back({float(std::round((centre.x + radius * std::cos(angle)) * 4) / 4),
                               float(std::round((centre.y + radius * std::sin(angle)) * 4) / 4)});
            }
            std::vector<Corners> scene;
            for (int k = 0; k < count; ++k) {
                Corners c = {centre, rim[k], rim[(k + 1) % count]};
                const int o = order(rng);
                std::rotate(c.begin(), c.begin() + o % 3, c.end());
                if (o & 4) std::swap(c[1], c[2]);
                scene.push_back(c);
            }
            const std::vector<TriangleSetup> triangles = SetUp(scene, size, size);
            REQUIRE(triangles.size() == scene.size());
            RecordingSink sink(size, size);
            Rasterize(triangles, size, size, {16, 2, false}, sink);
            CHECK(sink.violations == 0);
            CHECK(sink.Count(20, 20) == 1);
            CHECK(sink.MaxCount() == 1);
            // No hole inside the fan's polygon.
            std::vector<FixedPoint> polygon;
            for (const ScreenPosition& p : rim) polygon.push_back(Snap(p));
            for (int y = 0; y < size; ++y) {
                for (int x = 0; x < size; ++x) {
                    const int inside = InsidePolygon(polygon, x, y);
                    if (inside != 0) CHECK(sink.Count(x, y) == (inside > 0 ? 1 : 0));
                }
            }
        }
    }
}

TEST_CASE("A tessellated hemisphere is watertight: no pixel covered twice, no hole inside (R5 c)") {
    // Odd framebuffer sides exercise the scissor of quads that hang over the edge.
    const int width = 203, height = 197;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> offset(0.0f, 1.0f);
    std::uniform_int_distribution<int> order(0, 7);
    for (int trial = 0; trial < 4; ++trial) {
        CAPTURE(trial);
        const Mesh mesh = Hemisphere(101.0f + offset(rng), 98.0f + offset(rng), 90.0f + 4 * offset(rng),
                                     14 + 4 * trial, 18 + 6 * trial, uint32_t(100 + trial));
        std::vector<int> orders(mesh.triangles.size());
        for (int& o : orders) o = order(rng);
        // The mesh itself must not fold once snapped, or no rasterizer could make it watertight.
        const std::vector<TriangleSetup> canonical = SetUp(MeshTriangles(mesh, {}), width, height);
        REQUIRE(!canonical.empty());
        for (const TriangleSetup& t : canonical) REQUIRE(t.reversed == canonical[0].reversed);
        CHECK(mesh.latticeVertices > 20);
        const std::vector<TriangleSetup> triangles = SetUp(MeshTriangles(mesh, orders), width, height);
        std::vector<FixedPoint> silhouette;
        for (const int v : mesh.silhouette) silhouette.push_back(Snap(mesh.vertices[size_t(v)]));
        for (const int tileSize : {16, 64}) {
            CAPTURE(tileSize);
            RecordingSink sink(width, height);
            Rasterize(triangles, width, height, {tileSize, 2, false}, sink);
            CHECK(sink.violations == 0);
            CHECK(sink.MaxCount() == 1);
            int holes = 0, outside = 0, insidePixels = 0;
            for (int y = 0; y < height; ++y) {
                for (int x = 0; x < width; ++x) {
                    const int inside = InsidePolygon(silhouette, x, y);
                    if (inside > 0) ++insidePixels;
                    if (inside > 0 && sink.Count(x, y) != 1) ++holes;
                    if (inside < 0 && sink.Count(x, y) != 0) ++outside;
                }
            }
            CHECK(insidePixels > 20000);
            CHECK(holes == 0);
            CHECK(outside == 0);
        }
    }
}

TEST_CASE("Zero-area and collinear triangles cover nothing (R5 d)") {
    const std::vector<Corners> degenerate = {
        {{{3.5f, 3.5f}, {3.5f, 3.5f}, {3.5f, 3.5f}}},      // one point, on a pixel centre
        {{{1.5f, 2.5f}, {1.5f, 2.5f}, {9.5f, 7.25f}}},     // two coincident corners
        {{{0.5f, 0.5f}, {3.5f, 3.5f}, {7.5f, 7.5f}}},      // collinear through pixel centres
        {{{0.5f, 4.5f}, {7.5f, 4.5f}, {3.5f, 4.5f}}},      // a horizontal line of centres
        {{{4.5f, 0.5f}, {4.5f, 9.5f}, {4.5f, 2.0f}}},      // a vertical one
        {{{1.0f, 1.0f}, {2.0f, 3.0f}, {5.0f, 9.0f}}},      // collinear, sloped
    };
    for (const Corners& c : degenerate) {
        TriangleSetup t;
        CHECK(SetupTriangle(c, 16, 16, 0, &t) == SetupResult::Degenerate);
        Corners reversed = c;
        std::swap(reversed[0], reversed[2]);
        CHECK(SetupTriangle(reversed, 16, 16, 0, &t) == SetupResult::Degenerate);
    }
    CHECK(SetUp(degenerate, 16, 16).empty());
}

TEST_CASE("CW and CCW submissions of a mesh give identical coverage and edge values (R4)") {
    const int width = 160, height = 150;
    const Mesh mesh = Hemisphere(80.3f, 74.9f, 70.0f, 16, 20, 3);
    std::mt19937 rng(9);
    std::uniform_int_distribution<int> order(0, 7);
    std::vector<int> counterClockwise(mesh.triangles.size(), 0), clockwise(mesh.triangles.size(), 4),
        mixed(mesh.triangles.size());
    for (int& o : mixed) o = order(rng);
    const Rendered a = Render(SetUp(MeshTriangles(mesh, counterClockwise), width, height), width, height);
    const Rendered b = Render(SetUp(MeshTriangles(mesh, clockwise), width, height), width, height);
    const Rendered c = Render(SetUp(MeshTriangles(mesh, mixed), width, height), width, height);
    CHECK(a.violations + b.violations + c.violations == 0);
    CHECK(a.stats.coveredPixels > 10000);
    CHECK(a.pixels == b.pixels);
    CHECK(a.pixels == c.pixels);
}

TEST_CASE("Forcing the int64 kernel for every triangle changes nothing (R4)") {
    const int width = 300, height = 200;
    const std::vector<TriangleSetup> triangles = SetUp(RandomTriangles(400, width, height, 21), width, height);
    const Rendered automatic = Render(triangles, width, height);
    const Rendered forced = Render(triangles, width, height, {64, 0, true});
    CHECK(automatic.stats.int32Triangles > 100);
    CHECK(automatic.stats.int32Triangles < triangles.size());
    CHECK(forced.stats.int32Triangles == 0);
    CHECK(automatic.violations + forced.violations == 0);
    CHECK(automatic.pixels == forced.pixels);
    CHECK(automatic.pixels == BruteForce(triangles, width, height));
}

TEST_CASE("Last writer wins, identically for threads {1,2,3,7} x tile sizes {16,...,256} (R7)") {
    const int width = 250, height = 170;
    const std::vector<TriangleSetup> triangles = SetUp(RandomTriangles(300, width, height, 33), width, height);
    const std::vector<PixelRecord> reference = BruteForce(triangles, width, height);
    for (const int threads : {1, 2, 3, 7}) {
        for (const int tileSize : {16, 32, 64, 128, 256}) {
            CAPTURE(threads);
            CAPTURE(tileSize);
            const Rendered r = Render(triangles, width, height, {tileSize, threads, false});
            CHECK(r.violations == 0);
            CHECK(r.pixels == reference);
        }
    }
}

TEST_CASE("Binning keeps submission order and drops only tiles a triangle cannot cover (R7)") {
    const int width = 250, height = 170;
    const std::vector<TriangleSetup> triangles = SetUp(RandomTriangles(200, width, height, 44), width, height);
    const TileGrid grid(width, height, 32);
    const std::vector<std::vector<uint32_t>> bins = BinTriangles(triangles, grid);
    REQUIRE(int(bins.size()) == grid.Count());
    for (int tile = 0; tile < grid.Count(); ++tile) {
        const std::vector<uint32_t>& bin = bins[size_t(tile)];
        CHECK(std::is_sorted(bin.begin(), bin.end()));
        const PixelRect rect = grid.Tile(tile);
        for (size_t i = 0; i < triangles.size(); ++i) {
            bool covers = false;
            for (int y = rect.y0; y < rect.y1 && !covers; ++y)
                for (int x = rect.x0; x < rect.x1 && !covers; ++x) covers = triangles[i].CoversPixel(x, y);
            if (covers) CHECK(std::binary_search(bin.begin(), bin.end(), uint32_t(i)));
        }
    }
}

TEST_CASE("The quad-row coverage kernel equals its scalar reference on every compiled SIMD target (R9, R22)") {
    // Rows from real triangles: every quad row of their bounds, int64 always and int32 where the
    // triangle fits, plus synthetic rows around the thresholds for every length class.
    const int width = 300, height = 200;
    const std::vector<TriangleSetup> triangles = SetUp(RandomTriangles(150, width, height, 55), width, height);
    std::vector<std::pair<QuadRowEdges<int64_t>, size_t>> rows64;
    std::vector<std::pair<QuadRowEdges<int32_t>, size_t>> rows32;
    for (const TriangleSetup& t : triangles) {
        const int x0 = t.bounds.x0 & ~1;
        const size_t quads = size_t(t.bounds.x1 - x0 + 1) / 2;
        for (int y = t.bounds.y0 & ~1; y < t.bounds.y1; y += 2) {
            const QuadRowEdges<int64_t> row = MakeQuadRowEdges(t, x0, y);
            rows64.push_back({row, quads});
            if (t.fitsInt32) rows32.push_back({NarrowQuadRowEdges(row), quads});
        }
    }
    std::mt19937 rng(66);
    std::uniform_int_distribution<int> small(-3000, 3000), threshold(-1, 0);
    for (const size_t count : {0u, 1u, 2u, 3u, 4u, 7u, 8u, 9u, 15u, 16u, 17u, 31u, 33u, 100u}) {
        for (int k = 0; k < 20; ++k) {
            QuadRowEdges<int32_t> row;
            for (int e = 0; e < 3; ++e) {
                row.start[e] = small(rng) * 8;
                row.stepX[e] = small(rng) / 16;
                row.stepY[e] = small(rng);
                row.threshold[e] = threshold(rng);
            }
            rows32.push_back({row, count});
            QuadRowEdges<int64_t> wide;
            for (int e = 0; e < 3; ++e) {
                // Far from zero in int64 terms, still crossing the threshold along the row.
                wide.stepX[e] = int64_t(row.stepX[e]) << 20;
                wide.start[e] = -wide.stepX[e] * int64_t(count) + row.start[e];
                wide.stepY[e] = int64_t(row.stepY[e]) << 20;
                wide.threshold[e] = row.threshold[e];
            }
            rows64.push_back({wide, count});
        }
    }
    REQUIRE(rows32.size() > 500);
    REQUIRE(rows64.size() > 1000);

    const auto compare = [](const auto& rows, const std::string& target) {
        size_t mismatches = 0, coveredQuads = 0, partialQuads = 0;
        for (const auto& [row, count] : rows) {
            std::vector<uint8_t> simd(QuadMaskCapacity(count) + 1, 0xAA), scalar(count);
            QuadRowCoverage(row, count, simd.data());
            QuadRowCoverageScalar(row, count, scalar.data());
            for (size_t q = 0; q < count; ++q) {
                mismatches += simd[q] != scalar[q] ? 1 : 0;
                coveredQuads += scalar[q] != 0 ? 1 : 0;
                partialQuads += scalar[q] != 0 && scalar[q] != 15 ? 1 : 0;
            }
            mismatches += simd.back() != 0xAA ? 1 : 0;  // nothing written past the capacity
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
        CHECK(coveredQuads > 100);
        CHECK(partialQuads > 100);
    };
    const std::vector<std::string> ran = softcam::test::ForEachSimdTarget([&](const std::string& target) {
        compare(rows64, target);
        compare(rows32, target);
    });
    std::string list;
    for (const std::string& t : ran) list += t + " ";
    MESSAGE("quad coverage kernel ran on: " << list);
    CHECK(!ran.empty());
}

TEST_CASE("The multi-row coverage kernel equals the scalar reference row by row, on every compiled SIMD target") {
    // Every quad row of real triangles' bounds in one call per triangle, int64 always and int32
    // where the triangle fits, into rows of a stride above the capacity.
    const int width = 300, height = 200;
    const std::vector<TriangleSetup> triangles = SetUp(RandomTriangles(150, width, height, 91), width, height);
    size_t rowsChecked = 0, narrowTriangles = 0;
    const std::vector<std::string> ran = softcam::test::ForEachSimdTarget([&](const std::string& target) {
        size_t mismatches = 0;
        for (const TriangleSetup& t : triangles) {
            if (t.bounds.Empty()) continue;
            const int x0 = t.bounds.x0 & ~1, y0 = t.bounds.y0 & ~1;
            const size_t quads = size_t(t.bounds.x1 - x0 + 1) / 2, rows = size_t(t.bounds.y1 - y0 + 1) / 2;
            const size_t stride = QuadMaskCapacity(quads) + 3;
            const QuadRowEdges<int64_t> first = MakeQuadRowEdges(t, x0, y0);
            for (const bool narrow : {false, true}) {
                if (narrow && !t.fitsInt32) continue;
                narrowTriangles += narrow;
                std::vector<uint8_t> masks(rows * stride + 1, 0xAA);
                if (narrow) {
                    QuadRowsCoverage(NarrowQuadRowEdges(first), rows, quads, stride, masks.data());
                } else {
                    QuadRowsCoverage(first, rows, quads, stride, masks.data());
                }
                std::vector<uint8_t> scalar(quads);
                for (size_t r = 0; r < rows; ++r) {
                    QuadRowCoverageScalar(MakeQuadRowEdges(t, x0, y0 + 2 * int(r)), quads, scalar.data());
                    for (size_t q = 0; q < quads; ++q) mismatches += masks[r * stride + q] != scalar[q] ? 1 : 0;
                    ++rowsChecked;
                }
                mismatches += masks.back() != 0xAA ? 1 : 0;  // nothing written past the last row's capacity
            }
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
    });
    CHECK(ran.size() > 1);
    CHECK(rowsChecked > 1000);
    CHECK(narrowTriangles > 100);
}

TEST_CASE("CompactQuads keeps the covered quads in order with the tile scissor, as the scalar reference, on every compiled SIMD target") {
    // Rows of random masks (the bytes past each row's quadCount too, up to its capacity: they are
    // not the row's and must be ignored), at random even origins, with the scissor's limits
    // beyond the rows or cutting their last column and row (an odd frame edge).
    std::mt19937 rng(808);
    struct Case {
        std::vector<uint8_t> masks;
        size_t rows = 0, quadCount = 0, stride = 0;
        int x0 = 0, y0 = 0, xLimit = 0, yLimit = 0;
    };
    std::vector<Case> cases;
    for (size_t k = 0; k < 400; ++k) {
        Case c;
        c.quadCount = k % 37;
        c.rows = 1 + k % 5;
        c.stride = QuadMaskCapacity(c.quadCount) + (k % 3) * 16;
        c.x0 = 2 * std::uniform_int_distribution<int>(0, 2000)(rng);
        c.y0 = 2 * std::uniform_int_distribution<int>(0, 2000)(rng);
        const int right = c.x0 + 2 * int(c.quadCount), bottom = c.y0 + 2 * int(c.rows);
        c.xLimit = k % 4 == 1 ? right - 1 : right + int(k % 7);
        c.yLimit = k % 4 == 2 ? bottom - 1 : k % 4 == 3 ? c.y0 + 1 : bottom + int(k % 5);
        // Mostly empty or full quads, as a triangle's bounds have, and some of every mask.
        std::uniform_int_distribution<int> kind(0, 9), any(0, 15);
        c.masks.resize(c.rows * c.stride);
        for (uint8_t& m : c.masks) {
            const int draw = kind(rng);
            m = uint8_t(draw < 4 ? 0 : draw < 7 ? 15 : any(rng));
        }
        cases.push_back(std::move(c));
    }
    size_t keptQuads = 0, cutQuads = 0;
    const std::vector<std::string> ran = softcam::test::ForEachSimdTarget([&](const std::string& target) {
        size_t mismatches = 0, overwrites = 0;
        for (const Case& c : cases) {
            const size_t capacity = c.rows * c.quadCount + kMaxQuadsPerVector;
            std::vector<int32_t> x(capacity + 1, -7), y(capacity + 1, -7), rx(capacity), ry(capacity);
            std::vector<uint8_t> m(capacity + 1, 0xEE), rm(capacity);
            const CompactedQuads kernel = CompactQuads(c.masks.data(), c.rows, c.quadCount, c.stride, c.x0, c.y0,
                                                       c.xLimit, c.yLimit, x.data(), y.data(), m.data());
            const CompactedQuads reference = CompactQuadsScalar(c.masks.data(), c.rows, c.quadCount, c.stride, c.x0,
                                                                c.y0, c.xLimit, c.yLimit, rx.data(), ry.data(), rm.data());
            mismatches += kernel.quads != reference.quads || kernel.coveredPixels != reference.coveredPixels;
            for (size_t q = 0; q < std::min(kernel.quads, reference.quads); ++q) {
                mismatches += x[q] != rx[q] || y[q] != ry[q] || m[q] != rm[q];
                cutQuads += rm[q] != c.masks[size_t((ry[q] - c.y0) / 2) * c.stride + size_t((rx[q] - c.x0) / 2)];
            }
            overwrites += x.back() != -7 || y.back() != -7 || m.back() != 0xEE;  // nothing past the capacity
            keptQuads += reference.quads;
        }
        CAPTURE(target);
        CHECK(mismatches == 0);
        CHECK(overwrites == 0);
    });
    MESSAGE("quad compaction kernel ran on: " << softcam::test::Join(ran));
    CHECK(ran.size() > 1);
    CHECK(keptQuads > 5000);
    CHECK(cutQuads > 100);  // the scissor took pixels off
}

TEST_CASE("The rasterizer gives identical output on every compiled SIMD target (R22)") {
    const int width = 250, height = 170;
    std::vector<Corners> scene = RandomTriangles(300, width, height, 77);
    const Mesh mesh = Hemisphere(125.2f, 84.7f, 80.0f, 12, 16, 8);
    for (const Corners& c : MeshTriangles(mesh, {})) scene.push_back(c);
    const std::vector<TriangleSetup> triangles = SetUp(scene, width, height);
    const std::vector<PixelRecord> reference = BruteForce(triangles, width, height);
    softcam::test::ForEachSimdTarget([&](const std::string& target) {
        CAPTURE(target);
        for (const bool forceInt64 : {false, true}) {
            const Rendered r = Render(triangles, width, height, {32, 2, forceInt64});
            CHECK(r.violations == 0);
            CHECK(r.pixels == reference);
            CHECK(r.kernelQuads > 10000);  // the hemisphere's small triangles are of shift 0
        }
    });
}

TEST_CASE("FlatHashMap keeps every key through growth and answers absent keys") {
    softcam::raster::FlatHashMap<uint32_t> map(4);
    std::mt19937_64 rng(5);
    std::vector<uint64_t> keys;
    for (uint32_t k = 0; k < 50000; ++k) {
        // Structured keys like the mesh's (lattice coordinates packed in bits) and random ones.
        const uint64_t key = k % 2 ? (uint64_t(k) << 32) | (k * 7u) : rng() >> 1;
        const auto [value, inserted] = map.TryEmplace(key, k);
        if (!inserted) continue;
        CHECK(*value == k);
        keys.push_back(key);
    }
    CHECK(map.Size() == keys.size());
    size_t wrong = 0;
    for (size_t k = 0; k < keys.size(); ++k) {
        const uint32_t* v = map.Find(keys[k]);
        wrong += v == nullptr;
        // A second insert of a present key keeps the first value.
        wrong += !v || map.TryEmplace(keys[k], 12345u).second;
    }
    CHECK(wrong == 0);
    CHECK(map.Find(uint64_t(1) << 63) == nullptr);  // random keys are below 2^63
    softcam::raster::FlatHashSet set;
    set.Insert(42);
    CHECK(set.Contains(42));
    CHECK_FALSE(set.Contains(43));
}
