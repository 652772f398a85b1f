// How fast a viewing session drew (issue 6: "stays at least 30 frames per second while tiles
// stream in"), from the times its frames were presented. A mean alone hides the slow stretches,
// so the meter also keeps the slowest second and the longest interval between two frames, in
// constant memory however long the session runs.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>

namespace softcam::viewer {

class FrameRateMeter {
public:
    /// A frame presented within this many seconds of the one before continues a stretch of
    /// continuous drawing; a longer gap (the viewer idle: nothing changed) ends it.
    static constexpr double kContinuousGap = 0.25;

    /// A frame was presented at `seconds` (from any fixed origin; never earlier than the last).
    void Presented(double seconds);

    uint64_t Frames() const { return frames_; }
    /// Frames per second while drawing continuously: the frames that followed another within
    /// kContinuousGap over the sum of those intervals; 0 before there is one.
    double ContinuousFps() const { return busySeconds_ > 0 ? double(busyFrames_) / busySeconds_ : 0.0; }
    /// The fewest frames presented in one second from any frame's presentation (that frame
    /// included), over the seconds lying wholly inside a stretch of continuous drawing: a session
    /// that "stays at least 30 fps" has at least 30 here. Empty until one such second has ended.
    std::optional<int> SlowestSecondFrames() const { return slowestSecond_; }
    /// The longest interval between two frames of one continuous stretch, in seconds (0 if none).
    double LongestInterval() const { return longestInterval_; }

private:
    uint64_t frames_ = 0;
    double last_ = 0;
    double busySeconds_ = 0;
    uint64_t busyFrames_ = 0;
    double longestInterval_ = 0;
    std::optional<int> slowestSecond_;
    // The current stretch's frames less than a second after its oldest open window's start:
    // every element lies in [front, front + 1).
    std::deque<double> window_;
};

}  // namespace softcam::viewer
