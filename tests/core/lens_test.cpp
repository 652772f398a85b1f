#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/lens.h"
#include "core/math.h"

using namespace softcam;

namespace {

struct LensCase {
    Lens lens;
    std::string name;
};

// Every lens at every blend weight the round-trip requirement names.
std::vector<LensCase> AllLenses() {
    std::vector<LensCase> cases;
    for (double alpha : {0.0, 0.25, 0.5, 0.75, 1.0}) {
        for (LensType t : {LensType::Cylindrical, LensType::Spherical}) {
            cases.push_back({Lens{t, FisheyeMapping::Equidistant, alpha},
                             ToString(t) + " alpha " + std::to_string(alpha)});
        }
        for (FisheyeMapping m : {FisheyeMapping::Equidistant, FisheyeMapping::Stereographic,
                                 FisheyeMapping::Equisolid, FisheyeMapping::Orthographic}) {
            cases.push_back({Lens{LensType::Fisheye, m, alpha},
                             "fisheye " + ToString(m) + " alpha " + std::to_string(alpha)});
        }
    }
    cases.push_back({Lens::Perspective(), "perspective"});
    return cases;
}

// A random direction at off-axis angle theta (radians) around the optical axis.
Vec3 DirectionAtOffAxis(double theta, double azimuth) {
    return Vec3(std::sin(theta) * std::cos(azimuth), std::sin(theta) * std::sin(azimuth), std::cos(theta));
}

// Whether the D9 exclusions leave this direction in the tested domain of a lens.
bool InTestedDomain(const Lens& lens, const Vec3& d) {
    const double alpha = lens.EffectiveAlpha();
    const double theta = std::atan2(std::hypot(d.x, d.y), d.z);
    if (alpha < 1.0) return d.z > 1e-3;  // front hemisphere, up to ~89.94 degrees off axis
    const double rho = std::hypot(d.x, d.z);
    switch (lens.curved) {
        case LensType::Cylindrical:
            // The cylinder's poles are excluded (D9): |phi| < 85 degrees; and the seam itself.
            return std::atan2(std::fabs(d.y), rho) < 85 * kDegrees && std::fabs(std::atan2(d.x, d.z)) < 3.14;
        case LensType::Spherical:
            return rho > 1e-6 && std::fabs(std::atan2(d.x, d.z)) < 3.14;
        case LensType::Fisheye:
            switch (lens.fisheye) {
                case FisheyeMapping::Orthographic: return theta < 89 * kDegrees;  // the rim (D9)
                case FisheyeMapping::Stereographic: return theta < 179 * kDegrees;
                default: return theta < 179.9 * kDegrees;
            }
        case LensType::Perspective: return d.z > 1e-3;
    }
    return false;
}

}  // namespace

TEST_CASE("Every lens maps the optical axis to the centre with the identity Jacobian") {
    for (const LensCase& c : AllLenses()) {
        CAPTURE(c.name);
        Vec2 ab;
        REQUIRE(c.lens.Forward(Vec3(0, 0, 1), &ab));
        CHECK(ab.x == 0.0);
        CHECK(ab.y == 0.0);
        const double h = 1e-6;
        Vec2 px, py;
        REQUIRE(c.lens.Forward(Vec3(h, 0, 1), &px));
        REQUIRE(c.lens.Forward(Vec3(0, h, 1), &py));
        CHECK(px.x / h == doctest::Approx(1.0).epsilon(1e-9));
        CHECK(std::fabs(px.y / h) < 1e-9);
        CHECK(py.y / h == doctest::Approx(1.0).epsilon(1e-9));
        CHECK(std::fabs(py.x / h) < 1e-9);
    }
}

TEST_CASE("Lens test vectors of ALGORITHMS 9 at 30 degrees off axis") {
    const Vec3 d(std::sin(30 * kDegrees), 0, std::cos(30 * kDegrees));
    Vec2 ab;
    REQUIRE(Lens::Perspective().Forward(d, &ab));
    CHECK(ab.x == doctest::Approx(0.57735).epsilon(1e-5));
    for (LensType t : {LensType::Cylindrical, LensType::Spherical, LensType::Fisheye}) {
        CAPTURE(ToString(t));
        REQUIRE(Lens::Pure(t).Forward(d, &ab));
        CHECK(ab.x == doctest::Approx(0.52360).epsilon(1e-5));
        REQUIRE((Lens{t, FisheyeMapping::Equidistant, 0.5}).Forward(d, &ab));
        CHECK(ab.x == doctest::Approx(0.55047).epsilon(1e-5));
    }
}

TEST_CASE("The blend weight is a smoothstep from 60 to 120 degrees and 0.5 at 90") {
    CHECK(BlendWeight(30 * kDegrees) == 0.0);
    CHECK(BlendWeight(60 * kDegrees) == 0.0);
    CHECK(BlendWeight(90 * kDegrees) == doctest::Approx(0.5).epsilon(1e-15));
    CHECK(BlendWeight(120 * kDegrees) == 1.0);
    CHECK(BlendWeight(300 * kDegrees) == 1.0);
    double previous = 0;
    for (int i = 0; i <= 600; ++i) {
        const double w = BlendWeight((60 + 0.1 * i) * kDegrees);
        CHECK(w >= previous);
        previous = w;
    }
}

TEST_CASE("Lens inverse of forward returns the direction within 1e-12 rad for thousands of directions") {
    std::mt19937_64 rng(20261213);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (const LensCase& c : AllLenses()) {
        CAPTURE(c.name);
        double worst = 0;
        int tested = 0;
        for (int i = 0; i < 4000; ++i) {
            // A quarter near the axis (down to 1e-9 rad), the rest anywhere on the sphere, so that
            // far-off-axis directions (up to the domain's edge) are well represented.
            Vec3 d;
            if (i % 4 == 0) {
                d = DirectionAtOffAxis(std::pow(10.0, -9 + 8 * uniform(rng)), dmath::kTwoPi * uniform(rng));
            } else {
                const double z = 2 * uniform(rng) - 1, az = dmath::kTwoPi * uniform(rng);
                d = DirectionAtOffAxis(std::acos(z), az);
            }
            if (!InTestedDomain(c.lens, d)) continue;
            Vec2 ab;
            REQUIRE(c.lens.Forward(d, &ab));
            Vec3 back;
            REQUIRE(c.lens.Inverse(ab, &back));
            worst = std::max(worst, AngleBetween(d, back));
            ++tested;
        }
        CAPTURE(worst);
        CHECK(tested > 1000);
        CHECK(worst < 1e-12);
    }
}

TEST_CASE("Lens inverse of forward holds at the edge of the front hemisphere for blended lenses") {
    // 89.9 degrees off axis, where tan() is 573 and the blends are hardest to invert.
    for (const LensCase& c : AllLenses()) {
        if (c.lens.EffectiveAlpha() == 1.0) continue;
        CAPTURE(c.name);
        for (int k = 0; k < 64; ++k) {
            const Vec3 d = DirectionAtOffAxis(89.9 * kDegrees, k * dmath::kTwoPi / 64);
            Vec2 ab;
            REQUIRE(c.lens.Forward(d, &ab));
            Vec3 back;
            REQUIRE(c.lens.Inverse(ab, &back));
            CHECK(AngleBetween(d, back) < 1e-12);
        }
    }
}

TEST_CASE("Lens forward of inverse returns the screen position for random screen points") {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> uniform(-1.0, 1.0);
    for (const LensCase& c : AllLenses()) {
        CAPTURE(c.name);
        int tested = 0;
        for (int i = 0; i < 2000; ++i) {
            const Vec2 ab(3.0 * uniform(rng), 1.5 * uniform(rng));
            Vec3 d;
            if (!c.lens.Inverse(ab, &d)) continue;
            if (!InTestedDomain(c.lens, d)) continue;
            Vec2 back;
            REQUIRE(c.lens.Forward(d, &back));
            CHECK(std::hypot(back.x - ab.x, back.y - ab.y) < 1e-11 * std::max(1.0, std::hypot(ab.x, ab.y)));
            ++tested;
        }
        CHECK(tested > 100);
    }
}

TEST_CASE("The behind-camera trap: a ray 135 degrees off axis is never visible through a blend") {
    // ALGORITHMS 9: BC at alpha 0.5 and lambda 135 degrees gives a = 0.678 with the naive
    // formula, a point on screen at Phi = 90 degrees.
    const Lens lens{LensType::Cylindrical, FisheyeMapping::Equidistant, 0.5};
    const Vec3 behind(std::sin(135 * kDegrees), 0, std::cos(135 * kDegrees));
    const double naive = 0.5 * std::tan(135 * kDegrees) + 0.5 * (135 * kDegrees);
    CHECK(naive == doctest::Approx(0.678).epsilon(1e-3));
    Vec2 ab;
    CHECK_FALSE(lens.Forward(behind, &ab));  // path B must cull it
    Vec3 seen;
    REQUIRE(lens.Inverse(Vec2(naive, 0), &seen));  // path A sees a front ray there instead
    CHECK(seen.z > 0);
    CHECK(AngleBetween(seen, behind) > 90 * kDegrees);
    for (const LensCase& c : AllLenses()) {
        if (c.lens.EffectiveAlpha() < 1.0) CHECK_FALSE(c.lens.Forward(Vec3(0.3, 0.1, -0.5), &ab));
    }
}

TEST_CASE("Blended lenses are fold-free: each screen coordinate is monotone in its angle") {
    for (double alpha : {0.1, 0.25, 0.5, 0.75, 0.9}) {
        for (LensType t : {LensType::Cylindrical, LensType::Spherical, LensType::Fisheye}) {
            const Lens lens{t, FisheyeMapping::Equidistant, alpha};
            CAPTURE(alpha);
            CAPTURE(ToString(t));
            double previousA = -1e300;
            for (int i = -899; i <= 899; ++i) {
                const double lambda = 0.1 * i * kDegrees;
                Vec2 ab;
                REQUIRE(lens.Forward(Vec3(std::sin(lambda), 0.2, std::cos(lambda)), &ab));
                if (t != LensType::Fisheye) {
                    CHECK(ab.x > previousA);
                    previousA = ab.x;
                }
            }
            double previousB = -1e300;
            for (int i = -899; i <= 899; ++i) {
                const double phi = 0.1 * i * kDegrees;
                Vec2 ab;
                REQUIRE(lens.Forward(DirectionFromLonLat(40 * kDegrees, phi), &ab));
                if (t != LensType::Fisheye) {
                    CHECK(ab.y > previousB);
                    previousB = ab.y;
                }
            }
            if (t == LensType::Fisheye) {
                double previousR = -1;
                for (int i = 0; i <= 899; ++i) {
                    Vec2 ab;
                    REQUIRE(lens.Forward(DirectionAtOffAxis(0.1 * i * kDegrees, 1.0), &ab));
                    const double r = std::hypot(ab.x, ab.y);
                    CHECK(r > previousR);
                    previousR = r;
                }
            }
        }
    }
}

TEST_CASE("Pure curved lenses refuse screen points beyond what they show") {
    Vec3 d;
    CHECK_FALSE(Lens::Pure(LensType::Spherical).Inverse(Vec2(3.2, 0), &d));
    CHECK_FALSE(Lens::Pure(LensType::Spherical).Inverse(Vec2(0, 1.6), &d));
    CHECK(Lens::Pure(LensType::Spherical).Inverse(Vec2(3.1, 1.5), &d));
    CHECK_FALSE(Lens::Pure(LensType::Cylindrical).Inverse(Vec2(-3.2, 0), &d));
    CHECK(Lens::Pure(LensType::Cylindrical).Inverse(Vec2(-3.1, 40), &d));
    CHECK_FALSE(Lens::Pure(LensType::Fisheye, FisheyeMapping::Equidistant).Inverse(Vec2(3.0, 1.0), &d));
    CHECK_FALSE(Lens::Pure(LensType::Fisheye, FisheyeMapping::Orthographic).Inverse(Vec2(0.8, 0.8), &d));
    CHECK_FALSE(Lens::Pure(LensType::Fisheye, FisheyeMapping::Equisolid).Inverse(Vec2(1.5, 1.5), &d));
    CHECK(Lens::Pure(LensType::Fisheye, FisheyeMapping::Stereographic).Inverse(Vec2(100, 100), &d));
    CHECK(d.z < 0);  // far out on a stereographic image: almost the antipode
}

TEST_CASE("Spherical and cylindrical lenses put the output seam at a = +-pi and poles at b = +-pi/2") {
    const Lens s = Lens::Pure(LensType::Spherical);
    Vec2 ab;
    REQUIRE(s.Forward(Vec3(1e-9, 0, -1), &ab));
    CHECK(ab.x == doctest::Approx(dmath::kPi - 1e-9).epsilon(1e-15));
    REQUIRE(s.Forward(Vec3(-1e-9, 0, -1), &ab));
    CHECK(ab.x == doctest::Approx(-dmath::kPi + 1e-9).epsilon(1e-15));
    REQUIRE(s.Forward(Vec3(0, 1, 1e-300), &ab));
    CHECK(ab.y == doctest::Approx(dmath::kHalfPi).epsilon(1e-15));
    REQUIRE(s.Forward(Vec3(0, -1, 1e-300), &ab));
    CHECK(ab.y == doctest::Approx(-dmath::kHalfPi).epsilon(1e-15));
    CHECK_FALSE(Lens::Pure(LensType::Cylindrical).Forward(Vec3(0, 1, 0), &ab));
    // Inverse across the seam: the two edges of a 360-degree image see the same direction.
    Vec3 left, right;
    REQUIRE(s.Inverse(Vec2(-dmath::kPi, 0.3), &left));
    REQUIRE(s.Inverse(Vec2(dmath::kPi, 0.3), &right));
    CHECK(AngleBetween(left, right) < 1e-15);
}

TEST_CASE("Fisheye radial functions match their formulas and invert") {
    for (FisheyeMapping m : {FisheyeMapping::Equidistant, FisheyeMapping::Stereographic,
                             FisheyeMapping::Equisolid, FisheyeMapping::Orthographic}) {
        CAPTURE(ToString(m));
        for (int i = 1; i < 90; ++i) {
            const double theta = i * kDegrees;
            const double r = FisheyeRadius(m, theta);
            double expected = theta;
            if (m == FisheyeMapping::Stereographic) expected = 2 * std::tan(theta / 2);
            if (m == FisheyeMapping::Equisolid) expected = 2 * std::sin(theta / 2);
            if (m == FisheyeMapping::Orthographic) expected = std::sin(theta);
            CHECK(r == doctest::Approx(expected).epsilon(1e-14));
            const auto back = FisheyeTheta(m, r);
            REQUIRE(back.has_value());
            CHECK(*back == doctest::Approx(theta).epsilon(1e-12));
            const double h = 1e-6;
            CHECK(FisheyeRadiusDerivative(m, theta) ==
                  doctest::Approx((FisheyeRadius(m, theta + h) - FisheyeRadius(m, theta - h)) / (2 * h)).epsilon(1e-7));
        }
    }
}
