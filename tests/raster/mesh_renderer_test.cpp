// The GPU path end to end (issue 4 "Guarantees, tested"): the proxy mesh's error model (D13),
// watertight coverage for every lens (D11), bit-exactness over threads, tile sizes and SIMD
// targets (D1), and accuracy against the exact renderer with the gpu footprint policy (D13).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

#include <xmmintrin.h>

#include <tbb/task_arena.h>

#include "core/image_compare.h"
#include "core/image_io.h"
#include "core/mip.h"
#include "core/tile_cache.h"
#include "core/tile_source.h"
#include "raster/exact_renderer.h"
#include "raster/mesh_renderer.h"
#include "raster/proxy_mesh.h"
#include "tests/test_util.h"

using namespace softcam;
using namespace softcam::raster;

namespace {

bool Identical(const ImageRGBA& a, const ImageRGBA& b) {
    return a.Width() == b.Width() && a.Height() == b.Height() &&
           std::memcmp(a.Data(), b.Data(), a.PixelCount() * 4 * sizeof(float)) == 0;
}

uint64_t Fnv1a(const ImageRGBA& image) {
    uint64_t h = 1469598103934665603ull;
    const auto* bytes = reinterpret_cast<const unsigned char*>(image.Data());
    for (size_t i = 0; i < image.PixelCount() * 4 * sizeof(float); ++i) h = (h ^ bytes[i]) * 1099511628211ull;
    return h;
}

// Bit equality of doubles (NaN payloads and signed zeros included).
bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// The default raster frame, with its per-pixel debug buffers.
ImageRGBA RenderWithDebug(const MipChain& chain, const InputMapping& mapping, const View& view, RasterDebug* debug) {
    RasterRenderOptions options;
    options.debug = debug;
    return RenderRaster(chain, mapping, view, options);
}

View MakeView(const std::string& text, int w, int h, Projection p = Projection::Spherical) {
    return ResolveView(ViewSpec::Parse(text), w, h, p);
}

// Views covering every lens, blends, zooms, the output seam and poles.
const char* const kViews[] = {
    "lens=perspective,fov=70,yaw=20,pitch=10",
    "lens=perspective,fov=150,yaw=-60,pitch=-35",
    "lens=auto,fov=90,yaw=100,pitch=20",
    "lens=auto,fov=200,yaw=0,pitch=0",
    "lens=cylindrical,fov=250,yaw=45,pitch=5",
    "lens=spherical,fov=360,yaw=0,pitch=0",
    "lens=spherical,fov=300,yaw=170,pitch=30",
    "lens=fisheye,fov=220,yaw=-30,pitch=60",
    "lens=fisheye,fov=360,yaw=0,pitch=0",
};

// More views for the accuracy sweep, where the mesh's error bound depends on the lens and the
// zoom (MeshOptions::maxErrorPixels, maxErrorPixelsMinified): perspective from 10 to 100
// degrees, the input seam, high and low pitches (not the input's pole itself: 41 dB on
// forest.exr at fov 40, pitch 80, with either bound, so not the mesh's doing;
// docs/rasterizer.md); curved lenses zoomed in until they magnify, near the input's poles too.
const char* const kZoomViews[] = {
    "lens=perspective,fov=100,yaw=178,pitch=-20",
    "lens=perspective,fov=10,yaw=30,pitch=5",
    "lens=perspective,fov=25,yaw=-120,pitch=-60",
    "lens=perspective,fov=59,yaw=90,pitch=40",
    "lens=fisheye,fov=40,yaw=60,pitch=75",
    "lens=fisheye,fov=120,yaw=0,pitch=-20",
    "lens=cylindrical,fov=60,yaw=-150,pitch=10",
    "lens=spherical,fov=100,yaw=120,pitch=-70",
};

// The mesh's interpolation error at random points of its triangles that land on screen, each
// weighted by its triangle's screen area, so that `over` / `samples` is a fraction of screen area
// (the mesh is densest exactly where it is worst, at the singular points).
struct SampledError {
    double samples = 0, over = 0, worst = 0;
};
SampledError SampleInterpolationError(const ProxyMesh& mesh, const InputMapping& mapping, const View& view,
                                      std::mt19937& rng) {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    SampledError out;
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        const std::array<uint32_t, 3>& corners = mesh.triangles[t];
        double sx[3], sy[3];
        for (int k = 0; k < 3; ++k) {
            const MeshVertex& p = mesh.vertices[corners[k]];
            sx[k] = p.x / p.w, sy[k] = p.y / p.w;
            // Unwrapped across the output seam, as the renderer draws it.
            const double period = mesh.seamPeriodPixels;
            if (period > 0 && k > 0) sx[k] += period * std::round((sx[0] - sx[k]) / period);
        }
        // The renderer culls the fisheye triangles that wrap around the antipode.
        if (mesh.fisheyeRim && WrapsFisheyeAntipode(mesh, t)) continue;
        const double area = 0.5 * std::fabs((sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]));
        if (!std::isfinite(area)) continue;
        for (int k = 0; k < 4; ++k) {
            double a = unit(rng), b = unit(rng);
            if (a + b > 1) a = 1 - a, b = 1 - b;
            const double e = InterpolationError(mesh, mapping, view, t, {1 - a - b, a, b});
            if (e < 0) continue;
            // Only points that land on screen matter.
            const double u = (1 - a - b) * mesh.vertices[corners[0]].u + a * mesh.vertices[corners[1]].u +
                             b * mesh.vertices[corners[2]].u;
            const double v = (1 - a - b) * mesh.vertices[corners[0]].v + a * mesh.vertices[corners[1]].v +
                             b * mesh.vertices[corners[2]].v;
            Vec2 pixel;
            if (!view.DirectionToPixel(mapping.TexelToDirection(u, v), &pixel) || pixel.x < 0 ||
                pixel.x > view.width || pixel.y < 0 || pixel.y > view.height)
                continue;
            out.samples += area;
            out.worst = std::max(out.worst, e);
            if (e > 0.125) out.over += area;
        }
    }
    return out;
}

}  // namespace

TEST_CASE("proxy mesh: the interpolation error stays within 0.125 px (D13) away from lens singularities") {
    const InputMapping mapping = InputMapping::Spherical(4096, 2048);
    std::mt19937 rng(7);
    for (const char* text : kViews) {
        INFO(std::string(text));
        const View view = MakeView(text, 640, 400);
        const ProxyMesh mesh = BuildProxyMesh(mapping, view);
        CHECK(!mesh.stats.budgetReached);
        CHECK(mesh.triangles.size() > 0);
        CHECK(mesh.triangles.size() < 400000);
        const SampledError error = SampleInterpolationError(mesh, mapping, view, rng);
        MESSAGE(std::string(text) << ": " << mesh.triangles.size() << " triangles (root aspect " << mesh.stats.rootAspect
                                  << "), " << mesh.stats.cellsOverBound << " cells over the bound, worst sampled error "
                                  << error.worst << " px, screen fraction over " << error.over / error.samples);
        CHECK(error.samples > 0);
        // The exceptions are the cells at the lens's singular points (the spherical lens's poles,
        // the fisheye's antipode), where refinement stops at a quarter pixel.
        CHECK(error.over <= 0.001 * error.samples);
    }
}

TEST_CASE("proxy mesh: the root grid's aspect follows the map's curvature, with fewer triangles and the same bound") {
    // A cylindrical lens at pitch 0 maps longitude linearly: its error lies along the rows alone,
    // and roots with 4 or 8 times the rows meet the bound with a fraction of the cells. A
    // perspective view of the sphere takes twice the columns; the full-sphere spherical lens,
    // whose map is linear, keeps the square grid.
    const InputMapping mapping = InputMapping::Spherical(4096, 2048);
    MeshOptions square;
    square.chooseRootAspect = false;
    struct Case {
        const char* view;
        int aspect;  ///< the expected sign of MeshStats::rootAspect
    };
    std::mt19937 rng(11);
    for (const Case& c : {Case{"lens=cylindrical,fov=300", 1}, Case{"lens=cylindrical,fov=150,yaw=30", 1},
                          Case{"lens=perspective,fov=90", -1}, Case{"lens=spherical,fov=360", 0}}) {
        INFO(std::string(c.view));
        const View view = MakeView(c.view, 1920, 1080);
        const ProxyMesh chosen = BuildProxyMesh(mapping, view);
        const ProxyMesh squareMesh = BuildProxyMesh(mapping, view, square);
        const SampledError error = SampleInterpolationError(chosen, mapping, view, rng);
        MESSAGE(std::string(c.view) << ": root aspect " << chosen.stats.rootAspect << ", " << chosen.triangles.size()
                                    << " triangles (square roots: " << squareMesh.triangles.size()
                                    << "), worst sampled error " << error.worst << " px");
        CHECK(squareMesh.stats.rootAspect == 0);
        CHECK((chosen.stats.rootAspect > 0) - (chosen.stats.rootAspect < 0) == c.aspect);
        CHECK(chosen.stats.rootCells == squareMesh.stats.rootCells << std::abs(chosen.stats.rootAspect));
        if (c.aspect != 0) CHECK(chosen.triangles.size() < squareMesh.triangles.size());
        CHECK(error.samples > 0);
        CHECK(error.over <= 0.001 * error.samples);
        CHECK(chosen.stats.cellsOverBound == 0);
    }
}

TEST_CASE("proxy mesh: the same vertices and triangles for any thread count, each lattice point made once") {
    // The lattice's numbering is worked out per depth in parallel (NumberLattice) and must be the
    // one a serial walk gives: renders do not show a vertex's number, so compare the meshes
    // themselves. Views with 2:1 balance splits (their cells find made points by FindVertex),
    // a root aspect other than square (the refinement starts again from other roots), the input
    // seam and a pole; a planar and a partial cylindrical input besides the sphere.
    const InputMapping sphere = InputMapping::Spherical(2048, 1024);
    const InputMapping plane = InputMapping::Planar(2048, 1024, 120 * kDegrees, std::nan(""), std::nan(""));
    const InputMapping cylinder = InputMapping::Cylindrical(2048, 1024, -100 * kDegrees, 100 * kDegrees, 50 * kDegrees,
                                                            -50 * kDegrees);
    struct Case {
        const InputMapping* mapping;
        const char* view;
    };
    const Case cases[] = {
        {&sphere, "lens=perspective,fov=150,yaw=30,pitch=10"}, {&sphere, "lens=fisheye,fov=300"},
        {&sphere, "lens=cylindrical,fov=300"},                 {&sphere, "lens=perspective,fov=90,yaw=180"},
        {&sphere, "lens=perspective,fov=40,pitch=80"},         {&plane, "lens=perspective,fov=90"},
        {&plane, "lens=auto,fov=110,yaw=-20,pitch=5"},         {&cylinder, "lens=perspective,fov=150,yaw=20,pitch=10"},
    };
    size_t balanced = 0, reshaped = 0;
    for (const Case& c : cases) {
        INFO(std::string(c.view));
        const View view = MakeView(c.view, 1280, 720, c.mapping->projection);
        std::vector<ProxyMesh> meshes;
        for (int threads : {1, 2, 7}) {
            tbb::task_arena arena(threads);
            arena.execute([&] { meshes.push_back(BuildProxyMesh(*c.mapping, view)); });
        }
        const ProxyMesh& one = meshes[0];
        balanced += one.stats.balanceSplits > 0;
        reshaped += one.stats.rootAspect != 0;
        for (size_t m = 1; m < meshes.size(); ++m) {
            const ProxyMesh& other = meshes[m];
            CHECK(other.triangles == one.triangles);
            REQUIRE(other.vertices.size() == one.vertices.size());
            size_t differing = 0;
            for (size_t k = 0; k < one.vertices.size(); ++k) {
                const MeshVertex& a = one.vertices[k];
                const MeshVertex& b = other.vertices[k];
                differing += !(SameBits(a.u, b.u) && SameBits(a.v, b.v) && SameBits(a.x, b.x) && SameBits(a.y, b.y) &&
                               SameBits(a.w, b.w) && SameBits(a.cx, b.cx) && SameBits(a.cy, b.cy) &&
                               SameBits(a.cz, b.cz) && a.status == b.status);
            }
            CHECK(differing == 0);
        }
        // A lattice point's texture coordinate is a pure function of it and tells it apart
        // (the seam's column has u = W, not 0): two vertices with one (u, v) would be one point
        // made twice.
        std::vector<std::pair<double, double>> points;
        points.reserve(one.vertices.size());
        for (const MeshVertex& v : one.vertices) points.emplace_back(v.u, v.v);
        std::sort(points.begin(), points.end());
        CHECK(std::adjacent_find(points.begin(), points.end()) == points.end());
        MESSAGE(std::string(c.view) << ": " << one.vertices.size() << " vertices, " << one.triangles.size()
                                    << " triangles, " << one.stats.balanceSplits << " balance splits, root aspect "
                                    << one.stats.rootAspect);
    }
    CHECK(balanced > 0);
    CHECK(reshaped > 0);
}

TEST_CASE("proxy mesh: refines with zoom and stays bounded for a terapixel input") {
    const InputMapping huge = InputMapping::Spherical(1 << 21, 1 << 20);  // 2 Tpx
    for (const char* text : {"lens=spherical,fov=360", "lens=perspective,fov=0.01,yaw=33,pitch=12",
                             "lens=perspective,fov=90,pitch=89"}) {
        INFO(std::string(text));
        const View view = MakeView(text, 1920, 1080);
        const ProxyMesh mesh = BuildProxyMesh(huge, view);
        MESSAGE(std::string(text) << ": " << mesh.triangles.size() << " triangles, depth " << mesh.stats.maxDepth);
        CHECK(mesh.triangles.size() > 0);
        CHECK(mesh.triangles.size() < 300000);
    }
}

TEST_CASE("proxy mesh: the error bound by lens and zoom: perspective and magnified curved cells at 0.125 px, minified ones at 0.05") {
    // The same views with every bound at 0.05 px: a pure perspective view and a magnified
    // fisheye view need fewer triangles at the defaults, a minified fisheye view the same mesh
    // (MeshOptions::maxErrorPixels, maxErrorPixelsMinified).
    MeshOptions tight;
    tight.maxErrorPixels = 0.05;
    const auto triangles = [](const InputMapping& mapping, const View& view, const MeshOptions& options) {
        return BuildProxyMesh(mapping, view, options).triangles.size();
    };
    const InputMapping small = InputMapping::Spherical(1024, 512);  // 163 texels a radian
    const InputMapping large = InputMapping::Spherical(16384, 8192);
    // 1920 px over 150 degrees: 733 px a radian, rho 0.22.
    const View magnified = MakeView("lens=fisheye,fov=150,yaw=20,pitch=10", 1920, 1080);
    // 640 px over 220 degrees: 167 px a radian, rho 16.
    const View minified = MakeView("lens=fisheye,fov=220,yaw=-30,pitch=60", 640, 400);
    const View perspective = MakeView("lens=perspective,fov=90,yaw=20,pitch=10", 1920, 1080);
    const size_t magnifiedDefault = triangles(small, magnified, {}), magnifiedTight = triangles(small, magnified, tight);
    const size_t minifiedDefault = triangles(large, minified, {}), minifiedTight = triangles(large, minified, tight);
    const size_t perspectiveDefault = triangles(large, perspective, {});
    const size_t perspectiveTight = triangles(large, perspective, tight);
    MESSAGE("magnified fisheye " << magnifiedDefault << " / " << magnifiedTight << ", minified fisheye " << minifiedDefault
                                 << " / " << minifiedTight << ", perspective " << perspectiveDefault << " / "
                                 << perspectiveTight << " triangles (defaults / 0.05 px)");
    CHECK(2 * magnifiedDefault < magnifiedTight);
    CHECK(minifiedDefault == minifiedTight);
    CHECK(2 * perspectiveDefault < perspectiveTight);
}

TEST_CASE("mesh renderer: watertight for every lens: no pixel covered twice, no hole inside the silhouette") {
    const InputMapping mapping = InputMapping::Spherical(512, 256);
    const MipChain chain(test::Panorama(512, 256));
    for (const char* text : kViews) {
        INFO(std::string(text));
        const View view = MakeView(text, 320, 200);
        RasterDebug debug;
        RenderWithDebug(chain, mapping, view, &debug);
        int twice = 0, holes = 0;
        for (int y = 0; y < view.height; ++y) {
            for (int x = 0; x < view.width; ++x) {
                const float count = debug.coverage.Pixel(x, y)[0];
                if (count > 1) ++twice;
                if (count == 0) {
                    // The silhouette (D11): pixels the lens shows a ray through, with the whole
                    // 3x3 neighbourhood in the lens's domain; for the pure fisheye, away from
                    // its rim by 4 px (the rim band is culled, ALGORITHMS §3.6 rule 4).
                    bool inside = true;
                    for (int dy = -1; dy <= 1 && inside; ++dy)
                        for (int dx = -1; dx <= 1 && inside; ++dx) {
                            Vec3 d;
                            inside = view.PixelToDirection(x + 0.5 + dx, y + 0.5 + dy, &d);
                        }
                    if (inside && view.lens.curved == LensType::Fisheye && view.lens.EffectiveAlpha() == 1.0) {
                        const Vec2 ab = view.PixelToLens(x + 0.5, y + 0.5);
                        inside = std::sqrt(ab.x * ab.x + ab.y * ab.y) * view.focal <
                                 FisheyeRadius(view.lens.fisheye, FisheyeMaxTheta(view.lens.fisheye)) * view.focal - 4;
                    }
                    if (inside) ++holes;
                }
            }
        }
        CHECK(twice == 0);
        CHECK(holes == 0);
    }
}

TEST_CASE("mesh renderer: identical for threads 1, 2, 3, 7 and tiles 16, 32, 64, 128 (D1)") {
    const InputMapping mapping = InputMapping::Spherical(512, 256);
    const MipChain chain(test::Panorama(512, 256));
    for (const char* text : {"lens=auto,fov=100,yaw=30,pitch=10", "lens=spherical,fov=360,yaw=180",
                             "lens=perspective,fov=120,pitch=-80"}) {
        INFO(std::string(text));
        const View view = MakeView(text, 250, 170);
        RasterRenderOptions options;
        options.threads = 1;
        options.tileSize = 64;
        const ImageRGBA reference = RenderRaster(chain, mapping, view, options);
        for (int threads : {1, 2, 3, 7}) {
            for (int tile : {16, 32, 64, 128}) {
                options.threads = threads;
                options.tileSize = tile;
                CAPTURE(threads);
                CAPTURE(tile);
                CHECK(Identical(RenderRaster(chain, mapping, view, options), reference));
            }
        }
        options.forceInt64 = true;
        CHECK(Identical(RenderRaster(chain, mapping, view, options), reference));
    }
}

TEST_CASE("mesh renderer: identical on every compiled SIMD target (R9, R22)") {
    const InputMapping mapping = InputMapping::Spherical(512, 256);
    const MipChain chain(test::Panorama(512, 256));
    const View view = MakeView("lens=auto,fov=140,yaw=-20,pitch=15", 240, 160);
    std::vector<uint64_t> hashes;
    const std::vector<std::string> targets =
        test::ForEachSimdTarget([&](const std::string&) { hashes.push_back(Fnv1a(RenderRaster(chain, mapping, view))); });
    MESSAGE("targets: " << targets.size());
    CHECK(targets.size() >= 2);
    for (uint64_t h : hashes) CHECK(h == hashes.front());
}

TEST_CASE("mesh renderer: accurate against the exact renderer (gpu footprint, D13) on the real panoramas") {
    for (const char* name : {"forest.exr", "courtyard.exr"}) {
        INFO(std::string(name));
        LoadedImage loaded = ReadImage(test::SharedData(std::string("hdri/") + name));
        const int w = loaded.pixels.Width(), h = loaded.pixels.Height();
        const InputMapping mapping = InputMapping::Spherical(w, h);
        const MipChain chain(std::move(loaded.pixels));
        std::vector<const char*> views(std::begin(kViews), std::end(kViews));
        views.insert(views.end(), std::begin(kZoomViews), std::end(kZoomViews));
        for (const char* text : views) {
            INFO(std::string(text));
            const View view = MakeView(text, 320, 200);
            RasterDebug debug;
            const ImageRGBA raster = RenderWithDebug(chain, mapping, view, &debug);
            const ImageRGBA exact = RenderExact(chain, mapping, view);
            // D13: PSNR on the linear values at exposure 0, clamped, over pixels both cover.
            const ImageComparison c = CompareImages(raster, exact);
            MESSAGE(std::string(name) << " " << std::string(text) << ": PSNR " << c.psnrDb << " dB, coverage mismatches "
                         << c.coverageMismatchCount);
            CHECK(c.psnrDb >= 45.0);
            // Texture-coordinate error in pixels: the texel-space difference mapped back to the
            // screen through the exact Jacobian, at pixels away from the seam and poles.
            size_t compared = 0, over = 0;
            for (int y = 1; y + 1 < view.height; y += 3) {
                for (int x = 1; x + 1 < view.width; x += 3) {
                    const float* uv = debug.uv.Pixel(x, y);
                    if (uv[3] == 0) continue;
                    Vec3 d, dx, dy;
                    if (!view.PixelToDirection(x + 0.5, y + 0.5, &d) || !view.PixelToDirection(x + 1.5, y + 0.5, &dx) ||
                        !view.PixelToDirection(x + 0.5, y + 1.5, &dy))
                        continue;
                    const TexelHit t = mapping.DirectionToTexel(d), tx = mapping.DirectionToTexel(dx),
                                   ty = mapping.DirectionToTexel(dy);
                    if (!t.inside || !tx.inside || !ty.inside) continue;
                    const double a = tx.u - t.u, b = ty.u - t.u, c2 = tx.v - t.v, d2 = ty.v - t.v;
                    if (std::fabs(a) > w / 4.0 || std::fabs(b) > w / 4.0) continue;  // the input seam
                    double du = uv[0] - t.u;
                    if (du > w / 2.0) du -= w;
                    if (du < -w / 2.0) du += w;
                    const double dv = uv[1] - t.v;
                    const double det = a * d2 - b * c2;
                    if (std::fabs(det) < 1e-12) continue;
                    const double px = (d2 * du - b * dv) / det, py = (-c2 * du + a * dv) / det;
                    ++compared;
                    // The float uv buffer itself holds u to about 2^-12 texels at this size.
                    if (std::sqrt(px * px + py * py) > 0.125) ++over;
                }
            }
            CHECK(compared > 0);
            CHECK(double(over) <= 0.002 * double(compared));
        }
    }
}

TEST_CASE("mesh renderer: golden hashes of a set of scenes (R9, D3: equal under g++ and clang++)") {
    // A change to any of these hashes changes softcam's reference output: it needs a reason in
    // the commit message (issue 4), never a silent regeneration.
    const InputMapping sphere = InputMapping::Spherical(512, 256);
    const MipChain chain(test::Panorama(512, 256));
    const InputMapping plane = InputMapping::Planar(512, 256, 80 * kDegrees, std::nan(""), std::nan(""));
    struct Golden {
        const char* view;
        bool planar;
        uint64_t hash;
    };
    const Golden goldens[] = {
        {"lens=perspective,fov=75,yaw=40,pitch=-20,roll=5", false, 0x6811d0d962762e8cull},
        {"lens=auto,fov=140,yaw=-100,pitch=30", false, 0xa0da40130ec7a338ull},
        {"lens=spherical,fov=360,yaw=180,pitch=0", false, 0x6b86885b23954ba7ull},
        {"lens=cylindrical,fov=200,yaw=10,pitch=10", false, 0xd0ff6198cf0a5ea2ull},
        {"lens=fisheye,fov=300,yaw=60,pitch=70", false, 0xb5cd58bb87318285ull},
        {"lens=perspective,fov=60,yaw=10,pitch=5", true, 0x69840094c576b8beull},
    };
    for (const Golden& g : goldens) {
        INFO(std::string(g.view));
        const InputMapping& mapping = g.planar ? plane : sphere;
        const View view = MakeView(g.view, 192, 128, mapping.projection);
        const uint64_t hash = Fnv1a(RenderRaster(chain, mapping, view));
        char text[32];
        std::snprintf(text, sizeof text, "0x%016llx", static_cast<unsigned long long>(hash));
        const std::string line = std::string(g.view) + (g.planar ? " (planar)" : "") + ": " + text;
        MESSAGE(line);
        CHECK(hash == g.hash);
    }
}

TEST_CASE("mesh renderer: through a tile pyramid (complete mode) it is bit-identical to the mip chain held whole") {
    const MipChain whole(test::Panorama(333, 171));
    const InputMapping mapping = InputMapping::Spherical(333, 171);
    for (int tile : {16, 64, 7}) {
        INFO("tile " << tile);
        auto source = std::shared_ptr<const TileSource>(MakeMemoryPyramid(MipChain(test::Panorama(333, 171)), tile));
        TileCache cache(source, {uint64_t{64} << 20, 2});
        for (const char* text : {"lens=auto,fov=100,yaw=180,pitch=10", "lens=fisheye,fov=200,yaw=-170,pitch=-75",
                                 "lens=spherical,fov=360"}) {
            INFO(std::string(text));
            const View view = MakeView(text, 96, 64);
            size_t fallbacks = 99;
            const ImageRGBA tiled = RenderRasterComplete(cache, mapping, view, {}, nullptr, &fallbacks);
            CHECK(fallbacks == 0);
            CHECK(Identical(tiled, RenderRaster(whole, mapping, view)));
        }
    }
}

TEST_CASE("mesh renderer: sub-texel precision near texel (1000000, 700000) of a 2^20 x 2^20 source (D4)") {
    // test::CoordinateProbe: the frame's R and G are the rasterizer's level-0 texel coordinates
    // relative to (X0, Y0).
    test::CoordinateProbe probe = test::MakeCoordinateProbe();
    constexpr double X0 = test::CoordinateProbe::X0, Y0 = test::CoordinateProbe::Y0;
    TileCache cache(probe.source, {uint64_t{64} << 20, 2});
    const InputMapping& mapping = probe.mapping;
    ViewSpec spec = probe.spec;
    spec.fov = 4e-4;  // about 0.1 texel per pixel: level 0, magnified
    const View view = ResolveView(spec, 64, 48, Projection::Planar);
    const ImageRGBA frame = RenderRasterComplete(cache, mapping, view);
    double worst = 0;
    for (int j = 0; j < 48; ++j) {
        for (int i = 0; i < 64; ++i) {
            Vec3 d;
            REQUIRE(view.PixelToDirection(i + 0.5, j + 0.5, &d));
            const TexelHit t = mapping.DirectionToTexel(d);
            const float* p = frame.Pixel(i, j);
            REQUIRE(p[3] == 1.0f);
            worst = std::max({worst, std::fabs(p[0] - (t.u - X0)), std::fabs(p[1] - (t.v - Y0))});
        }
    }
    MESSAGE("worst texel-coordinate error " << worst << " texels");
    // 1/256-texel quantisation (D4) plus the mesh's interpolation error (0.05 px = 0.005 texel).
    CHECK(worst < 1.0 / 64);
}

TEST_CASE("mesh renderer: the host's MXCSR (round-up, FTZ, DAZ) changes nothing (R23)") {
    const InputMapping mapping = InputMapping::Spherical(256, 128);
    const MipChain chain(test::Panorama(256, 128));
    const View view = MakeView("lens=auto,fov=130,yaw=50,pitch=-20", 120, 80);
    const ImageRGBA reference = RenderRaster(chain, mapping, view);
    const unsigned saved = _mm_getcsr();
    _mm_setcsr((saved & ~0x6000u) | 0x4000u | 0x8040u);  // round up, flush to zero, denormals are zero
    const ImageRGBA hostile = RenderRaster(chain, mapping, view);
    _mm_setcsr(saved);
    CHECK(Identical(hostile, reference));
}

TEST_CASE("mesh renderer: a narrow view into a wide planar input is covered (cells wide in angle are split, not culled)") {
    // A 120-degree planar input's central root cells span 13 degrees: their nine points can all
    // lie beyond a narrow view's cull margin although the view looks into the cell.
    const InputMapping plane = InputMapping::Planar(2048, 2048, 120 * kDegrees, std::nan(""), std::nan(""));
    const MipChain chain(test::Panorama(2048, 2048));
    for (const char* text : {"lens=perspective,fov=0.5,yaw=3.3,pitch=3.3", "lens=auto,fov=2,yaw=-3.4,pitch=-3.2"}) {
        INFO(std::string(text));
        const View view = MakeView(text, 64, 48, Projection::Planar);
        const ImageRGBA frame = RenderRaster(chain, plane, view);
        int empty = 0;
        for (int y = 0; y < 48; ++y)
            for (int x = 0; x < 64; ++x) empty += frame.Pixel(x, y)[3] == 0.0f;
        CHECK(empty == 0);
    }
}

TEST_CASE("mesh renderer: the background (alpha 0) fills every pixel no triangle covers, in a reused frame too") {
    // Each tile is cleared as the rasterizer reaches it (QuadSink::BeginTile), covered or not,
    // clipped at odd frame edges: a frame full of NaN from before comes out as a fresh one.
    const MipChain chain(test::Panorama(300, 100));
    const InputMapping partial = InputMapping::Spherical(300, 100, -1.5, 1.5, 0.5, -0.5);
    const View view = MakeView("lens=spherical,fov=360", 361, 181);
    // Black (written as zero bytes) and a colour (written pixel by pixel).
    for (const std::array<float, 3> colour : {std::array<float, 3>{0, 0, 0}, std::array<float, 3>{0.25f, 0.5f, 0.75f}}) {
        for (int tile : {16, 64, 128}) {
            CAPTURE(tile);
            CAPTURE(colour[0]);
            RasterRenderOptions options;
            options.tileSize = tile;
            options.background = colour;
            const ImageRGBA fresh = RenderRaster(chain, partial, view, options);
            ImageRGBA reused(361, 181);
            for (int y = 0; y < 181; ++y)
                for (int x = 0; x < 361; ++x)
                    for (int c = 0; c < 4; ++c) reused.Pixel(x, y)[c] = std::nanf("");
            RenderRasterInto(MipChainTexels(chain), partial, view, options, reused);
            CHECK(Identical(reused, fresh));
            int background = 0, seen = 0, other = 0;
            for (int y = 0; y < 181; ++y) {
                for (int x = 0; x < 361; ++x) {
                    const float* p = fresh.Pixel(x, y);
                    if (p[3] == 0.0f && p[0] == colour[0] && p[1] == colour[1] && p[2] == colour[2]) {
                        ++background;
                    } else if (p[3] > 0.0f) {
                        ++seen;
                    } else {
                        ++other;
                    }
                }
            }
            CHECK(other == 0);
            CHECK(background > 361 * 181 / 3);  // the extent is 172 of 360 degrees, 57 of 180
            CHECK(seen > 361 * 181 / 8);
            CHECK(fresh.Pixel(5, 90)[3] == 0.0f);  // longitude -175 degrees
            CHECK(fresh.Pixel(180, 90)[3] > 0.0f);  // straight ahead
        }
    }
}
