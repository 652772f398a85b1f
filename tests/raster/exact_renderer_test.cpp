#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "core/image_io.h"
#include "core/math.h"
#include "core/mip.h"
#include "raster/exact_renderer.h"
#include "tests/test_util.h"

using namespace softcam;
using namespace softcam::raster;

namespace {

using test::Panorama;

bool Identical(const ImageRGBA& a, const ImageRGBA& b) {
    return a.Width() == b.Width() && a.Height() == b.Height() &&
           std::memcmp(a.Data(), b.Data(), a.PixelCount() * 4 * sizeof(float)) == 0;
}

View MakeView(const std::string& text, int w, int h, Projection p = Projection::Spherical) {
    return ResolveView(ViewSpec::Parse(text), w, h, p);
}

}  // namespace

TEST_CASE("RenderExact gives identical pixels for 1, 2, 3 and 7 threads") {
    const MipChain chain(Panorama(512, 256));
    const InputMapping mapping = InputMapping::Spherical(512, 256);
    for (const char* text : {"lens=auto,fov=100,yaw=170,pitch=20", "lens=fisheye,fov=300,fisheye=stereographic",
                             "lens=perspective,fov=40,yaw=-90,pitch=-60,roll=10"}) {
        CAPTURE(text);
        for (FootprintPolicy policy : {FootprintPolicy::Gpu, FootprintPolicy::Ideal}) {
            const View view = MakeView(text, 203, 97);  // odd sizes: partial quads at the edges
            ExactOptions options;
            options.footprint = policy;
            options.threads = 1;
            const ImageRGBA reference = RenderExact(chain, mapping, view, options);
            for (int threads : {2, 3, 7}) {
                options.threads = threads;
                CHECK(Identical(RenderExact(chain, mapping, view, options), reference));
            }
        }
    }
}

TEST_CASE("A 360-degree spherical view of a full sphere at the input's size reproduces the input") {
    const int w = 256, h = 128;
    const MipChain chain(Panorama(w, h));
    const View view = MakeView("lens=spherical,fov=360", w, h);
    const ImageRGBA out = RenderExact(chain, InputMapping::Spherical(w, h), view);
    double worst = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 4; ++c)
                worst = std::max(worst, double(std::fabs(out.Pixel(x, y)[c] - chain.Level(0).Pixel(x, y)[c])));
    CHECK(worst < 1e-5);
}

TEST_CASE("Halving the output size of that view samples mip level 1 exactly (lambda8 = 256)") {
    const int w = 256, h = 128;
    const MipChain chain(Panorama(w, h));
    const View view = MakeView("lens=spherical,fov=360", w / 2, h / 2);
    const ImageRGBA out = RenderExact(chain, InputMapping::Spherical(w, h), view);
    double worst = 0;
    for (int y = 0; y < h / 2; ++y)
        for (int x = 0; x < w / 2; ++x)
            for (int c = 0; c < 3; ++c)
                worst = std::max(worst, double(std::fabs(out.Pixel(x, y)[c] - chain.Level(1).Pixel(x, y)[c])));
    CHECK(worst < 1e-5);
}

TEST_CASE("QuantizedLod gives 0, 256 and 512 for 1:1, 2:1 and 4:1 and is monotonic") {
    CHECK(QuantizedLod(1, 0, 0, 1) == 0);
    CHECK(QuantizedLod(2, 0, 0, 2) == 256);
    CHECK(QuantizedLod(0, 4, 4, 0) == 512);
    CHECK(QuantizedLod(0.5, 0, 0, 0.5) == -256);
    CHECK(QuantizedLod(2, 0, 0, 0.1) == 256);  // max of the two axes
    int previous = QuantizedLod(0.01, 0, 0, 0.01);
    for (int i = 1; i <= 2000; ++i) {
        const double s = 0.01 * std::pow(1.005, i);
        const int lod = QuantizedLod(s, 0, 0, s);
        CHECK(lod >= previous);
        previous = lod;
    }
    CHECK(QuantizedLod(0, 0, 0, 0) < -1000000);
}

TEST_CASE("SampleBilinear returns texels at their centres, wraps u across the seam and clamps v") {
    ImageRGBA image(4, 2);
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 4; ++x)
            for (int c = 0; c < 4; ++c) image.Pixel(x, y)[c] = float(10 * y + x);
    const MipChain chain(std::move(image));
    CHECK(SampleBilinear(chain, 0, 2.5, 1.5, true)[0] == 12.0);
    CHECK(SampleBilinear(chain, 0, 0.25, 0.5, true)[0] == doctest::Approx(0.75 * 0 + 0.25 * 3));  // wraps to column 3
    CHECK(SampleBilinear(chain, 0, 0.25, 0.5, false)[0] == doctest::Approx(0.0));                 // clamps
    CHECK(SampleBilinear(chain, 0, 1.0, -5.0, false)[0] == doctest::Approx(0.5));
    CHECK(SampleBilinear(chain, 0, 1.0, 7.0, false)[0] == doctest::Approx(10.5));
    // The 1x1 level returns its texel anywhere.
    const int last = chain.LevelCount() - 1;
    const double top = chain.Level(last).Pixel(0, 0)[0];
    CHECK(SampleBilinear(chain, last, -100.0, 100.0, true)[0] == doctest::Approx(top));
    CHECK(SampleTrilinear(chain, 99.0, 1.0, 1.0, true)[0] == doctest::Approx(top));
}

TEST_CASE("RenderExact shows background with alpha 0 outside a partial extent and behind a planar image") {
    const MipChain chain(Panorama(300, 100));
    const InputMapping partial = InputMapping::Spherical(300, 100, -1.5, 1.5, 0.5, -0.5);
    ExactOptions options;
    options.background = {0.25f, 0.5f, 0.75f};
    const ImageRGBA out = RenderExact(chain, partial, MakeView("lens=spherical,fov=360", 360, 180), options);
    const float* outside = out.Pixel(5, 90);     // longitude -175 degrees
    const float* inside = out.Pixel(180, 90);    // straight ahead
    CHECK(outside[3] == 0.0f);
    CHECK(outside[1] == 0.5f);
    CHECK(inside[3] == doctest::Approx(1.0f));
    const InputMapping planar = InputMapping::Planar(300, 100, 60 * kDegrees, NAN, NAN);
    const ImageRGBA back = RenderExact(chain, planar, MakeView("lens=perspective,fov=60,yaw=180", 32, 32, Projection::Planar));
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 32; ++x) CHECK(back.Pixel(x, y)[3] == 0.0f);
}

TEST_CASE("The gpu and ideal footprint policies agree closely on a smooth panorama") {
    const MipChain chain(Panorama(1024, 512));
    const InputMapping mapping = InputMapping::Spherical(1024, 512);
    const View view = MakeView("lens=auto,fov=150,yaw=20,pitch=10", 320, 200);
    ExactOptions gpu, ideal;
    ideal.footprint = FootprintPolicy::Ideal;
    const ImageRGBA a = RenderExact(chain, mapping, view, gpu), b = RenderExact(chain, mapping, view, ideal);
    double sum = 0;
    int n = 0;
    for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 320; ++x)
            for (int c = 0; c < 2; ++c) {  // the smooth channels
                const double d = a.Pixel(x, y)[c] - b.Pixel(x, y)[c];
                sum += d * d;
                ++n;
            }
    const double psnr = 10 * std::log10(1.0 / (sum / n));
    CAPTURE(psnr);
    CHECK(psnr > 45);
}

TEST_CASE("Perspective output on a planar input equals the homography to 1e-6 px") {
    // ALGORITHMS 3.2: (u, v, w) = H^-1 (i + .5, j + .5, 1), H = K_out R^T R_pose K_in^-1.
    InputMapping planar = InputMapping::Planar(1600, 1000, 70 * kDegrees, 760.0, 520.0);
    planar.pose = YawPitchRoll(0.05, -0.02, 0.01);
    const View view = MakeView("lens=perspective,fov=50,yaw=12,pitch=-7,roll=3", 640, 480, Projection::Planar);
    const Mat3 kIn = MatFromRows({planar.focal, 0, planar.cx}, {0, -planar.focal, planar.cy}, {0, 0, 1});
    const double fOut = view.focal;
    const Mat3 kOut = MatFromRows({fOut, 0, 320}, {0, -fOut, 240}, {0, 0, 1});
    const Mat3 h = kOut * glm::transpose(view.cameraToWorld) * planar.pose * glm::inverse(kIn);
    const Mat3 hInv = glm::inverse(h);
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    double worst = 0;
    for (int k = 0; k < 2000; ++k) {
        const double x = 640 * uniform(rng), y = 480 * uniform(rng);
        const Vec3 uvw = hInv * Vec3(x, y, 1.0);
        REQUIRE(uvw.z > 0);
        Vec3 world;
        REQUIRE(view.PixelToDirection(x, y, &world));
        const TexelHit hit = planar.DirectionToTexel(world);
        REQUIRE(hit.valid);
        worst = std::max(worst, std::hypot(hit.u - uvw.x / uvw.z, hit.v - uvw.y / uvw.z));
    }
    CAPTURE(worst);
    CHECK(worst < 1e-6);
}

TEST_CASE("Yaw +90 on OpenEXR's OrientationLatLong looks at the +X face (D12)") {
    const std::string path = test::SharedData("openexr/OrientationLatLong.exr");
    const ImageInfo info = ProbeImage(path);
    REQUIRE(info.envmap == "latlong");
    const InputMapping mapping = InputMapping::OpenExrLatLong(info.width, info.height);
    const View view = MakeView("lens=perspective,fov=30,yaw=90", 64, 64);
    Vec3 centre;
    REQUIRE(view.PixelToDirection(32, 32, &centre));
    const TexelHit hit = mapping.DirectionToTexel(centre);
    // The file prints its "+X" label a quarter of the way across, on the equator.
    CHECK(hit.u == doctest::Approx((info.width - 1) / 4.0 + 0.5).epsilon(1e-9));
    CHECK(hit.v == doctest::Approx(info.height / 2.0).epsilon(1e-9));
    // And the rendered centre shows that texel's colour.
    LoadedImage loaded = ReadImage(path);
    const MipChain chain(std::move(loaded.pixels));
    const View small = MakeView("lens=perspective,fov=1,yaw=90", 8, 8);
    const ImageRGBA out = RenderExact(chain, mapping, small);
    Vec3 pixelDirection;
    REQUIRE(small.PixelToDirection(4.5, 4.5, &pixelDirection));
    const TexelHit pixelHit = mapping.DirectionToTexel(pixelDirection);
    const auto expected = SampleBilinear(chain, 0, pixelHit.u, pixelHit.v, false);  // magnified: level 0
    for (int c = 0; c < 3; ++c) CHECK(out.Pixel(4, 4)[c] == doctest::Approx(expected[c]).epsilon(1e-5));
}
