// In-memory images: interleaved float RGBA, the one pixel type every module shares.
#pragma once

#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

namespace softcam {

namespace detail {
/// Blocks of at least kPopulatedBytes come straight from the kernel with every page mapped in one
/// call (mmap with MAP_POPULATE); smaller ones from operator new. Throws std::bad_alloc.
inline constexpr size_t kPopulatedBytes = size_t{256} << 10;
void* AllocatePopulated(size_t bytes);
void FreePopulated(void* p, size_t bytes) noexcept;
}  // namespace detail

/// ImageRGBA's texel storage. A fresh block faulted in page by page on first touch cost 2.3 ms a
/// MiB on the development VM, a populated one 0.2 (docs/pyramids.md): a stream of fresh tiles
/// (the cache filling up after a zoom) paid that on the loaders, beside the frames being drawn on
/// the same two cores.
template <class T>
struct PopulatedAllocator {
    using value_type = T;
    PopulatedAllocator() = default;
    template <class U>
    PopulatedAllocator(const PopulatedAllocator<U>&) noexcept {}
    T* allocate(size_t n) { return static_cast<T*>(detail::AllocatePopulated(n * sizeof(T))); }
    void deallocate(T* p, size_t n) noexcept { detail::FreePopulated(p, n * sizeof(T)); }
    template <class U>
    bool operator==(const PopulatedAllocator<U>&) const noexcept { return true; }
};
using TexelStorage = std::vector<float, PopulatedAllocator<float>>;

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
    friend class ImageStoragePool;
    size_t Offset(int x, int y) const {
        return (static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)) *
               kChannels;
    }

    int width_ = 0;
    int height_ = 0;
    TexelStorage data_;
};

/// Idle storage for images of recurring sizes (the tile cache's tiles, docs/pyramids.md): an
/// image given back keeps its memory for the next image with as many pixels, so a stream of tiles
/// does not pay a fresh allocation per tile (zero pages faulted in one by one: about 4 ms a 1-MiB
/// tile on the development VM, measured with perf) . Thread-safe. Holds at most maxBytes of idle
/// storage; beyond that a recycled image is freed.
class ImageStoragePool {
public:
    explicit ImageStoragePool(size_t maxBytes) : maxBytes_(maxBytes) {}
    ImageStoragePool(const ImageStoragePool&) = delete;
    ImageStoragePool& operator=(const ImageStoragePool&) = delete;

    /// As ImageRGBA(width, height) (zero-filled; the same errors), on idle storage when there is
    /// some of that size.
    ImageRGBA Make(int width, int height);
    /// Keeps the image's storage for a later Make (or frees it when the pool is full).
    void Recycle(ImageRGBA&& image);
    size_t IdleBytes() const;

    /// The process's pool for tiles (TileSource::ReadTile's images; 64 MiB).
    static ImageStoragePool& ForTiles();

private:
    const size_t maxBytes_;
    mutable std::mutex mutex_;
    std::vector<TexelStorage> idle_;
    size_t idleBytes_ = 0;
};

}  // namespace softcam
