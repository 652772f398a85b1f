// In-memory images: interleaved float RGBA, the one pixel type every module shares.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace softcam {

/// A width x height image of interleaved float RGBA pixels, row-major, top row first.
///
/// Conventions (DECISIONS D6, D7): values are linear scene-referred radiance in the image's own
/// colour space, premultiplied by alpha (alpha is coverage). Images read by core/image_io.h are
/// already sanitised: finite, within [-65504, 65504].
///
/// Move-only (STYLE C5): copying a big image by accident is a bug; use Clone().
class ImageRGBA {
public:
    static constexpr int kChannels = 4;

    ImageRGBA() = default;
    /// A zero-filled (transparent black) image. Throws FormatError for absurd sizes.
    ImageRGBA(int width, int height);

    ImageRGBA(const ImageRGBA&) = delete;
    ImageRGBA& operator=(const ImageRGBA&) = delete;
    ImageRGBA(ImageRGBA&&) noexcept = default;
    ImageRGBA& operator=(ImageRGBA&&) noexcept = default;

    ImageRGBA Clone() const;

    int Width() const { return width_; }
    int Height() const { return height_; }
    bool Empty() const { return width_ == 0 || height_ == 0; }
    size_t PixelCount() const { return static_cast<size_t>(width_) * static_cast<size_t>(height_); }

    float* Pixel(int x, int y) { return data_.data() + Offset(x, y); }
    const float* Pixel(int x, int y) const { return data_.data() + Offset(x, y); }
    float* Row(int y) { return Pixel(0, y); }
    const float* Row(int y) const { return Pixel(0, y); }
    float* Data() { return data_.data(); }
    const float* Data() const { return data_.data(); }

    std::string ToString() const;

private:
    size_t Offset(int x, int y) const {
        return (static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)) *
               kChannels;
    }

    int width_ = 0;
    int height_ = 0;
    std::vector<float> data_;
};

}  // namespace softcam
