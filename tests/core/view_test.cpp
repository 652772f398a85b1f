#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "core/error.h"
#include "core/math.h"
#include "core/view.h"

using namespace softcam;

TEST_CASE("ViewSpec text round-trips exactly through ToString and Parse") {
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> uniform(-180.0, 180.0);
    for (int i = 0; i < 200; ++i) {
        ViewSpec spec;
        spec.lens = static_cast<LensChoice>(i % 5);
        if (i % 3 == 0) spec.curved = LensType::Fisheye;
        spec.fisheye = static_cast<FisheyeMapping>(i % 4);
        spec.fov = std::fabs(uniform(rng)) + 1e-3;
        spec.yaw = uniform(rng);
        spec.pitch = uniform(rng) / 2;
        spec.roll = uniform(rng);
        const ViewSpec back = ViewSpec::Parse(spec.ToString());
        CHECK(back.ToString() == spec.ToString());
        CHECK(back.fov == spec.fov);
        CHECK(back.yaw == spec.yaw);
        CHECK(back.pitch == spec.pitch);
        CHECK(back.roll == spec.roll);
        CHECK(back.lens == spec.lens);
        CHECK(back.curved == spec.curved);
        CHECK(back.fisheye == spec.fisheye);
    }
}

TEST_CASE("ViewSpec::Parse refuses unknown keys, bad numbers and bad lens names") {
    CHECK_THROWS_AS(ViewSpec::Parse("zoom=3"), UsageError);
    CHECK_THROWS_AS(ViewSpec::Parse("fov=abc"), UsageError);
    CHECK_THROWS_AS(ViewSpec::Parse("fov=nan"), UsageError);
    CHECK_THROWS_AS(ViewSpec::Parse("fov=90x"), UsageError);
    CHECK_THROWS_AS(ViewSpec::Parse("lens=toric"), UsageError);
    CHECK_THROWS_AS(ViewSpec::Parse("curved=perspective"), UsageError);
    CHECK_THROWS_AS(ViewSpec::Parse("yaw"), UsageError);
    const ViewSpec partial = ViewSpec::Parse("yaw=30,fov=120");
    CHECK(partial.yaw == 30);
    CHECK(partial.fov == 120);
    CHECK(partial.lens == LensChoice::Auto);
}

TEST_CASE("ResolveView gives --fov the meaning D8 sets for each lens") {
    const int w = 1000, h = 500;
    auto resolve = [&](const std::string& text, Projection p = Projection::Spherical) {
        return ResolveView(ViewSpec::Parse(text), w, h, p);
    };
    View v = resolve("lens=perspective,fov=90");
    CHECK(v.focal == doctest::Approx(500).epsilon(1e-14));
    CHECK(v.HorizontalFov() / kDegrees == doctest::Approx(90).epsilon(1e-12));
    CHECK(v.lens.EffectiveAlpha() == 0);
    CHECK_THROWS_AS(resolve("lens=perspective,fov=179"), UsageError);
    CHECK_NOTHROW(resolve("lens=perspective,fov=178.9"));
    v = resolve("lens=spherical,fov=360");
    CHECK(v.focal == doctest::Approx(w / dmath::kTwoPi).epsilon(1e-14));
    CHECK(v.HorizontalFov() / kDegrees == doctest::Approx(360).epsilon(1e-12));
    CHECK_THROWS_AS(resolve("lens=spherical,fov=361"), UsageError);
    v = resolve("lens=cylindrical,fov=200");
    CHECK(v.HorizontalFov() / kDegrees == doctest::Approx(200).epsilon(1e-12));
    for (const char* mapping : {"equidistant", "stereographic", "equisolid"}) {
        CAPTURE(mapping);
        v = resolve(std::string("lens=fisheye,fov=250,fisheye=") + mapping);
        CHECK(v.HorizontalFov() / kDegrees == doctest::Approx(250).epsilon(1e-10));
    }
    v = resolve("lens=fisheye,fisheye=orthographic,fov=180");
    CHECK(v.HorizontalFov() / kDegrees == doctest::Approx(180).epsilon(1e-9));
    CHECK_THROWS_AS(resolve("lens=fisheye,fisheye=orthographic,fov=181"), UsageError);
    CHECK_THROWS_AS(resolve("lens=fisheye,fisheye=stereographic,fov=360"), UsageError);
    // Auto: fov is the nominal Phi = W / f; at 90 degrees the blend is half way.
    v = resolve("lens=auto,fov=90");
    CHECK(v.NominalFov() / kDegrees == doctest::Approx(90).epsilon(1e-14));
    CHECK(v.lens.curved == LensType::Spherical);
    CHECK(v.lens.alpha == doctest::Approx(0.5).epsilon(1e-14));
    CHECK(resolve("lens=auto,fov=90", Projection::Cylindrical).lens.curved == LensType::Cylindrical);
    CHECK(resolve("lens=auto,fov=150", Projection::Planar).lens.EffectiveAlpha() == 0);
    CHECK(resolve("lens=auto,fov=150,curved=fisheye", Projection::Planar).lens.curved == LensType::Fisheye);
    CHECK(resolve("lens=auto,fov=40").lens.alpha == 0);
    CHECK(resolve("lens=auto,fov=130").lens.alpha == 1);
    CHECK_THROWS_AS(ResolveView(ViewSpec{}, 0, 10, Projection::Spherical), UsageError);
}

TEST_CASE("Camera convention: +yaw looks right, +pitch looks up, camera axis is d(yaw, pitch)") {
    const View right = ResolveView(ViewSpec::Parse("lens=perspective,fov=60,yaw=90"), 64, 32, Projection::Spherical);
    Vec3 d;
    REQUIRE(right.PixelToDirection(32, 16, &d));
    CHECK(AngleBetween(d, Vec3(1, 0, 0)) < 1e-15);
    const View up = ResolveView(ViewSpec::Parse("lens=perspective,fov=60,yaw=30,pitch=20"), 64, 32, Projection::Spherical);
    REQUIRE(up.PixelToDirection(32, 16, &d));
    CHECK(AngleBetween(d, DirectionFromLonLat(30 * kDegrees, 20 * kDegrees)) < 1e-15);
    // Pixel rows grow downwards: the top row looks above the axis.
    REQUIRE(up.PixelToDirection(32, 0.5, &d));
    CHECK(d.y > std::sin(20 * kDegrees));
    // The camera's up vector is (0, cos pitch, -sin pitch) rotated by the yaw.
    const View rolled = ResolveView(ViewSpec::Parse("lens=perspective,fov=60,roll=90"), 64, 32, Projection::Spherical);
    REQUIRE(rolled.PixelToDirection(48, 16, &d));  // right of centre
    CHECK(d.y > 0.2);
    CHECK(std::fabs(d.x) < 1e-12);
}

TEST_CASE("View pixel to direction and back is exact for every lens") {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (const char* text : {"lens=perspective,fov=100,yaw=10,pitch=-30,roll=5", "lens=auto,fov=100,pitch=50",
                             "lens=auto,fov=250,curved=fisheye", "lens=spherical,fov=300,pitch=10",
                             "lens=cylindrical,fov=200,yaw=-170", "lens=fisheye,fov=300,fisheye=stereographic"}) {
        CAPTURE(text);
        const View view = ResolveView(ViewSpec::Parse(text), 640, 480, Projection::Spherical);
        int tested = 0;
        for (int i = 0; i < 1000; ++i) {
            const double x = 640 * uniform(rng), y = 480 * uniform(rng);
            Vec3 d;
            if (!view.PixelToDirection(x, y, &d)) continue;
            Vec2 p;
            REQUIRE(view.DirectionToPixel(d, &p));
            CHECK(std::hypot(p.x - x, p.y - y) < 1e-8);
            ++tested;
        }
        CHECK(tested > 300);
    }
}

TEST_CASE("View limits keep the view inside the input's extent") {
    const InputMapping sphere = InputMapping::Spherical(2048, 1024);
    // Zoomed out on a full sphere: the overview is the whole equirectangular map, pitch 0.
    ViewSpec spec = ViewSpec::Parse("lens=spherical,fov=360,pitch=30,yaw=190");
    ViewSpec limited = ApplyViewLimits(spec, 1000, 500, sphere);
    CHECK(limited.pitch == doctest::Approx(0).epsilon(1e-12));
    CHECK(limited.yaw == doctest::Approx(-170).epsilon(1e-12));
    // Zoomed in: pitch is clamped so that the top edge stays below the pole.
    spec = ViewSpec::Parse("lens=perspective,fov=60,pitch=89");
    limited = ApplyViewLimits(spec, 600, 600, sphere);
    CHECK(limited.pitch == doctest::Approx(60).epsilon(1e-9));
    // A partial panorama: fov and yaw are clamped to its 90-degree extent.
    const InputMapping partial = InputMapping::Spherical(900, 450, -45 * kDegrees, 45 * kDegrees, 22.5 * kDegrees, -22.5 * kDegrees);
    spec = ViewSpec::Parse("lens=cylindrical,fov=200,yaw=80");
    limited = ApplyViewLimits(spec, 800, 200, partial);
    CHECK(limited.fov == doctest::Approx(90).epsilon(1e-9));
    CHECK(limited.yaw == doctest::Approx(0).epsilon(1e-9));
    spec = ViewSpec::Parse("lens=cylindrical,fov=30,yaw=80");
    limited = ApplyViewLimits(spec, 800, 200, partial);
    CHECK(limited.yaw == doctest::Approx(30).epsilon(1e-9));
}
