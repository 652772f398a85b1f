#include <doctest/doctest.h>

#include <ImfEnvmap.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/error.h"
#include "core/input_mapping.h"
#include "core/math.h"

using namespace softcam;

namespace {
std::vector<std::pair<std::string, InputMapping>> Mappings() {
    InputMapping posed = InputMapping::Spherical(1000, 500);
    posed.pose = YawPitchRoll(0.3, -0.2, 0.1);
    return {
        {"full sphere", InputMapping::Spherical(2048, 1024)},
        {"partial sphere", InputMapping::Spherical(900, 300, -1.2, 1.5, 0.6, -0.3)},
        {"full cylinder", InputMapping::FullCylinder(4096, 1024)},
        {"partial cylinder", InputMapping::Cylindrical(1200, 400, -1.0, 1.0, 0.5, -0.4)},
        {"planar", InputMapping::Planar(1600, 1200, 70 * kDegrees, NAN, NAN)},
        {"planar off-centre", InputMapping::Planar(1600, 1200, 50 * kDegrees, 700.0, 650.0)},
        {"OpenEXR lat-long", InputMapping::OpenExrLatLong(1000, 500)},
        {"posed sphere", posed},
    };
}
}  // namespace

TEST_CASE("Input mappings round-trip texel to direction to texel for every projection") {
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (const auto& entry : Mappings()) {
        const std::string& name = entry.first;
        const InputMapping& m = entry.second;
        CAPTURE(name);
        m.Validate();
        double worstTexel = 0, worstAngle = 0;
        for (int i = 0; i < 5000; ++i) {
            const double u = uniform(rng) * m.width, v = (0.001 + 0.998 * uniform(rng)) * m.height;
            const Vec3 d = m.TexelToDirection(u, v);
            CHECK(std::fabs(glm::length(d) - 1.0) < 1e-15);
            const TexelHit hit = m.DirectionToTexel(d);
            REQUIRE(hit.valid);
            CHECK(hit.inside);
            double du = std::fabs(hit.u - u);
            if (m.WrapU()) du = std::min(du, m.width - du);
            // OpenEXR lat-long maps hold the seam twice (D12): the outer half columns beyond +-pi
            // come back from the other side; only the direction round trip is meaningful there.
            if (name == "OpenEXR lat-long" && (u < 0.5 || u > m.width - 0.5)) du = 0;
            worstTexel = std::max({worstTexel, du, std::fabs(hit.v - v)});
            worstAngle = std::max(worstAngle, AngleBetween(d, m.TexelToDirection(hit.u, hit.v)));
        }
        CAPTURE(worstTexel);
        CAPTURE(worstAngle);
        CHECK(worstTexel < 1e-8);
        CHECK(worstAngle < 1e-12);
    }
}

TEST_CASE("A full sphere wraps at the +-180 degree seam and reaches both poles") {
    const InputMapping m = InputMapping::Spherical(2048, 1024);
    CHECK(m.WrapU());
    CHECK(AngleBetween(m.TexelToDirection(0, 300), m.TexelToDirection(2048, 300)) < 1e-15);
    TexelHit hit = m.DirectionToTexel(DirectionFromLonLat(dmath::kPi - 1e-12, 0.1));
    CHECK(hit.inside);
    CHECK(hit.u == doctest::Approx(2048).epsilon(1e-12));
    CHECK(hit.u < 2048);
    hit = m.DirectionToTexel(DirectionFromLonLat(-dmath::kPi + 1e-12, 0.1));
    CHECK(hit.u == doctest::Approx(0).epsilon(1e-9));
    CHECK(hit.u >= 0);
    hit = m.DirectionToTexel(Vec3(0, 0, -1));  // straight behind: the seam itself
    CHECK(hit.inside);
    CHECK((hit.u == 0 || hit.u == doctest::Approx(2048)));
    hit = m.DirectionToTexel(Vec3(0, 1, 0));
    CHECK(hit.inside);
    CHECK(hit.v == 0);
    hit = m.DirectionToTexel(Vec3(0, -1, 0));
    CHECK(hit.inside);
    CHECK(hit.v == 1024);
    // +x is longitude 90 degrees: three quarters across (+yaw looks towards larger u).
    hit = m.DirectionToTexel(Vec3(1, 0, 0));
    CHECK(hit.u == doctest::Approx(1536).epsilon(1e-12));
    CHECK(hit.v == doctest::Approx(512).epsilon(1e-12));
}

TEST_CASE("Directions outside a partial extent are outside, with the continuation kept") {
    const InputMapping sphere = InputMapping::Spherical(900, 300, -1.2, 1.5, 0.6, -0.3);
    CHECK_FALSE(sphere.WrapU());
    TexelHit hit = sphere.DirectionToTexel(DirectionFromLonLat(2.0, 0.0));
    CHECK(hit.valid);
    CHECK_FALSE(hit.inside);
    CHECK(hit.u > 900);
    hit = sphere.DirectionToTexel(DirectionFromLonLat(0.0, 0.7));
    CHECK_FALSE(hit.inside);
    CHECK(hit.v < 0);
    const InputMapping planar = InputMapping::Planar(800, 600, 60 * kDegrees, NAN, NAN);
    CHECK_FALSE(planar.DirectionToTexel(Vec3(0, 0, -1)).valid);
    CHECK_FALSE(planar.DirectionToTexel(Vec3(1, 0, 0)).valid);
    CHECK_FALSE(planar.DirectionToTexel(Normalize(Vec3(0.7, 0, 1))).inside);
    const InputMapping cylinder = InputMapping::FullCylinder(1000, 200);
    CHECK_FALSE(cylinder.DirectionToTexel(Vec3(0, 1, 0)).valid);  // a cylinder has no poles
    CHECK_FALSE(cylinder.DirectionToTexel(DirectionFromLonLat(0.0, 1.0)).inside);
}

TEST_CASE("A planar input seen from its centre is its own homography") {
    const InputMapping m = InputMapping::Planar(1600, 1200, 70 * kDegrees, NAN, NAN);
    CHECK(m.focal == doctest::Approx(800 / std::tan(35 * kDegrees)).epsilon(1e-14));
    const TexelHit centre = m.DirectionToTexel(Vec3(0, 0, 1));
    CHECK(centre.u == 800);
    CHECK(centre.v == 600);
    CHECK(m.HorizontalExtent() == doctest::Approx(70 * kDegrees).epsilon(1e-14));
    const TexelHit edge = m.DirectionToTexel(Normalize(Vec3(std::tan(35 * kDegrees), 0, 1)));
    CHECK(edge.u == doctest::Approx(1600).epsilon(1e-12));
}

TEST_CASE("OpenEXR lat-long maps follow ImfEnvmap's convention (D12)") {
    const int w = 1000, h = 500;
    const InputMapping m = InputMapping::OpenExrLatLong(w, h);
    m.Validate();
    const Imath::Box2i window(Imath::V2i(0, 0), Imath::V2i(w - 1, h - 1));
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> uniform(-1.0, 1.0);
    for (int i = 0; i < 2000; ++i) {
        const Vec3 d = Normalize(Vec3(uniform(rng), 0.9 * uniform(rng), uniform(rng)));
        const Imath::V2f expected =
            Imf::LatLongMap::pixelPosition(window, Imath::V3f(float(d.x), float(d.y), float(d.z)));
        const TexelHit hit = m.DirectionToTexel(d);
        REQUIRE(hit.inside);
        // OpenEXR's pixel positions are texel indices; ours put texel centres at +0.5.
        CHECK(hit.u - 0.5 == doctest::Approx(expected.x).epsilon(1e-4));
        CHECK(hit.v - 0.5 == doctest::Approx(expected.y).epsilon(1e-4));
    }
    // The first column's centre looks at longitude +pi, the last one's at -pi: the same ray.
    CHECK(AngleBetween(m.TexelToDirection(0.5, 250), m.TexelToDirection(w - 0.5, 250)) < 1e-12);
    CHECK(AngleBetween(m.TexelToDirection(0.5, 250), Vec3(0, 0, -1)) < 1e-12);
}

TEST_CASE("Inconsistent input mappings are refused") {
    CHECK_THROWS_AS(InputMapping::Spherical(0, 10).Validate(), UsageError);
    CHECK_THROWS_AS(InputMapping::Spherical(100, 50, 0, 0).Validate(), UsageError);
    CHECK_THROWS_AS(InputMapping::Spherical(100, 50, -4, 4).Validate(), UsageError);
    CHECK_THROWS_AS(InputMapping::Planar(100, 50, 0, NAN, NAN).Validate(), UsageError);
    CHECK_NOTHROW(InputMapping::FullCylinder(100, 50).Validate());
}

TEST_CASE("ParseProjection accepts the documented names") {
    CHECK(ParseProjection("equirectangular") == Projection::Spherical);
    CHECK(ParseProjection("cylindrical") == Projection::Cylindrical);
    CHECK(ParseProjection("planar") == Projection::Planar);
    CHECK_FALSE(ParseProjection("cube").has_value());
}
