// Per-thread scratch buffers for the per-(triangle, tile) hot path. Private to raster/.
#pragma once

#include <cstddef>
#include <vector>

namespace softcam::raster {

/// Makes `buffer` hold at least n elements and never shrinks it. The shading path's buffers are
/// thread_local and sized per call: resize(n) shrank them after a large call and zero-filled
/// them again at the next one, a memset per call. Callers use only the first n elements.
template <class T>
T* ScratchOf(std::vector<T>& buffer, size_t n) {
    if (buffer.size() < n) buffer.resize(n);
    return buffer.data();
}

}  // namespace softcam::raster
