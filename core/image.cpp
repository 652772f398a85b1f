#include "core/image.h"

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <new>
#include <sstream>

#include "core/error.h"

namespace softcam {

namespace {
// 2^31 texels per side and 2^34 bytes in total bound what an in-memory image may be; anything
// larger is a gigapixel source and must go through the tile cache (issue 3).
constexpr uint64_t kMaxInMemoryBytes = uint64_t{1} << 34;
}  // namespace

namespace detail {

namespace {
// A large block starts with this header (kHeaderBytes, which keeps the texels 64-byte aligned):
// whether it was mapped, or came from operator new because mapping failed (the process's limit on
// mappings, say), so that freeing it takes the same way back.
struct BlockHeader {
    size_t totalBytes = 0;
    bool mapped = false;
};
constexpr size_t kHeaderBytes = 64;
static_assert(sizeof(BlockHeader) <= kHeaderBytes);
}  // namespace

void* AllocatePopulated(size_t bytes) {
    if (bytes < kPopulatedBytes) return ::operator new(bytes);
    if (bytes > SIZE_MAX - kHeaderBytes) throw std::bad_alloc();
    const size_t total = bytes + kHeaderBytes;
    void* block = mmap(nullptr, total, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
    const bool mapped = block != MAP_FAILED;
    if (!mapped) block = ::operator new(total, std::align_val_t{kHeaderBytes});
    new (block) BlockHeader{total, mapped};
    return static_cast<char*>(block) + kHeaderBytes;
}

void FreePopulated(void* p, size_t bytes) noexcept {
    if (bytes < kPopulatedBytes) return ::operator delete(p);
    void* block = static_cast<char*>(p) - kHeaderBytes;
    const BlockHeader header = *static_cast<const BlockHeader*>(block);
    if (header.mapped) {
        munmap(block, header.totalBytes);
    } else {
        ::operator delete(block, std::align_val_t{kHeaderBytes});
    }
}

}  // namespace detail

ImageRGBA::ImageRGBA(int width, int height) {
    if (width < 0 || height < 0) {
        throw FormatError("image size " + std::to_string(width) + "x" + std::to_string(height) +
                          " is negative");
    }
    // Pixels first: width * height < 2^62 cannot overflow, the byte count could (2^30 x 2^30
    // pixels are 2^64 bytes, which wrapped to 0 and passed this check before).
    const uint64_t pixels = static_cast<uint64_t>(width) * static_cast<uint64_t>(height);
    if (pixels > kMaxInMemoryBytes / (kChannels * sizeof(float))) {
        throw FormatError("image size " + std::to_string(width) + "x" + std::to_string(height) +
                          " is too large to hold in memory");
    }
    width_ = width;
    height_ = height;
    data_.assign(static_cast<size_t>(pixels * kChannels), 0.0f);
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

ImageRGBA ImageStoragePool::Make(int width, int height) {
    const size_t floats = size_t(std::max(width, 0)) * size_t(std::max(height, 0)) * ImageRGBA::kChannels;
    TexelStorage storage;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        // Most recently recycled first: its pages are the likeliest to be in cache.
        for (size_t k = idle_.size(); k-- > 0;) {
            if (idle_[k].size() != floats) continue;
            storage = std::move(idle_[k]);
            idle_.erase(idle_.begin() + std::ptrdiff_t(k));
            idleBytes_ -= floats * sizeof(float);
            break;
        }
    }
    if (storage.empty()) return ImageRGBA(width, height);  // validates the size, zero-filled
    std::fill(storage.begin(), storage.end(), 0.0f);
    ImageRGBA image;
    image.width_ = width;
    image.height_ = height;
    image.data_ = std::move(storage);
    return image;
}

void ImageStoragePool::Recycle(ImageRGBA&& image) {
    const size_t bytes = image.data_.size() * sizeof(float);
    if (bytes == 0) return;
    TexelStorage storage = std::move(image.data_);
    image.width_ = image.height_ = 0;
    std::lock_guard<std::mutex> lock(mutex_);
    if (idleBytes_ + bytes > maxBytes_) return;  // full: `storage` is freed on return
    idle_.push_back(std::move(storage));
    idleBytes_ += bytes;
}

size_t ImageStoragePool::IdleBytes() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return idleBytes_;
}

ImageStoragePool& ImageStoragePool::ForTiles() {
    static ImageStoragePool pool(size_t{64} << 20);
    return pool;
}

}  // namespace softcam
