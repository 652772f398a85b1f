#include "viewer/frame_rate.h"

#include <algorithm>

namespace softcam::viewer {

void FrameRateMeter::Presented(double seconds) {
    const double interval = seconds - last_;
    const bool continues = frames_ > 0 && interval < kContinuousGap;
    ++frames_;
    last_ = seconds;
    if (!continues) {
        // The second windows still open end with their stretch, incomplete: none is counted.
        window_.clear();
        window_.push_back(seconds);
        return;
    }
    busySeconds_ += interval;
    ++busyFrames_;
    longestInterval_ = std::max(longestInterval_, interval);
    // Each window that this frame lies beyond is complete: it holds every frame still queued
    // (all lie within a second of its start).
    while (!window_.empty() && seconds >= window_.front() + 1.0) {
        const int count = int(window_.size());
        slowestSecond_ = slowestSecond_ ? std::min(*slowestSecond_, count) : count;
        window_.pop_front();
    }
    window_.push_back(seconds);
}

}  // namespace softcam::viewer
