// The floating-point environment every render job runs under (RASTER_RULES R23, §3.3).
//
// Workers inherit the FP environment of the thread that created them, so a host application that
// changed MXCSR (flush-to-zero, rounding) would make single- and multi-threaded runs differ.
// Every render entry point and every task it spawns sets the documented state and restores the
// previous one on exit: round to nearest even, all exceptions masked, no flush-to-zero and no
// denormals-are-zero (softcam keeps IEEE subnormals in double and float).
#pragma once

#include <xmmintrin.h>

namespace softcam {

class ScopedFpEnvironment {
public:
    static constexpr unsigned kMxcsr = 0x1F80;  // RNE, exceptions masked, FTZ and DAZ off
    ScopedFpEnvironment() : saved_(_mm_getcsr()) { _mm_setcsr(kMxcsr); }
    ~ScopedFpEnvironment() { _mm_setcsr(saved_); }
    ScopedFpEnvironment(const ScopedFpEnvironment&) = delete;
    ScopedFpEnvironment& operator=(const ScopedFpEnvironment&) = delete;

private:
    unsigned saved_;
};

}  // namespace softcam
