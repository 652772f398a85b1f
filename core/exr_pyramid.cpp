// Tiled OpenEXR pyramids (issue 3). See exr_pyramid.h.
//
// OpenEXR's TiledInputPart keeps one frame buffer per file object, so concurrent ReadTile calls
// cannot share one: each call borrows a reader from a small pool (opening another when all are
// busy) and returns it afterwards. A reader that threw is discarded, not reused, because OpenEXR
// gives no guarantee about its state after an error.
#include "core/exr_pyramid.h"

#include <ImfFrameBuffer.h>
#include <ImfMultiPartInputFile.h>
#include <ImfTiledInputPart.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <optional>
#include <vector>

#include "core/error.h"
#include "core/exr_validate.h"
#include "core/image_io.h"

namespace softcam {

namespace {

constexpr float kHalfMax = 65504.0f;
/// Largest decoded (float RGBA) tile accepted (D22): tiles are decoded whole, so a header must
/// not be able to ask for arbitrarily large ones.
constexpr uint64_t kMaxDecodedTileBytes = uint64_t{256} << 20;
/// Idle readers kept for reuse; more are opened while more threads read at once.
constexpr size_t kMaxIdleReaders = 16;

/// One OpenEXR reader of the file: not thread-safe, so used by one ReadTile call at a time.
struct Reader {
    std::unique_ptr<Imf::MultiPartInputFile> file;
    std::unique_ptr<Imf::TiledInputPart> part;
};

class ExrPyramid final : public TileSource {
public:
    explicit ExrPyramid(const std::string& path) : path_(path) {
        if (!exr::HasExrMagic(path)) throw FormatError(path + ": not an OpenEXR file (bad magic number)");
        const exr::File file = exr::ValidateExr(path);  // D22, before OpenEXR sees the file
        const exr::Part& p = file.parts.front();
        if (!p.tiled) throw FormatError(path + ": not a tiled OpenEXR file (scanline images are not pyramids)");
        const std::optional<exr::ChannelPick> pick = exr::PickChannels(p);
        if (pick && pick->yc) {
            throw FormatError(path + ": tiled luminance/chroma (Y, RY, BY) images are not supported as pyramids");
        }
        if (!pick) {
            std::string names;
            for (const exr::Channel& c : p.channels) names += (names.empty() ? "" : ", ") + c.name;
            throw FormatError(path + ": no R, G, B or Y channels to read (channels: " + names + ")");
        }
        pick_ = *pick;
        const uint64_t tileBytes = static_cast<uint64_t>(p.tileWidth) * static_cast<uint64_t>(p.tileHeight) * 16;
        if (tileBytes > kMaxDecodedTileBytes) {
            throw FormatError(path + ": tiles of " + std::to_string(p.tileWidth) + "x" + std::to_string(p.tileHeight) +
                              " texels are too large to decode");
        }

        info_.format = "openexr";
        info_.tileWidth = static_cast<int>(p.tileWidth);
        info_.tileHeight = static_cast<int>(p.tileHeight);
        for (int l = 0; l < p.MipLevels(); ++l) {
            const auto [w, h] = p.LevelSize(l);  // the file's rounding (D5)
            info_.levelWidths.push_back(static_cast<int>(w));
            info_.levelHeights.push_back(static_cast<int>(h));
        }
        info_.metadata = ProbeImage(path);
        // Open one reader now, so that a file OpenEXR refuses fails here rather than on the first tile.
        Release(Open());
    }

    const PyramidInfo& Info() const override { return info_; }

    ImageRGBA ReadTile(const TileKey& key) const override {
        if (!info_.Contains(key)) throw FormatError(path_ + ": no " + key.ToString() + " in the pyramid");
        const int w = info_.TileWidthAt(key), h = info_.TileHeightAt(key);
        ImageRGBA tile = ImageStoragePool::ForTiles().Make(w, h);
        std::unique_ptr<Reader> reader = Acquire();
        try {
            Imf::TiledInputPart& part = *reader->part;
            const int lx = key.level, ly = key.level;  // rip-maps: the diagonal
            const Imath::Box2i box = part.dataWindowForTile(key.x, key.y, lx, ly);
            if (box.max.x - box.min.x + 1 != w || box.max.y - box.min.y + 1 != h) {
                throw FormatError(path_ + ": " + key.ToString() + " has an unexpected size");
            }
            char* base = reinterpret_cast<char*>(tile.Data());
            const size_t xs = 4 * sizeof(float), ys = xs * static_cast<size_t>(w);
            Imf::FrameBuffer fb;
            fb.insert(pick_.r, Imf::Slice::Make(Imf::FLOAT, base, box, xs, ys, 1, 1, 0.0));
            if (!pick_.grey) {
                fb.insert(pick_.g, Imf::Slice::Make(Imf::FLOAT, base + 4, box, xs, ys, 1, 1, 0.0));
                fb.insert(pick_.b, Imf::Slice::Make(Imf::FLOAT, base + 8, box, xs, ys, 1, 1, 0.0));
            }
            // A missing alpha channel is filled with 1 by OpenEXR.
            fb.insert(pick_.a.empty() ? std::string("A") : pick_.a,
                      Imf::Slice::Make(Imf::FLOAT, base + 12, box, xs, ys, 1, 1, 1.0));
            part.setFrameBuffer(fb);
            part.readTile(key.x, key.y, lx, ly);
        } catch (const Error&) {
            throw;  // the reader is dropped with `reader`
        } catch (const std::bad_alloc&) {
            throw FormatError(path_ + ": out of memory while decoding " + key.ToString());
        } catch (const std::exception& e) {
            throw FormatError(path_ + ": " + key.ToString() + " does not decode: " + e.what());
        }
        Release(std::move(reader));
        float* px = tile.Data();
        const size_t n = tile.PixelCount();
        for (size_t i = 0; i < n; ++i, px += 4) {
            if (pick_.grey) px[1] = px[2] = px[0];
            for (int c = 0; c < 4; ++c) {  // D6
                const float v = px[c];
                px[c] = std::isnan(v) ? 0.0f : std::clamp(v, -kHalfMax, kHalfMax);
            }
        }
        return tile;
    }

private:
    std::unique_ptr<Reader> Open() const {
        auto reader = std::make_unique<Reader>();
        try {
            // One thread: each reader decodes one tile at a time; parallelism comes from the
            // callers (the tile cache's loaders, D23).
            reader->file = std::make_unique<Imf::MultiPartInputFile>(path_.c_str(), 1,
                                                                     /*reconstructChunkOffsetTable=*/false);
            reader->part = std::make_unique<Imf::TiledInputPart>(*reader->file, 0);
        } catch (const std::bad_alloc&) {
            throw FormatError(path_ + ": out of memory while opening");
        } catch (const std::exception& e) {
            throw FormatError(path_ + ": " + e.what());
        }
        return reader;
    }

    std::unique_ptr<Reader> Acquire() const {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            if (!idle_.empty()) {
                std::unique_ptr<Reader> r = std::move(idle_.back());
                idle_.pop_back();
                return r;
            }
        }
        return Open();  // outside the lock: opening reads the header and the offset table
    }

    void Release(std::unique_ptr<Reader> reader) const {
        std::lock_guard<std::mutex> lock(mutex_);
        if (idle_.size() < kMaxIdleReaders) idle_.push_back(std::move(reader));
    }

    std::string path_;
    exr::ChannelPick pick_;
    PyramidInfo info_;
    mutable std::mutex mutex_;
    mutable std::vector<std::unique_ptr<Reader>> idle_;
};

/// The first part's structure, or nullopt for a file that is not OpenEXR.
std::optional<exr::Part> FirstPart(const std::string& path) {
    if (!exr::HasExrMagic(path)) return std::nullopt;
    return exr::ValidateExr(path).parts.front();
}

}  // namespace

std::unique_ptr<TileSource> OpenExrPyramid(const std::string& path) { return std::make_unique<ExrPyramid>(path); }

bool IsTiledExr(const std::string& path) {
    const std::optional<exr::Part> p = FirstPart(path);
    return p && p->tiled;
}

bool IsTiledMipmappedExr(const std::string& path) {
    const std::optional<exr::Part> p = FirstPart(path);
    return p && p->tiled && p->levelMode != 0;
}

}  // namespace softcam
