#include "core/image.h"

#include <sstream>

#include "core/error.h"

namespace softcam {

namespace {
// 2^31 texels per side and 2^34 bytes in total bound what an in-memory image may be; anything
// larger is a gigapixel source and must go through the tile cache (issue 3).
constexpr uint64_t kMaxInMemoryBytes = uint64_t{1} << 34;
}  // namespace

ImageRGBA::ImageRGBA(int width, int height) {
    if (width < 0 || height < 0) {
        throw FormatError("image size " + std::to_string(width) + "x" + std::to_string(height) +
                          " is negative");
    }
    const uint64_t bytes = static_cast<uint64_t>(width) * static_cast<uint64_t>(height) *
                           kChannels * sizeof(float);
    if (bytes > kMaxInMemoryBytes) {
        throw FormatError("image size " + std::to_string(width) + "x" + std::to_string(height) +
                          " is too large to hold in memory");
    }
    width_ = width;
    height_ = height;
    data_.assign(static_cast<size_t>(bytes / sizeof(float)), 0.0f);
}

ImageRGBA ImageRGBA::Clone() const {
    ImageRGBA copy;
    copy.width_ = width_;
    copy.height_ = height_;
    copy.data_ = data_;
    return copy;
}

std::string ImageRGBA::ToString() const {
    std::ostringstream s;
    s << "ImageRGBA[" << width_ << "x" << height_ << "]";
    return s.str();
}

}  // namespace softcam
