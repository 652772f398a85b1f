// Out-of-core pyramid building (issue 3, D17). See pyramid_builder.h.
#include "core/pyramid_builder.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <ImfChannelList.h>
#include <ImfChromaticities.h>
#include <ImfEnvmapAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>
#include <ImfTileDescription.h>
#include <ImfTiledOutputFile.h>
#include <half.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>
#include <vector>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/signal_guard.h"
#include "core/exr_validate.h"
#include "core/geometry.h"
#include "core/image_io.h"
#include "core/math.h"
#include "core/mip.h"
#include "core/tile_source.h"

namespace softcam {

namespace fs = std::filesystem;

namespace {

/// Output texels per FilterRow call when a row is filtered in parallel; rows narrower than two
/// of these are filtered by one thread. Splitting changes nothing: each texel is independent.
constexpr int kFilterChunk = 2048;

std::string Format(double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.15g", v);  // 15 digits: degrees typed by a user survive
    return buf;
}

// ------------------------------------------------------------------------------------------
// The temporary output file

/// The signal handler's copy of the temporary name (async-signal-safe access only).
char gSignalTemp[4096];
volatile sig_atomic_t gSignalArmed = 0;

extern "C" void RemoveTemporaryAndReraise(int sig) {
    if (gSignalArmed) ::unlink(gSignalTemp);
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}

/// While alive, SIGINT, SIGTERM and SIGHUP remove the temporary file before ending the process.
class SignalGuard {
public:
    explicit SignalGuard(const std::string& temp) : armed_(Arm(temp)), handler_(RemoveTemporaryAndReraise, armed_) {}
    ~SignalGuard() { gSignalArmed = 0; }
    SignalGuard(const SignalGuard&) = delete;
    SignalGuard& operator=(const SignalGuard&) = delete;

private:
    static bool Arm(const std::string& temp) {
        if (temp.size() >= sizeof gSignalTemp) return false;
        std::memcpy(gSignalTemp, temp.c_str(), temp.size() + 1);
        gSignalArmed = 1;
        return true;
    }
    bool armed_;
    ScopedSignalHandler handler_;
};


/// Sets OpenEXR's global thread count for the duration of a build.
class ExrThreadCount {
public:
    explicit ExrThreadCount(int threads) : previous_(Imf::globalThreadCount()) { Imf::setGlobalThreadCount(threads); }
    ~ExrThreadCount() { Imf::setGlobalThreadCount(previous_); }
    ExrThreadCount(const ExrThreadCount&) = delete;
    ExrThreadCount& operator=(const ExrThreadCount&) = delete;

private:
    int previous_;
};

// ------------------------------------------------------------------------------------------
// The level cascade

/// One pyramid level while it is being built.
struct Level {
    int index = 0;
    int width = 0;
    int height = 0;
    int tilesX = 0;
    int tilesY = 0;

    // Levels >= 1: the area filter from the level above (index - 1), and the three most recent
    // rows of that level (row r in ring[r % 3]), which is all a footprint ever spans.
    std::vector<AxisFootprint> fy;
    std::vector<std::vector<AxisFootprint>> fxChunks;  // the x footprints, split for threads
    std::vector<int> chunkStart;                       // first output texel of each chunk
    std::array<std::vector<float>, 3> ring;
    int nextRow = 0;           // next row of this level to compute
    std::vector<float> row;    // the row being computed (float RGBA)

    // The band: one row of tiles in the file's pixel type, channel-interleaved.
    std::vector<unsigned char> band;
    int bandStart = 0;
    int bandRows = 0;
};

class Builder {
public:
    Builder(Imf::TiledOutputFile& out, int width, int height, int tileSize, int channels, bool halfFloat,
            const BuildProgressCallback& progress)
        : out_(out), tileSize_(tileSize), channels_(channels), halfFloat_(halfFloat), progress_(progress) {
        const int count = PyramidInfo::FullChainLength(width, height);
        const std::vector<int> widths = PyramidInfo::FloorChain(width, count);
        const std::vector<int> heights = PyramidInfo::FloorChain(height, count);
        levels_.resize(static_cast<size_t>(count));
        const size_t valueBytes = halfFloat ? sizeof(half) : sizeof(float);
        for (int l = 0; l < count; ++l) {
            Level& lv = levels_[static_cast<size_t>(l)];
            lv.index = l;
            lv.width = widths[static_cast<size_t>(l)];
            lv.height = heights[static_cast<size_t>(l)];
            // The floor chain is OpenEXR's ROUND_DOWN chain (D5); check that the file agrees.
            if (out.levelWidth(l) != lv.width || out.levelHeight(l) != lv.height) {
                throw FormatError("OpenEXR's level " + std::to_string(l) + " size disagrees with the floor chain");
            }
            lv.tilesX = (lv.width + tileSize - 1) / tileSize;
            lv.tilesY = (lv.height + tileSize - 1) / tileSize;
            tilesTotal_ += static_cast<int64_t>(lv.tilesX) * lv.tilesY;
            lv.band.assign(static_cast<size_t>(std::min(tileSize, lv.height)) * static_cast<size_t>(lv.width) *
                               static_cast<size_t>(channels) * valueBytes,
                           0);
            bufferBytes_ += lv.band.size();
            if (l > 0) {
                const Level& up = levels_[static_cast<size_t>(l - 1)];
                lv.fy = AreaFootprints(up.height, lv.height);
                const std::vector<AxisFootprint> fx = AreaFootprints(up.width, lv.width);
                const int chunks = lv.width >= 2 * kFilterChunk ? (lv.width + kFilterChunk - 1) / kFilterChunk : 1;
                for (int c = 0; c < chunks; ++c) {
                    const int b = c * lv.width / chunks, e = (c + 1) * lv.width / chunks;
                    lv.chunkStart.push_back(b);
                    lv.fxChunks.emplace_back(fx.begin() + b, fx.begin() + e);
                }
                for (std::vector<float>& r : lv.ring) r.assign(static_cast<size_t>(up.width) * 4, 0.0f);
                lv.row.assign(static_cast<size_t>(lv.width) * 4, 0.0f);
                bufferBytes_ += 3 * static_cast<uint64_t>(up.width) * 16 + static_cast<uint64_t>(lv.width) * 16 +
                                fx.size() * sizeof(AxisFootprint) + lv.fy.size() * sizeof(AxisFootprint);
            }
        }
        progressState_.rowsTotal = height;
        progressState_.tilesTotal = tilesTotal_;
    }

    int LevelCount() const { return static_cast<int>(levels_.size()); }
    int64_t TilesTotal() const { return tilesTotal_; }
    int64_t TilesWritten() const { return tilesWritten_; }
    uint64_t BufferBytes() const { return bufferBytes_; }

    /// Feeds the next level-0 row (float RGBA, linear premultiplied, sanitised).
    void AddInputRow(int y, const float* row) {
        Push(0, y, row);
        progressState_.rowsRead = y + 1;
        if (progress_ && ((y + 1) % tileSize_ == 0 || y + 1 == levels_[0].height)) {
            progressState_.tilesWritten = tilesWritten_;
            progress_(progressState_);
        }
    }

private:
    /// Row y of level l is complete: store it in the band and feed the next level.
    void Push(int l, int y, const float* row) {
        Level& lv = levels_[static_cast<size_t>(l)];
        StoreInBand(lv, y, row);
        if (l + 1 >= LevelCount()) return;
        Level& down = levels_[static_cast<size_t>(l + 1)];
        std::copy(row, row + static_cast<size_t>(lv.width) * 4, down.ring[static_cast<size_t>(y % 3)].begin());
        while (down.nextRow < down.height) {
            const AxisFootprint& vy = down.fy[static_cast<size_t>(down.nextRow)];
            if (vy.first + vy.count - 1 > y) break;
            const float* rows[3] = {nullptr, nullptr, nullptr};
            for (int j = 0; j < vy.count; ++j) rows[j] = down.ring[static_cast<size_t>((vy.first + j) % 3)].data();
            const int chunks = static_cast<int>(down.fxChunks.size());
            auto filter = [&](int c) {
                FilterRow(rows, vy, down.fxChunks[static_cast<size_t>(c)],
                          down.row.data() + 4 * static_cast<size_t>(down.chunkStart[static_cast<size_t>(c)]));
            };
            if (chunks == 1) {
                filter(0);
            } else {
                tbb::parallel_for(0, chunks, filter);
            }
            const int computed = down.nextRow++;
            Push(l + 1, computed, down.row.data());
        }
    }

    void StoreInBand(Level& lv, int y, const float* row) {
        if (lv.bandRows == 0) lv.bandStart = y;
        const size_t n = static_cast<size_t>(lv.width);
        const size_t rowValues = n * static_cast<size_t>(channels_);
        if (halfFloat_) {
            half* dst = reinterpret_cast<half*>(lv.band.data()) + static_cast<size_t>(lv.bandRows) * rowValues;
            for (size_t x = 0; x < n; ++x) {
                for (int c = 0; c < channels_; ++c) dst[x * static_cast<size_t>(channels_) + static_cast<size_t>(c)] = half(row[4 * x + static_cast<size_t>(c)]);
            }
        } else {
            float* dst = reinterpret_cast<float*>(lv.band.data()) + static_cast<size_t>(lv.bandRows) * rowValues;
            for (size_t x = 0; x < n; ++x) {
                for (int c = 0; c < channels_; ++c) dst[x * static_cast<size_t>(channels_) + static_cast<size_t>(c)] = row[4 * x + static_cast<size_t>(c)];
            }
        }
        ++lv.bandRows;
        if (lv.bandRows == tileSize_ || y + 1 == lv.height) WriteBand(lv);
    }

    void WriteBand(Level& lv) {
        const Imf::PixelType type = halfFloat_ ? Imf::HALF : Imf::FLOAT;
        const size_t valueBytes = halfFloat_ ? sizeof(half) : sizeof(float);
        const size_t xs = valueBytes * static_cast<size_t>(channels_), ys = xs * static_cast<size_t>(lv.width);
        const Imath::Box2i box(Imath::V2i(0, lv.bandStart), Imath::V2i(lv.width - 1, lv.bandStart + lv.bandRows - 1));
        static const char* const kNames[] = {"R", "G", "B", "A"};
        Imf::FrameBuffer fb;
        char* base = reinterpret_cast<char*>(lv.band.data());
        for (int c = 0; c < channels_; ++c) {
            fb.insert(kNames[c], Imf::Slice::Make(type, base + valueBytes * static_cast<size_t>(c), box, xs, ys));
        }
        out_.setFrameBuffer(fb);
        const int ty = lv.bandStart / tileSize_;
        // All tiles of the band at once: OpenEXR compresses them on its thread pool.
        out_.writeTiles(0, lv.tilesX - 1, ty, ty, lv.index, lv.index);
        tilesWritten_ += lv.tilesX;
        lv.bandRows = 0;
    }

    Imf::TiledOutputFile& out_;
    int tileSize_;
    int channels_;
    bool halfFloat_;
    const BuildProgressCallback& progress_;
    std::vector<Level> levels_;
    int64_t tilesTotal_ = 0;
    int64_t tilesWritten_ = 0;
    uint64_t bufferBytes_ = 0;
    BuildProgress progressState_;
};

Imf::Compression ToImf(int c) { return static_cast<Imf::Compression>(c); }

}  // namespace

std::optional<int> ParseExrCompression(const std::string& name) {
    static const std::pair<const char*, Imf::Compression> kNames[] = {
        {"none", Imf::NO_COMPRESSION},  {"rle", Imf::RLE_COMPRESSION},   {"zips", Imf::ZIPS_COMPRESSION},
        {"zip", Imf::ZIP_COMPRESSION},  {"piz", Imf::PIZ_COMPRESSION},   {"pxr24", Imf::PXR24_COMPRESSION},
        {"b44", Imf::B44_COMPRESSION},  {"b44a", Imf::B44A_COMPRESSION}, {"dwaa", Imf::DWAA_COMPRESSION},
        {"dwab", Imf::DWAB_COMPRESSION}};
    for (const auto& [n, c] : kNames) {
        if (name == n) return static_cast<int>(c);
    }
    return std::nullopt;
}

std::map<std::string, std::string> MappingAttributes(const InputMapping& m, bool* openExrLatLong) {
    *openExrLatLong = false;
    std::map<std::string, std::string> a;
    const auto degrees = [](double radians) { return Format(radians / kDegrees); };
    if (m.projection == Projection::Spherical) {
        const InputMapping latLong = InputMapping::OpenExrLatLong(m.width, m.height);
        if (m.thetaLeft == latLong.thetaLeft && m.thetaRight == latLong.thetaRight && m.top == latLong.top &&
            m.bottom == latLong.bottom) {
            // D12: OpenEXR's own convention, which softcam's extents cannot express (its
            // longitude runs from +pi down to -pi): readers take it from `envmap`.
            *openExrLatLong = true;
            return a;
        }
    }
    if (m.projection != Projection::Planar && !(m.thetaRight > m.thetaLeft)) {
        throw UsageError("cannot record a mapping whose longitude decreases to the right: " + m.ToString());
    }
    a["softcam:projection"] = ToString(m.projection);
    switch (m.projection) {
        case Projection::Spherical:
            a["softcam:theta_min"] = degrees(m.thetaLeft);
            a["softcam:theta_max"] = degrees(m.thetaRight);
            a["softcam:phi_min"] = degrees(m.bottom);
            a["softcam:phi_max"] = degrees(m.top);
            break;
        case Projection::Cylindrical:
            a["softcam:theta_min"] = degrees(m.thetaLeft);
            a["softcam:theta_max"] = degrees(m.thetaRight);
            a["softcam:phi_min"] = degrees(dmath::Atan(m.bottom));
            a["softcam:phi_max"] = degrees(dmath::Atan(m.top));
            break;
        case Projection::Planar:
            a["softcam:hfov"] = degrees(2.0 * dmath::Atan(0.5 * m.width / m.focal));
            a["softcam:cx"] = Format(m.cx);
            a["softcam:cy"] = Format(m.cy);
            break;
    }
    return a;
}

BuildResult BuildExrPyramid(const std::string& input, const std::string& output, const BuildOptions& options,
                            const BuildProgressCallback& progress) {
    const auto start = std::chrono::steady_clock::now();
    // Everything the caller typed first, before any file is touched.
    if (options.tileSize < 16 || options.tileSize > 4096) {
        throw UsageError("--tile-size must be between 16 and 4096, not " + std::to_string(options.tileSize));
    }
    const std::optional<int> compression = ParseExrCompression(options.compression);
    if (!compression) {
        throw UsageError("--compression must be none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa or dwab, not '" +
                         options.compression + "'");
    }
    if (options.threads < 0 || options.threads > 1024) throw UsageError("--threads must be between 0 and 1024");
    for (const auto& [name, value] : options.attributes) {
        if (name.empty()) throw UsageError("empty attribute name");
    }
    RefuseToOverwriteInputs(output, {input});

    std::unique_ptr<RowReader> reader = OpenRowReader(input);
    const ImageInfo& info = reader->Info();
    const int width = info.width, height = info.height;
    if (options.mapping && (options.mapping->width != width || options.mapping->height != height)) {
        throw UsageError("the mapping is for a " + std::to_string(options.mapping->width) + "x" +
                         std::to_string(options.mapping->height) + " image, but " + input + " is " +
                         std::to_string(width) + "x" + std::to_string(height));
    }
    const bool alpha = options.writeAlpha.value_or(info.hasAlpha);
    const int channels = alpha ? 4 : 3;

    // The header.
    Imf::Header header(width, height);
    header.compression() = ToImf(*compression);
    header.lineOrder() = Imf::RANDOM_Y;  // D17: tiles go out as their bands complete
    header.setTileDescription(
        Imf::TileDescription(static_cast<unsigned>(options.tileSize), static_cast<unsigned>(options.tileSize),
                             Imf::MIPMAP_LEVELS, Imf::ROUND_DOWN));
    const Imf::PixelType type = options.halfFloat ? Imf::HALF : Imf::FLOAT;
    static const char* const kNames[] = {"R", "G", "B", "A"};
    for (int c = 0; c < channels; ++c) header.channels().insert(kNames[c], Imf::Channel(type));
    const color::Chromaticities cc =
        options.chromaticities.value_or(info.chromaticities.value_or(color::Rec709()));
    Imf::addChromaticities(header, Imf::Chromaticities(
                                       Imath::V2f(static_cast<float>(cc.redX), static_cast<float>(cc.redY)),
                                       Imath::V2f(static_cast<float>(cc.greenX), static_cast<float>(cc.greenY)),
                                       Imath::V2f(static_cast<float>(cc.blueX), static_cast<float>(cc.blueY)),
                                       Imath::V2f(static_cast<float>(cc.whiteX), static_cast<float>(cc.whiteY))));
    std::map<std::string, std::string> attributes = options.attributes;
    if (!attributes.count("softcam:exposure")) attributes["softcam:exposure"] = "0";
    if (options.mapping) {
        bool latLong = false;
        for (auto& [k, v] : MappingAttributes(*options.mapping, &latLong)) attributes[k] = v;
        if (latLong) Imf::addEnvmap(header, Imf::ENVMAP_LATLONG);
    }
    if (options.pose) attributes["softcam:pose"] = *options.pose;
    for (const auto& [name, value] : attributes) header.insert(name, Imf::StringAttribute(value));

    const int threads =
        options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    BuildResult result;
    result.width = width;
    result.height = height;
    result.channels = channels;

    AtomicFile temp(output);
    std::optional<SignalGuard> signals;
    if (options.removeTemporaryOnSignal) signals.emplace(temp.TempPath());
    {
        ExrThreadCount exrThreads(threads);
        tbb::task_arena arena(threads);
        arena.execute([&] {
            try {
                Imf::TiledOutputFile out(temp.TempPath().c_str(), header, threads);
                Builder builder(out, width, height, options.tileSize, channels, options.halfFloat, progress);
                result.peakBufferBytes = builder.BufferBytes() + reader->BufferBytes();
                for (int y = 0; y < height; ++y) builder.AddInputRow(y, reader->NextRow());
                if (builder.TilesWritten() != builder.TilesTotal()) {
                    throw FormatError(output + ": internal error: " + std::to_string(builder.TilesWritten()) + " of " +
                                      std::to_string(builder.TilesTotal()) + " tiles written");
                }
                result.levels = builder.LevelCount();
                result.tiles = builder.TilesTotal();
            } catch (const Error&) {
                throw;
            } catch (const std::bad_alloc&) {
                throw IoError(output + ": out of memory while building the pyramid");
            } catch (const std::exception& e) {
                throw IoError(output + ": cannot write OpenEXR: " + e.what());
            }
        });
    }
    // OpenEXR's destructor writes the tile offset table and swallows its errors: check that the
    // file is complete before it replaces anything (D22's validator reads every chunk header).
    try {
        exr::ValidateExr(temp.TempPath());
    } catch (const Error& e) {
        throw IoError(output + ": the written file is incomplete (" + e.what() + ")");
    }
    temp.Commit();
    result.sanitizedCount = reader->SanitizedCount();
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

}  // namespace softcam
