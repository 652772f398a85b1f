#include <doctest/doctest.h>

#include "viewer/frame_rate.h"

using softcam::viewer::FrameRateMeter;

TEST_CASE("FrameRateMeter: a steady rate gives that rate, every second, and its interval") {
    FrameRateMeter meter;
    // Times are multiples of 1/64 s, exact in binary: the windows' edges fall where they should.
    for (int k = 0; k <= 240; ++k) meter.Presented(10.0 + k / 32.0);  // 32 fps for 7.5 s
    CHECK(meter.Frames() == 241);
    CHECK(meter.ContinuousFps() == doctest::Approx(32.0));
    REQUIRE(meter.SlowestSecondFrames().has_value());
    CHECK(*meter.SlowestSecondFrames() == 32);
    CHECK(meter.LongestInterval() == doctest::Approx(1.0 / 32));
}

TEST_CASE("FrameRateMeter: one slow second shows though the mean hides it") {
    FrameRateMeter meter;
    double t = 0;
    for (int k = 0; k < 256; ++k) meter.Presented(t), t += 1.0 / 64;  // 4 s at 64 fps
    for (int k = 0; k < 16; ++k) meter.Presented(t), t += 1.0 / 16;   // 1 s at 16 fps
    for (int k = 0; k < 256; ++k) meter.Presented(t), t += 1.0 / 64;  // 4 s at 64 fps
    CHECK(meter.ContinuousFps() > 55);
    REQUIRE(meter.SlowestSecondFrames().has_value());
    CHECK(*meter.SlowestSecondFrames() == 16);  // the second from the first slow frame
    CHECK(meter.LongestInterval() == doctest::Approx(1.0 / 16));
}

TEST_CASE("FrameRateMeter: idle gaps end a stretch, and seconds across them are not counted") {
    FrameRateMeter meter;
    // Two stretches of 0.75 s at 64 fps with an idle gap of 2 s: no whole second of drawing.
    for (int k = 0; k < 48; ++k) meter.Presented(k / 64.0);
    for (int k = 0; k < 48; ++k) meter.Presented(2.75 + k / 64.0);
    CHECK_FALSE(meter.SlowestSecondFrames().has_value());
    CHECK(meter.ContinuousFps() == doctest::Approx(64.0));
    CHECK(meter.LongestInterval() == doctest::Approx(1.0 / 64));  // the gap is idle, not a frame
    // A third stretch of 1.5 s at 32 fps gives the slowest second.
    for (int k = 0; k < 48; ++k) meter.Presented(10.0 + k / 32.0);
    REQUIRE(meter.SlowestSecondFrames().has_value());
    CHECK(*meter.SlowestSecondFrames() == 32);
}

TEST_CASE("FrameRateMeter: nothing presented, or one frame") {
    FrameRateMeter meter;
    CHECK(meter.ContinuousFps() == 0);
    CHECK_FALSE(meter.SlowestSecondFrames().has_value());
    meter.Presented(5);
    CHECK(meter.Frames() == 1);
    CHECK(meter.ContinuousFps() == 0);
    CHECK(meter.LongestInterval() == 0);
}
