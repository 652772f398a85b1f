#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <string>

#include "core/error.h"
#include "core/math.h"
#include "core/view.h"
#include "viewer/viewer_state.h"

using namespace softcam;
using namespace softcam::viewer;

namespace {

constexpr int kW = 1280, kH = 720;

// A full sphere fine enough that maxMagnification never engages in these tests.
ViewerConfig Config(const std::string& home) {
    ViewerConfig config;
    config.input = InputMapping::Spherical(1 << 20, 1 << 19);
    config.home = ViewSpec::Parse(home);
    config.width = kW;
    config.height = kH;
    return config;
}

View ViewOf(const ViewerState& s, const ViewSpec& spec) {
    return ResolveView(spec, s.Width(), s.Height(), Projection::Spherical);
}

// Pixel distance between where `d` shows in `spec` and `pixel` (1e9 when it does not show).
double Miss(const ViewerState& s, const ViewSpec& spec, const Vec3& d, const Vec2& pixel) {
    Vec2 p;
    if (!ViewOf(s, spec).DirectionToPixel(d, &p)) return 1e9;
    return std::hypot(p.x - pixel.x, p.y - pixel.y);
}

Vec3 DirectionAt(const ViewerState& s, double x, double y) {
    Vec3 d;
    REQUIRE(s.CurrentView().PixelToDirection(x, y, &d));
    return d;
}

int RunToRest(ViewerState& s, double dt = 1.0 / 60, int maxTicks = 100000) {
    int ticks = 0;
    while (s.Animating() && ticks < maxTicks) {
        s.Apply(Tick{dt});
        ++ticks;
    }
    return ticks;
}

double SpecDistance(const ViewSpec& a, const ViewSpec& b) {
    return std::max({std::fabs(a.fov - b.fov), std::fabs(a.yaw - b.yaw), std::fabs(a.pitch - b.pitch)});
}

const char* kLenses[] = {"lens=perspective,fov=70,yaw=20,pitch=10", "lens=auto,fov=100,yaw=20,pitch=10",
                         "lens=cylindrical,fov=120,yaw=-30,pitch=5", "lens=spherical,fov=150,yaw=40,pitch=0",
                         "lens=fisheye,fov=160,yaw=10,pitch=-5"};
const Vec2 kCursors[] = {{640, 360}, {200.5, 150.25}, {1100, 600}, {320, 560}, {1000, 120}, {60, 40}};

}  // namespace

TEST_CASE("Zoom about the cursor keeps the point under the cursor within 1 px on every lens") {
    for (const char* home : kLenses) {
        for (const Vec2& cursor : kCursors) {
            for (const double steps : {2.0, -1.0, 0.5}) {
                CAPTURE(std::string(home));
                CAPTURE(cursor.x);
                CAPTURE(cursor.y);
                CAPTURE(steps);
                ViewerState s(Config(home));
                const Vec3 d = DirectionAt(s, cursor.x, cursor.y);
                s.Apply(Wheel{cursor.x, cursor.y, steps});
                CHECK_FALSE(s.LimitsEngaged());
                CHECK(s.TargetSpec().fov == doctest::Approx(s.Home().fov * std::pow(2.0, -steps / 4)).epsilon(1e-12));
                // The target, every frame of the animation, and the view at rest.
                CHECK(Miss(s, s.TargetSpec(), d, cursor) < 1e-6);
                double worst = 0;
                int ticks = 0;
                while (s.Animating() && ticks < 10000) {
                    s.Apply(Tick{1.0 / 60});
                    worst = std::max(worst, Miss(s, s.Spec(), d, cursor));
                    ++ticks;
                }
                CHECK(ticks < 400);
                // One case runs into the limits on its way: zooming out about the corner of a
                // fisheye pitches the view down until the vertical extent's limit (the view
                // follows the branch of exact solutions it started on, ending more than 5 px off).
                const bool expectLimited = std::string(home).find("fisheye") != std::string::npos &&
                                           cursor.x == 60 && steps == -1.0;
                CHECK(s.LimitsEngaged() == expectLimited);
                if (expectLimited) {
                    CHECK(Miss(s, s.Spec(), d, cursor) > 5);
                    const ViewSpec limited = ApplyViewLimits(s.Spec(), kW, kH, InputMapping::Spherical(1 << 20, 1 << 19));
                    CHECK(limited.pitch == doctest::Approx(s.Spec().pitch).epsilon(1e-12));
                    continue;
                }
                CHECK(worst < 1.0);
                CHECK(Miss(s, s.Spec(), d, cursor) < 1e-6);
            }
        }
    }
}

TEST_CASE("Double-click and +/- zoom by 2 and 2^(1/2), the double-clicked point stays put") {
    ViewerState s(Config("lens=auto,fov=90,yaw=0,pitch=0"));
    const Vec2 cursor(900, 250);
    const Vec3 d = DirectionAt(s, cursor.x, cursor.y);
    s.Apply(DoubleClick{cursor.x, cursor.y, MouseButton::Left, false});
    CHECK(s.TargetSpec().fov == doctest::Approx(45));
    RunToRest(s);
    CHECK(Miss(s, s.Spec(), d, cursor) < 1e-6);
    s.Apply(DoubleClick{cursor.x, cursor.y, MouseButton::Right, false});
    CHECK(s.TargetSpec().fov == doctest::Approx(90));
    s.Apply(DoubleClick{cursor.x, cursor.y, MouseButton::Left, true});
    CHECK(s.TargetSpec().fov == doctest::Approx(180));
    RunToRest(s);
    CHECK(Miss(s, s.Spec(), d, cursor) < 1e-6);

    ViewerState k(Config("lens=perspective,fov=60,yaw=10,pitch=5"));
    k.Apply(KeyDown{Key::Plus});
    CHECK(k.TargetSpec().fov == doctest::Approx(60 / std::sqrt(2.0)));
    k.Apply(KeyDown{Key::KeypadMinus});
    k.Apply(KeyDown{Key::Minus});
    CHECK(k.TargetSpec().fov == doctest::Approx(60 * std::sqrt(2.0)));
    CHECK(k.TargetSpec().yaw == 10);  // about the centre: the direction does not move
    CHECK(k.TargetSpec().pitch == 5);
}

TEST_CASE("Where the view limits engage, the limits win and the point under the cursor moves") {
    // Perspective at pitch 50 on a full sphere: zooming out about a point near the bottom edge
    // turns the view up, and would need a pitch above 90 - vfov / 2; ApplyViewLimits clamps it,
    // so the point under the cursor moves up.
    ViewerState s(Config("lens=perspective,fov=40,yaw=0,pitch=50"));
    const Vec2 cursor(640, 700);
    const Vec3 d = DirectionAt(s, cursor.x, cursor.y);
    s.Apply(Wheel{cursor.x, cursor.y, -8});  // fov x 4
    CHECK(s.LimitsEngaged());
    const ViewSpec limited = ApplyViewLimits(s.TargetSpec(), kW, kH, InputMapping::Spherical(1 << 20, 1 << 19));
    CHECK(s.TargetSpec().pitch == doctest::Approx(limited.pitch).epsilon(1e-12));
    RunToRest(s);
    CHECK(Miss(s, s.Spec(), d, cursor) > 5);
    CHECK(s.Spec().fov == doctest::Approx(160));

    // Zooming out past 360 degrees on the spherical lens stops at 360, centred vertically.
    ViewerState w(Config("lens=spherical,fov=300,yaw=0,pitch=0"));
    w.Apply(Wheel{100, 100, -8});
    CHECK(w.LimitsEngaged());
    CHECK(w.TargetSpec().fov == 360);
    CHECK(w.TargetSpec().pitch == 0);

    // Zooming in stops where a texel covers maxMagnification pixels.
    ViewerConfig config = Config("lens=perspective,fov=10");
    config.input = InputMapping::Spherical(4096, 2048);
    ViewerState m(config);
    for (int i = 0; i < 40; ++i) m.Apply(Wheel{640, 360, 1});
    CHECK(m.LimitsEngaged());
    CHECK(m.TargetSpec().fov == doctest::Approx(kW * (360.0 / 4096) / 16).epsilon(1e-12));

    // A zoom about a point inside the limits does not report them.
    ViewerState free(Config("lens=perspective,fov=40,yaw=0,pitch=0"));
    free.Apply(Wheel{640, 360, 1});
    CHECK_FALSE(free.LimitsEngaged());
}

TEST_CASE("Map pan: the grabbed point stays under the cursor") {
    for (const char* home : kLenses) {
        CAPTURE(std::string(home));
        ViewerState s(Config(home));
        const Vec2 start(500, 300);
        const Vec3 d = DirectionAt(s, start.x, start.y);
        s.Apply(DragStart{start.x, start.y});
        const Vec2 path[] = {{520, 310}, {600, 330}, {700, 400}, {650, 250}, {420, 200}};
        for (const Vec2& p : path) {
            s.Apply(DragMove{p.x, p.y});
            CHECK_FALSE(s.LimitsEngaged());
            CHECK(Miss(s, s.Spec(), d, p) < 1e-6);
            CHECK(!s.Animating());
        }
        s.Apply(DragEnd{430, 205});
        CHECK(Miss(s, s.Spec(), d, Vec2(430, 205)) < 1e-6);
        CHECK_FALSE(s.Dragging());
    }
    // A horizontal drag along the horizon is a pure yaw change: the image moves with the mouse,
    // so the camera turns left.
    ViewerState s(Config("lens=perspective,fov=90,yaw=0,pitch=0"));
    s.Apply(DragStart{640, 360});
    s.Apply(DragMove{740, 360});
    CHECK(s.Spec().pitch == doctest::Approx(0).epsilon(1e-12));
    CHECK(s.Spec().yaw == doctest::Approx(-dmath::Atan2(100, 640) / kDegrees).epsilon(1e-12));
}

TEST_CASE("Map pan while a zoom glides keeps the grabbed point under the cursor every frame") {
    ViewerState s(Config("lens=auto,fov=90,yaw=0,pitch=0"));
    s.Apply(Wheel{640, 360, 4});
    s.Apply(Tick{0.05});
    const Vec3 d = DirectionAt(s, 300, 300);
    s.Apply(DragStart{300, 300});
    for (int i = 1; i <= 20; ++i) {
        const Vec2 p(300 + 10 * i, 300 + 3 * i);
        s.Apply(DragMove{p.x, p.y});
        s.Apply(Tick{1.0 / 60});
        CHECK(Miss(s, s.Spec(), d, p) < 1e-6);
    }
}

TEST_CASE("Camera pan: the drag offset sets a turning velocity, integrated on ticks") {
    ViewerConfig config = Config("lens=perspective,fov=60,yaw=0,pitch=0");
    config.panMode = PanMode::Camera;
    ViewerState a(config), b(config);
    for (ViewerState* s : {&a, &b}) {
        s->Apply(DragStart{640, 360});
        s->Apply(DragMove{640 + 160, 360 - 80});
    }
    a.Apply(Tick{0.1});
    b.Apply(Tick{0.05});
    b.Apply(Tick{0.05});
    CHECK(std::fabs(a.Spec().yaw - b.Spec().yaw) < 1e-9);
    CHECK(std::fabs(a.Spec().pitch - b.Spec().pitch) < 1e-9);
    // deg/s = rate x fov x offset / (W / 2): 1 x 60 x 160 / 640 = 15 deg/s right, 7.5 up.
    CHECK(a.Spec().yaw == doctest::Approx(1.5).epsilon(1e-12));
    CHECK(a.Spec().pitch == doctest::Approx(0.75).epsilon(1e-12));
    CHECK(a.Animating());
    a.Apply(DragEnd{800, 280});
    const ViewSpec stopped = a.Spec();
    a.Apply(Tick{0.5});
    CHECK(a.Spec().yaw == stopped.yaw);
    CHECK_FALSE(a.Animating());
    // Without a tick nothing turns.
    ViewerState c(config);
    c.Apply(DragStart{640, 360});
    c.Apply(DragMove{1000, 360});
    CHECK(c.Spec().yaw == 0);
}

TEST_CASE("Animations converge to the target and do not depend on the frame rate") {
    auto drive = [](ViewerState& s) {
        s.Apply(Wheel{300, 200, 3});
        s.Apply(KeyDown{Key::Right});
        s.Apply(KeyUp{Key::Right});
    };
    ViewerState a(Config("lens=auto,fov=90,yaw=10,pitch=0")), b(a), c(a);
    drive(a);
    drive(b);
    drive(c);
    const ViewSpec target = a.TargetSpec();
    // 60 Hz, 240 Hz and irregular frames reach the same view at t = 0.25 s.
    for (int i = 0; i < 15; ++i) a.Apply(Tick{1.0 / 60});
    for (int i = 0; i < 60; ++i) b.Apply(Tick{1.0 / 240});
    for (double dt : {0.01, 0.07, 0.003, 0.1, 0.067}) c.Apply(Tick{dt});
    CHECK(SpecDistance(a.Spec(), b.Spec()) < 1e-9);
    CHECK(SpecDistance(a.Spec(), c.Spec()) < 1e-9);
    CHECK(SpecDistance(a.Spec(), target) > 1e-3);  // still on its way
    // After 0.25 s = 5/3 tau the log-fov error is exp(-5/3) of the start.
    const double expected = std::log2(90.0 / target.fov) * std::exp(-0.25 / 0.15);
    CHECK(std::log2(a.Spec().fov / target.fov) == doctest::Approx(expected).epsilon(1e-9));
    const int ticks = RunToRest(a);
    CHECK(ticks > 10);
    CHECK(ticks < 300);
    CHECK(SpecDistance(a.Spec(), target) < 1e-6);
    CHECK(a.Spec().ToString() == a.TargetSpec().ToString());
    CHECK_FALSE(a.Animating());
}

TEST_CASE("Arrow keys pan by a tenth of the fov per press and turn steadily while held") {
    ViewerState s(Config("lens=perspective,fov=60,yaw=0,pitch=0"));
    s.Apply(KeyDown{Key::Right});
    s.Apply(KeyUp{Key::Right});
    CHECK(s.TargetSpec().yaw == doctest::Approx(6));
    s.Apply(KeyDown{Key::Up});
    s.Apply(KeyDown{Key::Up, false, true});  // auto-repeat: ignored
    s.Apply(KeyUp{Key::Up});
    CHECK(s.TargetSpec().pitch == doctest::Approx(6));
    RunToRest(s);
    CHECK(s.Spec().yaw == doctest::Approx(6));

    // Held for 1.3 s: a step of 6, then 1.0 s at 0.5 fov/s = 30 degrees more.
    ViewerState a(Config("lens=perspective,fov=60,yaw=0,pitch=0")), b(a);
    a.Apply(KeyDown{Key::Left});
    b.Apply(KeyDown{Key::Left});
    for (int i = 0; i < 13; ++i) a.Apply(Tick{0.1});
    for (int i = 0; i < 78; ++i) b.Apply(Tick{1.3 / 78});
    CHECK(a.TargetSpec().yaw == doctest::Approx(-36).epsilon(1e-12));
    CHECK(SpecDistance(a.Spec(), b.Spec()) < 1e-9);
    CHECK(SpecDistance(a.TargetSpec(), b.TargetSpec()) < 1e-9);
    CHECK(a.Animating());
    a.Apply(KeyUp{Key::Left});
    RunToRest(a);
    CHECK(a.Spec().yaw == doctest::Approx(-36).epsilon(1e-12));
}

TEST_CASE("Keys cycle the tone mode, the exposure, the lock, the lens and the pan UI") {
    ViewerState s(Config("lens=auto,fov=90,yaw=0,pitch=0"));
    using tonemap::ToneMode;
    CHECK(s.Tone().mode == ToneMode::Fixed);
    CHECK(s.Apply(KeyDown{Key::T}).toneChanged);
    CHECK(s.Tone().mode == ToneMode::Auto);
    s.Apply(KeyDown{Key::T});
    CHECK(s.Tone().mode == ToneMode::Compressive);
    s.Apply(KeyDown{Key::T});
    CHECK(s.Tone().mode == ToneMode::Fixed);

    s.Apply(KeyDown{Key::E});
    s.Apply(KeyDown{Key::E});
    CHECK(s.Tone().exposureEv == doctest::Approx(2.0 / 3));
    s.Apply(KeyDown{Key::E, true});
    CHECK(s.Tone().exposureEv == doctest::Approx(1.0 / 3));
    s.Apply(KeyDown{Key::T});
    s.Apply(KeyDown{Key::E, true});  // auto: the ev-bias dial
    CHECK(s.Tone().evBias == doctest::Approx(-1.0 / 3));
    CHECK(s.Tone().exposureEv == doctest::Approx(1.0 / 3));

    CHECK_FALSE(s.ExposureLocked());
    s.Apply(KeyDown{Key::K});
    CHECK(s.ExposureLocked());

    const LensChoice cycle[] = {LensChoice::Perspective, LensChoice::Cylindrical, LensChoice::Spherical,
                                LensChoice::Fisheye, LensChoice::Auto};
    for (LensChoice lens : cycle) {
        const double before = s.CurrentView().HorizontalFov();
        s.Apply(KeyDown{Key::L});
        CHECK(s.Spec().lens == lens);
        // D8: the true horizontal field of view is kept across lens changes.
        CHECK(s.CurrentView().HorizontalFov() == doctest::Approx(before).epsilon(1e-9));
    }
    // From spherical 300 to perspective: clamped to 178.
    ViewerState w(Config("lens=spherical,fov=300"));
    w.Apply(KeyDown{Key::L});
    CHECK(w.Spec().lens == LensChoice::Fisheye);
    w.Apply(KeyDown{Key::L});
    w.Apply(KeyDown{Key::L});
    CHECK(w.Spec().lens == LensChoice::Perspective);
    CHECK(w.Spec().fov == 178);

    CHECK(s.Pan() == PanMode::Map);
    s.Apply(KeyDown{Key::H});
    CHECK(s.Pan() == PanMode::Camera);
    s.Apply(KeyDown{Key::H});
    CHECK(s.Pan() == PanMode::Map);

    CHECK_FALSE(s.HudVisible());
    s.Apply(KeyDown{Key::I});
    CHECK(s.HudVisible());
    s.Apply(KeyDown{Key::Question});
    CHECK(s.HelpVisible());
    CHECK(s.Apply(KeyDown{Key::F}).toggleFullscreen);
    CHECK(s.Fullscreen());
    CHECK(s.Apply(KeyDown{Key::Escape}).quit);
    CHECK(s.QuitRequested());
    CHECK(ViewerState::HelpLines().size() >= 16);
}

TEST_CASE("E in fixed mode replaces --white by the equivalent exposure") {
    ViewerConfig config = Config("fov=90");
    config.tone.white = 4;
    ViewerState s(config);
    CHECK(s.Tone().white == 4);
    s.Apply(KeyDown{Key::E});
    CHECK_FALSE(s.Tone().white.has_value());
    CHECK(s.Tone().exposureEv == doctest::Approx(-2 + 1.0 / 3));
}

TEST_CASE("Icons: hit rectangles, the state they show, and clicks that act like their keys") {
    const auto rects = IconRects(kW, kH, 1);
    CHECK(rects[2].x == kW - 8 - 32);
    CHECK(rects[1].x == kW - 8 - 32 - 4 - 32);
    CHECK(rects[0].x == kW - 8 - 3 * 32 - 2 * 4);
    for (const Rect& r : rects) {
        CHECK(r.y == 8);
        CHECK(r.w == 32);
        CHECK(r.h == 32);
    }
    const auto big = IconRects(2560, 1440, 2);
    CHECK(big[2].x == 2560 - 16 - 64);
    CHECK(big[2].w == 64);

    ViewerState s(Config("lens=auto,fov=90"));
    const auto icons = s.Icons();
    REQUIRE(icons.size() == 3);
    CHECK(icons[0].label == "map");
    CHECK(icons[1].label == "fixed");
    CHECK(icons[2].label == "auto");
    CHECK(icons[2].states == 5);
    auto centre = [](const Rect& r) { return Vec2(r.x + r.w / 2, r.y + r.h / 2); };

    CHECK(s.IconAt(centre(rects[0]).x, centre(rects[0]).y) == Icon::PanMode);
    CHECK(s.IconAt(rects[1].x, rects[1].y) == Icon::ToneMode);              // top-left corner is inside
    CHECK_FALSE(s.IconAt(rects[2].x + 32, rects[2].y).has_value());         // right edge is outside
    CHECK_FALSE(s.IconAt(rects[0].x - 2, 20).has_value());                   // the gap
    CHECK_FALSE(s.IconAt(640, 360).has_value());

    // A press on an icon clicks it and starts no drag: the view does not move.
    const ViewSpec before = s.Spec();
    Vec2 c = centre(rects[0]);
    s.Apply(DragStart{c.x, c.y});
    s.Apply(DragMove{c.x - 300, c.y + 200});
    s.Apply(DragEnd{c.x - 300, c.y + 200});
    CHECK(s.Pan() == PanMode::Camera);
    CHECK(s.Spec().ToString() == before.ToString());
    CHECK(s.Icons()[0].label == "camera");
    c = centre(rects[1]);
    CHECK(s.Apply(DragStart{c.x, c.y}).toneChanged);
    s.Apply(DragEnd{c.x, c.y});
    CHECK(s.Icons()[1].label == "auto");
    c = centre(rects[2]);
    s.Apply(DragStart{c.x, c.y});
    s.Apply(DragEnd{c.x, c.y});
    CHECK(s.Spec().lens == LensChoice::Perspective);
    CHECK(s.Icons()[2].label == "perspective");
    s.Apply(IconClick{Icon::Lens});
    CHECK(s.Spec().lens == LensChoice::Cylindrical);
    // A double-click on an icon does not zoom.
    s.Apply(DoubleClick{c.x, c.y, MouseButton::Left, false});
    CHECK(s.TargetSpec().fov == s.Spec().fov);

    ViewerConfig hidden = Config("fov=90");
    hidden.icons = false;
    ViewerState h(hidden);
    CHECK(h.Icons().empty());
    CHECK_FALSE(h.IconAt(centre(rects[0]).x, centre(rects[0]).y).has_value());
}

TEST_CASE("Home glides back to the initial view, V prints a --view string that parses to the same view") {
    ViewerState s(Config("lens=auto,fov=75,yaw=33,pitch=-12,roll=0"));
    const ViewSpec home = s.Spec();
    s.Apply(Wheel{100, 100, 5});
    s.Apply(DragStart{300, 300});
    s.Apply(DragMove{700, 500});
    s.Apply(DragEnd{700, 500});
    s.Apply(KeyDown{Key::L});
    s.Apply(KeyDown{Key::L});
    RunToRest(s);
    CHECK(s.Spec().lens == LensChoice::Cylindrical);
    s.Apply(KeyDown{Key::Home});
    CHECK(s.Spec().lens == LensChoice::Auto);  // at once
    CHECK(s.Animating());
    RunToRest(s);
    CHECK(s.Spec().ToString() == home.ToString());

    s.Apply(Wheel{1000, 600, -1.5});
    s.Apply(Tick{0.1});  // mid-animation: V prints what is on screen
    const Effects effects = s.Apply(KeyDown{Key::V});
    REQUIRE(effects.printed.size() == 1);
    CHECK(effects.printed[0] == s.ViewString());
    const ViewSpec back = ViewSpec::Parse(effects.printed[0]);
    CHECK(back.fov == s.Spec().fov);
    CHECK(back.yaw == s.Spec().yaw);
    CHECK(back.pitch == s.Spec().pitch);
    CHECK(back.roll == s.Spec().roll);
    CHECK(back.lens == s.Spec().lens);
    const View a = ResolveView(back, kW, kH, Projection::Spherical), b = s.CurrentView();
    CHECK(a.focal == b.focal);
    CHECK(a.lens.alpha == b.lens.alpha);
}

TEST_CASE("The redraw flag is set by changes and only by changes") {
    ViewerState s(Config("fov=90"));
    CHECK(s.NeedsRedraw());
    s.ClearRedraw();
    s.Apply(Tick{0.1});
    CHECK_FALSE(s.NeedsRedraw());
    s.Apply(DragStart{500, 500});
    s.Apply(DragEnd{500, 500});  // a click without motion
    CHECK_FALSE(s.NeedsRedraw());
    s.Apply(Wheel{500, 500, 1});
    CHECK_FALSE(s.NeedsRedraw());  // the target moved, the view not yet
    s.Apply(Tick{1.0 / 60});
    CHECK(s.NeedsRedraw());
    RunToRest(s);
    s.ClearRedraw();
    s.Apply(Tick{1.0 / 60});
    CHECK_FALSE(s.NeedsRedraw());
    for (const Action& a : std::vector<Action>{KeyDown{Key::T}, KeyDown{Key::I}, KeyDown{Key::L}, KeyDown{Key::H},
                                               Resize{800, 600}, KeyDown{Key::E}}) {
        s.ClearRedraw();
        s.Apply(a);
        CHECK(s.NeedsRedraw());
    }
    s.ClearRedraw();
    s.Apply(Resize{800, 600});
    CHECK_FALSE(s.NeedsRedraw());
    s.RequestRedraw();
    CHECK(s.NeedsRedraw());
}

TEST_CASE("Resize keeps the fov and re-applies the limits") {
    ViewerState s(Config("lens=perspective,fov=60,yaw=0,pitch=40"));
    s.Apply(Resize{400, 1600});  // a tall window: the vertical fov grows past the pole's margin
    CHECK(s.Width() == 400);
    CHECK(s.Height() == 1600);
    CHECK(s.Spec().fov == 60);
    const ViewSpec limited = ApplyViewLimits(s.Spec(), 400, 1600, InputMapping::Spherical(1 << 20, 1 << 19));
    CHECK(s.Spec().pitch == limited.pitch);
    CHECK(s.Spec().pitch < 40);
    s.Apply(Resize{0, -5});
    CHECK(s.Width() == 1);
    CHECK(s.Height() == 1);
}

TEST_CASE("A resize with a pixel density (hi-DPI) rescales the icons and asks for a redraw, 0 keeps it") {
    ViewerState s(Config("lens=perspective,fov=60,yaw=0,pitch=0"));
    const double before = s.UiScale();
    const auto icons1 = s.Icons();
    s.ClearRedraw();
    s.Apply(Resize{s.Width(), s.Height(), 2});  // the same drawable size on a 2x screen
    CHECK(s.UiScale() == 2);
    CHECK(s.NeedsRedraw());
    const auto icons2 = s.Icons();
    REQUIRE(icons1.size() == icons2.size());
    CHECK(icons2[0].rect.w == doctest::Approx(2 * icons1[0].rect.w / before));
    CHECK(icons2[0].rect.h == doctest::Approx(2 * icons1[0].rect.h / before));
    s.ClearRedraw();
    s.Apply(Resize{s.Width(), s.Height()});  // no density: unchanged
    CHECK(s.UiScale() == 2);
    CHECK_FALSE(s.NeedsRedraw());
    for (const double bad : {std::nan(""), -1.0, 1e9}) {
        s.Apply(Resize{s.Width(), s.Height(), bad});
        CHECK(s.UiScale() >= 1);
        CHECK(s.UiScale() <= 8);
    }
    CHECK(ToString(Action{Resize{640, 360, 2}}) == "resize 640 360 2");
    CHECK(ToString(Action{Resize{640, 360}}) == "resize 640 360");
}

TEST_CASE("Random and hostile actions never throw and keep the view finite and within the limits") {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> pos(-200, 1500), unit(0, 1);
    const double nan = std::nan("");
    for (const char* home : kLenses) {
        ViewerState s(Config(home));
        for (int i = 0; i < 3000; ++i) {
            const int kind = static_cast<int>(unit(rng) * 12);
            Action a;
            switch (kind) {
                case 0: a = DragStart{pos(rng), pos(rng)}; break;
                case 1: a = DragMove{pos(rng), pos(rng)}; break;
                case 2: a = DragEnd{pos(rng), pos(rng)}; break;
                case 3: a = Wheel{pos(rng), pos(rng), (unit(rng) - 0.5) * 20}; break;
                case 4: a = DoubleClick{pos(rng), pos(rng), unit(rng) < 0.5 ? MouseButton::Left : MouseButton::Right}; break;
                case 5: a = KeyDown{static_cast<Key>(static_cast<int>(unit(rng) * 18) % 18), unit(rng) < 0.3}; break;
                case 6: a = KeyUp{static_cast<Key>(static_cast<int>(unit(rng) * 4))}; break;
                case 7: a = Resize{static_cast<int>(unit(rng) * 2000) - 100, static_cast<int>(unit(rng) * 2000) - 100}; break;
                case 8: a = Wheel{nan, 1e300, nan}; break;
                case 9: a = Tick{unit(rng) < 0.1 ? -1.0 : unit(rng) < 0.1 ? nan : unit(rng) * 0.1}; break;
                case 10: a = DragMove{nan, 1e300}; break;
                default: a = Tick{1.0 / 60}; break;
            }
            CHECK_NOTHROW(s.Apply(a));
            const ViewSpec& v = s.Spec();
            REQUIRE(std::isfinite(v.fov));
            REQUIRE(std::isfinite(v.yaw));
            REQUIRE(std::isfinite(v.pitch));
            REQUIRE(v.fov > 0);
            REQUIRE(v.fov <= MaxFov(v.lens, v.fisheye));
            REQUIRE(std::fabs(v.pitch) <= 90);
            CHECK_NOTHROW(s.CurrentView());
        }
    }
}

TEST_CASE("Actions print in the script syntax") {
    CHECK(ToString(Action{Wheel{640, 360, -2}}) == "wheel 640 360 -2");
    CHECK(ToString(Action{DragStart{1.5, 2}}) == "press 1.5 2");
    CHECK(ToString(Action{DoubleClick{3, 4, MouseButton::Right, true}}) == "dblclick right 3 4 shift");
    CHECK(ToString(Action{KeyDown{Key::E, true}}) == "keydown shift+E");
    CHECK(ToString(Action{KeyDown{Key::Plus, false, true}}) == "keydown + repeat");
    CHECK(ToString(Action{IconClick{Icon::ToneMode}}) == "icon tone");
    CHECK(ToString(Action{Resize{800, 600}}) == "resize 800 600");
    for (int k = 0; k < 19; ++k) CHECK(ParseKey(ToString(static_cast<Key>(k))) == static_cast<Key>(k));
    CHECK(ParseKey("shift") == std::nullopt);
}
