// The GL path (issue 7): OpenGL ES 3 through EGL surfaceless draws the CPU's snapped mesh from the
// CPU's half-float levels, and `softcam validate`'s comparison holds on Mesa llvmpipe for every
// lens on the real panoramas. Where the build has no EGL, the GL path must say so.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "core/image_compare.h"
#include "core/image_io.h"
#include "core/mip.h"
#include "raster/gl_renderer.h"
#include "raster/gl_validate.h"
#include "raster/mesh_renderer.h"
#include "tests/test_util.h"

using namespace softcam;

namespace {

View MakeView(const std::string& text, int w, int h) {
    return ResolveView(ViewSpec::Parse(text), w, h, Projection::Spherical);
}


// A chain whose level l holds the constant l in red: a trilinear sample reads back its LOD.
MipChain LodProbeChain(int w, int h) {
    std::vector<ImageRGBA> levels;
    for (int l = 0;; ++l) {
        ImageRGBA level(MipChain::LevelSize(w, l), MipChain::LevelSize(h, l));
        for (int y = 0; y < level.Height(); ++y)
            for (int x = 0; x < level.Width(); ++x) {
                float* p = level.Pixel(x, y);
                p[0] = float(l), p[1] = 0, p[2] = 0, p[3] = 1;
            }
        levels.push_back(std::move(level));
        if (levels.back().Width() == 1 && levels.back().Height() == 1) break;
    }
    return MipChain::FromLevels(std::move(levels));
}

}  // namespace

#ifndef SOFTCAM_TEST_HAVE_GL

TEST_CASE("GL path: a build without EGL says it cannot run") {
    CHECK_FALSE(gl::GlBuilt());
    CHECK_THROWS_AS(gl::GlRenderer(), gl::GlUnavailable);
}

#else

TEST_CASE("GL path: llvmpipe draws the CPU's coverage exactly and passes validation for every lens") {
    REQUIRE(gl::GlBuilt());
    gl::GlRenderer renderer;  // throws (fails the test) when EGL or Mesa is missing at run time
    const gl::GlDeviceInfo& info = renderer.Info();
    MESSAGE("GL_RENDERER " << info.renderer << " | GL_VERSION " << info.version << " | GL_SUBPIXEL_BITS "
                           << info.subpixelBits << " | LP_NUM_THREADS '" << info.lpNumThreads << "' GALLIVM_PERF '"
                           << info.gallivmPerf << "'");
    CHECK(info.subpixelBits == 8);
    for (const char* name : {"courtyard.exr", "forest.exr", "night.exr", "sunrise.exr"}) {
        LoadedImage loaded = ReadImage(test::SharedData(std::string("hdri/") + name));
        const InputMapping mapping = InputMapping::Spherical(loaded.pixels.Width(), loaded.pixels.Height());
        const MipChain levels = MipChain(std::move(loaded.pixels)).RoundedToHalf();
        renderer.UploadTexture(levels, mapping.WrapU());
        for (const char* text : gl::SweepViews()) {
            const std::string where = std::string(name) + " " + text;
            INFO(where);
            const View view = MakeView(text, 320, 180);
            const gl::ViewValidation v = gl::ValidateView(renderer, levels, mapping, view, {});
            MESSAGE(where << ": " << v.triangles << " triangles; rgba8 max "
                         << MaxLsb(v.rgba8.comparison.colorLsbHistogram) << " LSB, "
                         << v.rgba8.verdict.channels - v.rgba8.verdict.withinMost << " of " << v.rgba8.verdict.channels
                         << " channels > 1 LSB, " << v.rgba8.verdict.excused << " by the interval check; float worst e "
                         << v.linear.verdict.worstRelative << ", " << v.linear.verdict.excused << " by the interval check");
            CHECK(v.rgba8.comparison.coverageMismatchCount == 0);
            CHECK(v.rgba8.comparison.coveredBoth > 0);
            CHECK(v.rgba8.verdict.pass);
            CHECK(v.linear.verdict.pass);
            for (const std::string& b : v.rgba8.verdict.broken) MESSAGE("rgba8: " << b);
            for (const std::string& b : v.linear.verdict.broken) MESSAGE("float: " << b);
        }
    }
}

TEST_CASE("GL path: the shader's LOD is the CPU's within 8/256, the device's own is llvmpipe's approximation") {
    gl::GlRenderer renderer;
    const int w = 1024, h = 512;
    const MipChain chain = LodProbeChain(w, h);
    const InputMapping mapping = InputMapping::Spherical(w, h);
    renderer.UploadTexture(chain, mapping.WrapU());
    for (const char* text : {"lens=cylindrical,fov=250,yaw=45,pitch=5", "lens=perspective,fov=150,yaw=-60,pitch=-35"}) {
        const std::string where = text;
        INFO(where);
        const View view = MakeView(text, 320, 180);
        raster::RasterDebug debug;
        debug.wanted = true;
        raster::RasterRenderOptions options;
        options.debug = &debug;
        const ImageRGBA cpu = raster::RenderRaster(chain, mapping, view, options);
        const raster::SnappedMesh mesh = raster::BuildSnappedMesh(mapping, view);
        gl::GlDrawOptions draw;
        const ImageRGBA shader = renderer.Draw(mesh, view.width, view.height, draw);
        draw.lod = gl::GlLod::Device;
        const ImageRGBA device = renderer.Draw(mesh, view.width, view.height, draw);
        // A pixel is held to the LOD nearest its own among the CPU's LODs of its 2x2 quad: where
        // an edge crosses a quad, llvmpipe's own snapping of the vertex positions may hand the
        // pixel to the neighbouring triangle, whose quad LOD differs by the mesh's derivative
        // discontinuity (16/256 at one pixel of the 150-degree view at the 0.125 px perspective
        // bound), which says nothing about the shader's LOD formula.
        const double maxLevel = double(chain.LevelCount() - 1);
        const auto difference = [&](const ImageRGBA& gpu, int x, int y) {
            const double value = gpu.Pixel(x, y)[0];
            double nearest = std::numeric_limits<double>::infinity();
            for (int k = 0; k < 4; ++k) {
                const int px = (x & ~1) + (k & 1), py = (y & ~1) + (k >> 1);
                if (px >= view.width || py >= view.height || cpu.Pixel(px, py)[3] == 0) continue;
                const double lambda = std::clamp(double(debug.lod.Pixel(px, py)[0]), 0.0, maxLevel);
                nearest = std::min(nearest, std::fabs(value - lambda));
            }
            return nearest;
        };
        double worstShader = 0, worstDevice = 0;
        for (int y = 0; y < view.height; ++y) {
            for (int x = 0; x < view.width; ++x) {
                if (cpu.Pixel(x, y)[3] == 0) continue;
                worstShader = std::max(worstShader, difference(shader, x, y));
                worstDevice = std::max(worstDevice, difference(device, x, y));
            }
        }
        MESSAGE(where << ": largest LOD difference, shader " << worstShader << ", device " << worstDevice);
        CHECK(worstShader <= 8.0 / 256 + 1e-6);
        if (renderer.Info().renderer.find("llvmpipe") != std::string::npos) CHECK(worstDevice > 4.0 / 256);
    }
}

TEST_CASE("GL path: a dropped triangle or a changed texel fails validation") {
    gl::GlRenderer renderer;
    LoadedImage loaded = ReadImage(test::SharedData("hdri/courtyard.exr"));
    const InputMapping mapping = InputMapping::Spherical(loaded.pixels.Width(), loaded.pixels.Height());
    const MipChain levels = MipChain(std::move(loaded.pixels)).RoundedToHalf();
    const View view = MakeView("lens=perspective,fov=30,yaw=10,pitch=0", 160, 90);

    SUBCASE("coverage: one triangle fewer") {
        renderer.UploadTexture(levels, mapping.WrapU());
        raster::SnappedMesh mesh = raster::BuildSnappedMesh(mapping, view);
        REQUIRE(mesh.triangles.size() > 2);
        const ImageRGBA cpu = raster::RenderRaster(levels, mapping, view);
        mesh.triangles.erase(mesh.triangles.begin() + std::ptrdiff_t(mesh.triangles.size() / 2));
        const ImageRGBA gpu = renderer.Draw(mesh, view.width, view.height, {});
        const ImageComparison c = CompareImages(cpu, gpu);
        CHECK(c.coverageMismatchCount > 0);
        CHECK_FALSE(CheckTolerance(cpu, gpu, c, {}).pass);
    }
    SUBCASE("colour: one bright texel where the view looks") {
        std::vector<ImageRGBA> changed;
        for (int l = 0; l < levels.LevelCount(); ++l) changed.push_back(levels.Level(l).Clone());
        // The texel at the view's centre (yaw 10 deg: u = W (0.5 + 10/360), the horizon).
        const int u = int(changed[0].Width() * (0.5 + 10.0 / 360.0)), v = changed[0].Height() / 2;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx)
                for (int c = 0; c < 3; ++c) changed[0].Pixel(u + dx, v + dy)[c] = 0.0f;
        renderer.UploadTexture(MipChain::FromLevels(std::move(changed)), mapping.WrapU());
        const gl::ViewValidation result = gl::ValidateView(renderer, levels, mapping, view, {});
        CHECK(result.rgba8.comparison.coverageMismatchCount == 0);
        CHECK_FALSE(result.rgba8.verdict.pass);
        CHECK(result.rgba8.verdict.beyondAll > 0);
    }
}

TEST_CASE("GL path: textures beyond 16384 texels a side are refused with the sizes") {
    gl::GlRenderer renderer;
    const MipChain wide(ImageRGBA(gl::kMaxGlTextureSide + 1, 1));
    try {
        renderer.UploadTexture(wide, true);
        FAIL("no error");
    } catch (const UsageError& e) {
        CHECK(std::string(e.what()).find("16385x1") != std::string::npos);
    }
}

#endif
