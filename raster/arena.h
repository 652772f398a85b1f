// Running a render stage on a given number of threads (RasterOptions::threads and friends).
#pragma once

#include <tbb/task_arena.h>

namespace softcam::raster {

/// Runs f in a oneTBB arena of `threads` workers, or in the current arena when threads is 0
/// (oneTBB's default: all cores, or the arena of an enclosing call). Parallel loops inside f use
/// that arena, so one frame needs one arena however many stages it has.
template <class F>
void RunWithThreads(int threads, const F& f) {
    if (threads > 0) {
        tbb::task_arena arena(threads);
        arena.execute(f);
    } else {
        f();
    }
}

}  // namespace softcam::raster
