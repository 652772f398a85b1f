// Deep Zoom (DZI) writer and reader (issue 3, D5, D17, D18, D22). See dzi.h.
//
// Building is one pass over the input, top to bottom, in a oneTBB pipeline of three stages:
//  1. serial: read a few input rows, push them down the level cascade (each level keeps its four
//     most recent float rows and computes a row of the next coarser level with FilterRow as soon
//     as that row's footprint is complete), bake every level's rows to 8 bits into that level's
//     band of one tile row (plus overlap), and hand full bands on;
//  2. parallel: encode and write every tile of those bands (JPEG encoding is the bulk of the work);
//  3. serial: recycle the band buffers, report progress.
// A few bands are in flight at a time, so memory is O(width x tile height) (D17). Every texel is
// computed in the serial stage in a fixed order and every tile is encoded on its own, so the
// output does not depend on the thread count (D1).
//
// Input is read with RowReader (core/image_io.h); 8-bit sRGB JPEG input with libjpeg directly,
// which decodes exactly as ReadImage does (same library, same defaults, same sRGB table) but many
// rows per call and hands over the code values, so the finest level needs no bake. JPEG tiles are
// encoded with libjpeg directly, PNG tiles through OpenImageIO. The reader decodes tiles with
// ReadImage.
#include "core/dzi.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

// jpeglib.h needs size_t and FILE declared before it.
#include <csetjmp>
#include <cstddef>
#include <cstdio>
#include <jpeglib.h>
#include <jerror.h>

#include <ImfRgba.h>
#include <ImfRgbaFile.h>
#include <OpenImageIO/imageio.h>
#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <thread>
#include <utility>
#include <vector>

#include "core/atomic_file.h"
#include "core/color.h"
#include "core/disk_cache.h"
#include "core/http_client.h"
#include "core/error.h"
#include "core/signal_guard.h"
#include "core/mip.h"
#include "core/patterns.h"
#include "core/pyramid_builder.h"

namespace softcam {

namespace fs = std::filesystem;

namespace {

constexpr int kMaxTileSize = 8192;
constexpr int kMaxOverlap = 1024;
/// Largest DZI side the reader accepts: PyramidInfo sizes are int, and 2^30 keeps every tile
/// coordinate product in range.
constexpr int64_t kMaxDziSide = int64_t{1} << 30;
/// The builder's band buffers may not exceed this (D17: below 1 GiB for 65536-texel-wide inputs).
constexpr uint64_t kMaxBandBytes = uint64_t{1} << 30;
/// Bands in flight between the stages of the pipeline.
constexpr size_t kTokens = 3;
constexpr size_t kMaxDziXmlBytes = 64 << 10;
constexpr size_t kMaxSidecarBytes = 1 << 20;
constexpr const char* kDziNamespace2008 = "http://schemas.microsoft.com/deepzoom/2008";
constexpr const char* kDziNamespace2009 = "http://schemas.microsoft.com/deepzoom/2009";
constexpr const char* kSidecarSuffix = ".softcam.json";

std::string Upper(std::string s) {
    for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    return s;
}

std::string Lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// ------------------------------------------------------------------------------------------
// The bake (D18): linear -> 8-bit sRGB code values

/// round(SrgbEncode(x) * 255) for linear x, as 255 thresholds: the code of x is the number of
/// thresholds t_k = SrgbDecode((k - 0.5) / 255) with t_k <= x (clip below 0 and above 1 included).
/// A 4096-bucket table gives the code at each bucket's start, so a lookup is one or two
/// comparisons instead of a pow().
class Srgb8Encoder {
public:
    Srgb8Encoder() {
        for (int k = 1; k <= 255; ++k) thresholds_[static_cast<size_t>(k)] = color::SrgbDecode((k - 0.5) / 255.0);
        thresholds_[0] = -std::numeric_limits<double>::infinity();
        thresholds_[256] = std::numeric_limits<double>::infinity();
        int code = 0;
        for (int b = 0; b < kBuckets; ++b) {
            const double x = static_cast<double>(b) / kBuckets;
            while (code < 255 && thresholds_[static_cast<size_t>(code) + 1] <= x) ++code;
            bucketCode_[static_cast<size_t>(b)] = static_cast<uint8_t>(code);
        }
    }
    uint8_t Encode(double x) const {
        if (!(x > 0.0)) return 0;  // negatives, zero and NaN
        if (x >= 1.0) return 255;
        int code = bucketCode_[static_cast<size_t>(x * kBuckets)];
        while (thresholds_[static_cast<size_t>(code) + 1] <= x) ++code;
        return static_cast<uint8_t>(code);
    }

private:
    static constexpr int kBuckets = 4096;
    std::array<double, 257> thresholds_{};
    std::array<uint8_t, kBuckets> bucketCode_{};
};

const Srgb8Encoder& Encoder() {
    static const Srgb8Encoder encoder;
    return encoder;
}

/// 8-bit sRGB code -> linear float, as ReadImage's decode table (core/image_io.cpp) makes it.
const float* Srgb8Table() {
    static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i) t[static_cast<size_t>(i)] = static_cast<float>(color::SrgbDecode(i / 255.0));
        return t;
    }();
    return table.data();
}

/// Bakes one row of premultiplied linear RGBA to `channels` (3 or 4) 8-bit values per texel.
/// 4: un-premultiplied colour and alpha (alpha 0 -> all 0). 3: the premultiplied colour, i.e.
/// composited over black (JPEG has no alpha).
void BakeRow(const float* in, int width, int channels, double scale, uint8_t* out) {
    const Srgb8Encoder& enc = Encoder();
    if (channels == 4) {
        for (int x = 0; x < width; ++x, in += 4, out += 4) {
            const double a = in[3];
            if (!(a > 0.0)) {
                out[0] = out[1] = out[2] = out[3] = 0;
                continue;
            }
            for (int c = 0; c < 3; ++c) out[c] = enc.Encode(static_cast<double>(in[c]) / a * scale);
            out[3] = static_cast<uint8_t>(std::min(a, 1.0) * 255.0 + 0.5);
        }
    } else {
        for (int x = 0; x < width; ++x, in += 4, out += 3) {
            for (int c = 0; c < 3; ++c) out[c] = enc.Encode(static_cast<double>(in[c]) * scale);
        }
    }
}

// ------------------------------------------------------------------------------------------
// The input, top to bottom

/// Delivers the input's rows in order as linear premultiplied sanitised float RGBA (what
/// ReadImage would hold) and, for 8-bit sRGB JPEG input, also the row's RGB code values: at bake
/// scale 1 they are exactly what BakeRow would make of the float row, so the finest level needs
/// no bake.
class RowSource {
public:
    virtual ~RowSource() = default;
    int Width() const { return width_; }
    int Height() const { return height_; }
    /// The next row (Width() texels), valid until the next call; *codes gets the row's RGB code
    /// values, or nullptr when the source has none.
    virtual const float* NextRow(const uint8_t** codes) = 0;
    virtual uint64_t BufferBytes() const = 0;
    virtual uint64_t SanitizedCount() const = 0;

protected:
    int width_ = 0;
    int height_ = 0;
};

/// Everything: the project's RowReader (core/image_io.h), the same decoding as ReadImage.
class ReaderRowSource final : public RowSource {
public:
    explicit ReaderRowSource(std::unique_ptr<RowReader> reader) : reader_(std::move(reader)) {
        width_ = reader_->Info().width;
        height_ = reader_->Info().height;
    }
    const float* NextRow(const uint8_t** codes) override {
        *codes = nullptr;
        return reader_->NextRow();
    }
    uint64_t BufferBytes() const override { return reader_->BufferBytes(); }
    uint64_t SanitizedCount() const override { return reader_->SanitizedCount(); }

private:
    std::unique_ptr<RowReader> reader_;
};

// --- JPEG through libjpeg: many rows per call, and the code values for free

/// libjpeg's error manager: errors, and warnings about corrupt data (which libjpeg would patch
/// over with grey), jump back to the caller with the message.
struct JpegError {
    jpeg_error_mgr manager;
    std::jmp_buf jump;
    char message[JMSG_LENGTH_MAX];
};

extern "C" void JpegErrorExit(j_common_ptr cinfo) {
    auto* e = reinterpret_cast<JpegError*>(cinfo->err);
    (*cinfo->err->format_message)(cinfo, e->message);
    std::longjmp(e->jump, 1);
}

extern "C" void JpegEmitMessage(j_common_ptr cinfo, int level) {
    // level < 0: a warning, i.e. corrupt or truncated data: refuse (D22), except stray bytes
    // between markers, which lose nothing.
    if (level < 0 && cinfo->err->msg_code != JWRN_EXTRANEOUS_DATA) JpegErrorExit(cinfo);
}

void InitJpegError(JpegError* e) {
    jpeg_std_error(&e->manager);
    e->manager.error_exit = JpegErrorExit;
    e->manager.emit_message = JpegEmitMessage;
    e->message[0] = '\0';
}

// The libjpeg calls live in these small functions, each with its own setjmp and nothing with a
// destructor on its frame, so that a longjmp never skips C++ cleanup.
bool JpegOpen(jpeg_decompress_struct* cinfo, JpegError* err, FILE* file) {
    if (setjmp(err->jump)) return false;
    jpeg_create_decompress(cinfo);
    // A progressive file's whole coefficient image is buffered: refuse more than this with a
    // clean error from libjpeg's memory manager (D22) instead of exhausting memory.
    cinfo->mem->max_memory_to_use = 1L << 30;
    jpeg_stdio_src(cinfo, file);
    jpeg_read_header(cinfo, TRUE);
    return true;
}

bool JpegStart(jpeg_decompress_struct* cinfo, JpegError* err) {
    if (setjmp(err->jump)) return false;
    jpeg_start_decompress(cinfo);
    return true;
}

bool JpegReadRows(jpeg_decompress_struct* cinfo, JpegError* err, JSAMPROW* rows, int count) {
    if (setjmp(err->jump)) return false;
    for (int done = 0; done < count;) {
        const JDIMENSION n = jpeg_read_scanlines(cinfo, rows + done, static_cast<JDIMENSION>(count - done));
        if (n == 0) {
            std::snprintf(err->message, sizeof err->message, "the decoder returned no rows");
            return false;
        }
        done += static_cast<int>(n);
    }
    return true;
}

/// 8-bit sRGB JPEG (RGB or grey; not CMYK). Decodes like ReadImage (OpenImageIO uses the same
/// libjpeg with its defaults: islow IDCT, fancy upsampling; then the same sRGB table), which the
/// tests check, but 32 rows per call.
class JpegRowSource final : public RowSource {
public:
    /// nullptr when libjpeg cannot deliver RGB or grey (CMYK, YCCK): RowReader handles those.
    /// Throws FormatError when the file is not a JPEG of `width` x `height`.
    static std::unique_ptr<JpegRowSource> Open(const std::string& path, int width, int height) {
        auto source = std::unique_ptr<JpegRowSource>(new JpegRowSource(path));
        if (!source->Start(width, height)) return nullptr;
        return source;
    }
    ~JpegRowSource() override {
        if (created_) jpeg_destroy_decompress(&cinfo_);
        if (file_) std::fclose(file_);
    }
    JpegRowSource(const JpegRowSource&) = delete;
    JpegRowSource& operator=(const JpegRowSource&) = delete;

    uint64_t BufferBytes() const override {
        return decoded_.size() + codes_.size() + linear_.size() * sizeof(float) + coefficientBytes_;
    }
    uint64_t SanitizedCount() const override { return 0; }  // 8-bit data is always in range

    const float* NextRow(const uint8_t** codes) override {
        if (next_ >= blockEnd_) Decode();
        const size_t i = static_cast<size_t>(next_++ - blockStart_);
        const size_t w = static_cast<size_t>(width_);
        *codes = codes_.data() + i * w * 3;
        return linear_.data() + i * w * 4;
    }

private:
    static constexpr int kBlockRows = 32;
    explicit JpegRowSource(std::string path) : path_(std::move(path)) { InitJpegError(&error_); }

    bool Start(int width, int height) {
        file_ = std::fopen(path_.c_str(), "rb");
        if (!file_) throw IoError(path_ + ": cannot open: " + std::strerror(errno));
        cinfo_.err = &error_.manager;
        created_ = true;
        if (!JpegOpen(&cinfo_, &error_, file_))
            throw FormatError(path_ + ": cannot read the JPEG header: " + error_.message);
        if (static_cast<int64_t>(cinfo_.image_width) != width || static_cast<int64_t>(cinfo_.image_height) != height) {
            throw FormatError(path_ + ": the JPEG is " + std::to_string(cinfo_.image_width) + "x" +
                              std::to_string(cinfo_.image_height) + ", expected " + std::to_string(width) + "x" +
                              std::to_string(height));
        }
        if (cinfo_.jpeg_color_space == JCS_GRAYSCALE) {
            cinfo_.out_color_space = JCS_GRAYSCALE;
        } else if (cinfo_.jpeg_color_space == JCS_YCbCr || cinfo_.jpeg_color_space == JCS_RGB) {
            cinfo_.out_color_space = JCS_RGB;
        } else {
            return false;
        }
        if (cinfo_.progressive_mode) {
            for (int c = 0; c < cinfo_.num_components; ++c) {  // 2 bytes per DCT coefficient
                const jpeg_component_info& ci = cinfo_.comp_info[c];
                coefficientBytes_ += uint64_t{128} * (ci.width_in_blocks + 1) * (ci.height_in_blocks + 1);
            }
        }
        if (!JpegStart(&cinfo_, &error_)) throw FormatError(path_ + ": cannot decode JPEG: " + error_.message);
        width_ = static_cast<int>(cinfo_.output_width);
        height_ = static_cast<int>(cinfo_.output_height);
        components_ = cinfo_.output_components;
        if (components_ != 1 && components_ != 3) throw FormatError(path_ + ": unexpected JPEG component count");
        const size_t w = static_cast<size_t>(width_);
        decoded_.resize(w * static_cast<size_t>(components_) * kBlockRows);
        codes_.resize(w * 3 * kBlockRows);  // as large as decoded_ for RGB: they swap
        linear_.resize(w * 4 * kBlockRows);
        return true;
    }

    void Decode() {
        if (next_ >= height_) throw UsageError(path_ + ": read past the last row");
        const int rows = std::min(kBlockRows, height_ - next_);
        const size_t rowBytes = static_cast<size_t>(width_) * static_cast<size_t>(components_);
        JSAMPROW pointers[kBlockRows];
        for (int i = 0; i < rows; ++i) pointers[i] = decoded_.data() + rowBytes * static_cast<size_t>(i);
        if (!JpegReadRows(&cinfo_, &error_, pointers, rows))
            throw FormatError(path_ + ": cannot decode JPEG: " + error_.message);
        const size_t n = static_cast<size_t>(width_) * static_cast<size_t>(rows);
        if (components_ == 1) {  // grey -> RGB codes
            for (size_t i = 0; i < n; ++i) codes_[3 * i] = codes_[3 * i + 1] = codes_[3 * i + 2] = decoded_[i];
        } else {
            codes_.swap(decoded_);  // the decoded rows are the codes (no copy)
        }
        const uint8_t* c = codes_.data();
        float* out = linear_.data();
        const float* table = Srgb8Table();
        for (size_t i = 0; i < n; ++i, c += 3, out += 4) {
            out[0] = table[c[0]];
            out[1] = table[c[1]];
            out[2] = table[c[2]];
            out[3] = 1.0f;
        }
        blockStart_ = next_;
        blockEnd_ = next_ + rows;
    }

    std::string path_;
    FILE* file_ = nullptr;
    jpeg_decompress_struct cinfo_{};
    JpegError error_{};
    bool created_ = false;
    int components_ = 3;
    uint64_t coefficientBytes_ = 0;
    int next_ = 0, blockStart_ = 0, blockEnd_ = 0;
    std::vector<uint8_t> decoded_;  ///< libjpeg's output rows
    std::vector<uint8_t> codes_;    ///< RGB code values of the block
    std::vector<float> linear_;     ///< the block as float RGBA
};

/// `procedural:WxH` (core/patterns.h): PanoramaTexel's rows, computed as they are read, so that a
/// gigapixel DZI needs no gigapixel file first (issue 8's streaming benchmarks).
class ProceduralRowSource final : public RowSource {
public:
    explicit ProceduralRowSource(const patterns::ProceduralSize& size) : row_(size_t(size.width) * 4) {
        width_ = int(size.width);
        height_ = int(size.height);
    }
    const float* NextRow(const uint8_t** codes) override {
        *codes = nullptr;
        const int64_t y = next_++;
        // Each texel is a pure function of its position: any split gives the same row.
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, width_, 4096), [&](const tbb::blocked_range<int64_t>& r) {
            for (int64_t x = r.begin(); x < r.end(); ++x) patterns::PanoramaTexel(width_, height_, x, y, &row_[size_t(x) * 4]);
        });
        return row_.data();
    }
    uint64_t BufferBytes() const override { return row_.size() * sizeof(float); }
    uint64_t SanitizedCount() const override { return 0; }

private:
    std::vector<float> row_;
    int64_t next_ = 0;
};

}  // namespace

ImageInfo ProbeDziInput(const std::string& input) {
    const std::optional<patterns::ProceduralSize> size = patterns::ParseProceduralInput(input);
    if (!size) return ProbeImage(input);
    if (size->width > kMaxDziSide || size->height > kMaxDziSide) throw FormatError(input + ": unsupported size for a DZI pyramid");
    // PanoramaTexel's linear RGB, a full sphere.
    ImageInfo info;
    info.path = input;
    info.format = "procedural";
    info.width = int(size->width);
    info.height = int(size->height);
    info.channels = 3;
    info.pixelType = "float";
    info.colorSpace = "linear";
    info.attributes["softcam:projection"] = "spherical";
    return info;
}

namespace {

std::unique_ptr<RowSource> OpenRowSource(const std::string& path, const ImageInfo& info) {
    if (const auto size = patterns::ParseProceduralInput(path)) return std::make_unique<ProceduralRowSource>(*size);
    if (info.format == "jpeg" && info.srgbEncoded) {
        if (auto s = JpegRowSource::Open(path, info.width, info.height)) return s;
    }
    return std::make_unique<ReaderRowSource>(OpenRowReader(path));
}
// ------------------------------------------------------------------------------------------
// Tile encoding

bool JpegEncode(jpeg_compress_struct* cinfo, JpegError* err, const uint8_t* pixels, int width, int height,
                size_t stride, int quality, unsigned char** out, unsigned long* size) {
    if (setjmp(err->jump)) return false;
    jpeg_create_compress(cinfo);
    jpeg_mem_dest(cinfo, out, size);
    cinfo->image_width = static_cast<JDIMENSION>(width);
    cinfo->image_height = static_cast<JDIMENSION>(height);
    cinfo->input_components = 3;
    cinfo->in_color_space = JCS_RGB;
    jpeg_set_defaults(cinfo);
    jpeg_set_quality(cinfo, quality, TRUE);
    if (quality >= 90) {
        // vips's "auto" subsampling: chroma at full resolution from quality 90 up.
        for (int c = 0; c < cinfo->num_components; ++c) {
            cinfo->comp_info[c].h_samp_factor = 1;
            cinfo->comp_info[c].v_samp_factor = 1;
        }
    }
    jpeg_start_compress(cinfo, TRUE);
    JSAMPROW rows[64];
    while (cinfo->next_scanline < cinfo->image_height) {
        const int y = static_cast<int>(cinfo->next_scanline);
        const int n = std::min(64, height - y);
        for (int i = 0; i < n; ++i) rows[i] = const_cast<JSAMPROW>(pixels + stride * static_cast<size_t>(y + i));
        jpeg_write_scanlines(cinfo, rows, static_cast<JDIMENSION>(n));
    }
    jpeg_finish_compress(cinfo);
    return true;
}

/// Writes `size` bytes to a new file; throws IoError naming it.
void WriteWholeFile(const std::string& path, const unsigned char* data, size_t size) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
    if (fd < 0) throw IoError(path + ": cannot create: " + std::strerror(errno));
    size_t done = 0;
    while (done < size) {
        const ssize_t n = ::write(fd, data + done, size - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            const int e = errno;
            ::close(fd);
            throw IoError(path + ": cannot write: " + std::strerror(e));
        }
        done += static_cast<size_t>(n);
    }
    if (::close(fd) != 0) throw IoError(path + ": cannot write: " + std::strerror(errno));
}

/// Encodes and writes a JPEG tile; returns its size in bytes.
uint64_t WriteJpegTile(const std::string& path, const uint8_t* pixels, int width, int height, size_t stride,
                       int quality) {
    jpeg_compress_struct cinfo{};
    JpegError err{};
    InitJpegError(&err);
    cinfo.err = &err.manager;
    unsigned char* out = nullptr;
    unsigned long size = 0;
    const bool ok = JpegEncode(&cinfo, &err, pixels, width, height, stride, quality, &out, &size);
    jpeg_destroy_compress(&cinfo);
    if (!ok) {
        std::free(out);
        throw IoError(path + ": cannot encode JPEG: " + err.message);
    }
    try {
        WriteWholeFile(path, out, size);
    } catch (...) {
        std::free(out);
        throw;
    }
    std::free(out);
    return size;
}

/// Writes an EXR tile of half RGBA (premultiplied, ZIP-compressed, lossless); `stride` in texels.
/// Returns its size in bytes.
uint64_t WriteExrTile(const std::string& path, const Imf::Rgba* pixels, int width, int height, size_t stride) {
    try {
        Imf::RgbaOutputFile file(path.c_str(), width, height, Imf::WRITE_RGBA, 1.0f, Imath::V2f(0, 0), 1.0f,
                                 Imf::INCREASING_Y, Imf::ZIP_COMPRESSION);
        file.setFrameBuffer(pixels, 1, stride);
        file.writePixels(height);
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot write the EXR tile: " + e.what());
    }
    std::error_code ec;
    const uint64_t size = fs::file_size(path, ec);
    if (ec) throw IoError(path + ": cannot stat the written tile: " + ec.message());
    return size;
}

/// Encodes and writes a PNG tile; returns its size in bytes.
uint64_t WritePngTile(const std::string& path, const uint8_t* pixels, int width, int height, int channels,
                      size_t stride, int compression) {
    OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
    spec.alpha_channel = channels == 4 ? 3 : -1;
    spec.attribute("oiio:UnassociatedAlpha", 1);  // straight alpha already (OIIO would divide again)
    spec.attribute("oiio:ColorSpace", "sRGB");
    spec.attribute("png:compressionLevel", compression);
    auto out = OIIO::ImageOutput::create("png");
    if (!out) throw IoError(path + ": cannot write PNG: " + OIIO::geterror());
    bool ok = out->open(path, spec);
    if (ok) {
        ok = out->write_image(OIIO::TypeDesc::UINT8, pixels, static_cast<OIIO::stride_t>(channels),
                              static_cast<OIIO::stride_t>(stride));
    }
    std::string err = ok ? "" : out->geterror();
    if (!out->close() && ok) {
        ok = false;
        err = out->geterror();
    }
    if (!ok) throw IoError(path + ": cannot write PNG: " + (err.empty() ? "unknown error" : err));
    struct stat st {};
    return ::stat(path.c_str(), &st) == 0 ? static_cast<uint64_t>(st.st_size) : 0;
}

// ------------------------------------------------------------------------------------------
// Level geometry

/// [lo, hi) of tile `index` with overlap on an axis of `size` texels.
std::pair<int64_t, int64_t> TileSpan(int64_t index, int64_t tile, int64_t overlap, int64_t size) {
    return {std::max<int64_t>(0, index * tile - overlap), std::min<int64_t>(size, (index + 1) * tile + overlap)};
}

std::string TileName(int col, int row, const std::string& extension) {
    return std::to_string(col) + "_" + std::to_string(row) + "." + extension;
}

// ------------------------------------------------------------------------------------------
// The .dzi XML

std::string DziXml(int tileSize, int overlap, const std::string& format, int width, int height) {
    std::ostringstream s;
    s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<Image TileSize=\"" << tileSize << "\" Overlap=\"" << overlap << "\" Format=\"" << format << "\" xmlns=\""
      << kDziNamespace2008 << "\">\n"
      << "  <Size Width=\"" << width << "\" Height=\"" << height << "\"/>\n"
      << "</Image>\n";
    return s.str();
}

struct DziHeader {
    int tileSize = 0;
    int overlap = 0;
    std::string format;  ///< "jpeg", "jpg" or "png": also the tile file extension
    int width = 0;
    int height = 0;
};

/// A strict reader of the one XML shape a .dzi has: an optional declaration, comments,
/// <Image ...> holding exactly one <Size .../>. No DOCTYPE (entities), no CDATA, no text, no
/// other elements (DisplayRects: sparse images are not supported), no entity references.
class DziXmlParser {
public:
    DziXmlParser(const std::string& text, const std::string& path) : s_(text), path_(path) {}

    DziHeader Parse() {
        if (s_.compare(0, 3, "\xEF\xBB\xBF") == 0) i_ = 3;
        SkipSpace();
        if (Starts("<?xml")) {
            const size_t end = s_.find("?>", i_);
            if (end == std::string::npos) Fail("unterminated XML declaration");
            if (s_.find('<', i_ + 1) < end) Fail("malformed XML declaration");
            i_ = end + 2;
        }
        SkipMisc();
        std::map<std::string, std::string> image;
        if (!Starts("<")) Fail("no <Image> element");
        bool selfClosing = false;
        const std::string root = OpenTag(&image, &selfClosing);
        if (root != "Image") Fail("the root element is <" + root + ">, not <Image>");
        if (selfClosing) Fail("<Image> has no <Size>");
        std::map<std::string, std::string> size;
        bool haveSize = false;
        for (;;) {
            SkipMisc();
            if (Starts("</")) {
                i_ += 2;
                if (Name() != "Image") Fail("mismatched closing tag");
                SkipSpace();
                Expect('>');
                break;
            }
            if (!Starts("<")) Fail(i_ >= s_.size() ? "unterminated <Image>" : "unexpected text in <Image>");
            bool childClosing = false;
            std::map<std::string, std::string> attributes;
            const std::string child = OpenTag(&attributes, &childClosing);
            if (child == "DisplayRects") Fail("sparse images (<DisplayRects>) are not supported");
            if (child != "Size") Fail("unexpected element <" + child + ">");
            if (haveSize) Fail("more than one <Size>");
            haveSize = true;
            size = std::move(attributes);
            if (!childClosing) {
                SkipMisc();
                if (!Starts("</")) Fail("<Size> must be empty");
                i_ += 2;
                if (Name() != "Size") Fail("mismatched closing tag");
                SkipSpace();
                Expect('>');
            }
        }
        SkipMisc();
        if (i_ != s_.size()) Fail("content after </Image>");
        if (!haveSize) Fail("<Image> has no <Size>");

        DziHeader h;
        h.tileSize = static_cast<int>(Integer(image, "TileSize", 1, kMaxTileSize));
        h.overlap = static_cast<int>(Integer(image, "Overlap", 0, std::min(h.tileSize, kMaxOverlap)));
        const auto format = image.find("Format");
        if (format == image.end()) Fail("<Image> has no Format");
        if (format->second != "jpeg" && format->second != "jpg" && format->second != "png" && format->second != "exr") {
            Fail("unsupported tile Format (jpeg, jpg, png or exr)");
        }
        h.format = format->second;
        if (const auto ns = image.find("xmlns");
            ns != image.end() && ns->second != kDziNamespace2008 && ns->second != kDziNamespace2009) {
            Fail("not the Deep Zoom namespace");
        }
        h.width = static_cast<int>(Integer(size, "Width", 1, kMaxDziSide));
        h.height = static_cast<int>(Integer(size, "Height", 1, kMaxDziSide));
        return h;
    }

private:
    [[noreturn]] void Fail(const std::string& why) const { throw FormatError(path_ + ": not a valid .dzi: " + why); }

    bool Starts(const char* text) const { return s_.compare(i_, std::strlen(text), text) == 0; }
    void Expect(char c) {
        if (i_ >= s_.size() || s_[i_] != c) Fail(std::string("expected '") + c + "'");
        ++i_;
    }
    void SkipSpace() {
        while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\r' || s_[i_] == '\n')) ++i_;
    }
    /// Whitespace and comments.
    void SkipMisc() {
        for (;;) {
            SkipSpace();
            if (Starts("<!--")) {
                const size_t end = s_.find("-->", i_ + 4);
                if (end == std::string::npos) Fail("unterminated comment");
                i_ = end + 3;
            } else if (Starts("<!")) {
                Fail("DOCTYPE, CDATA and other declarations are not allowed");
            } else if (Starts("<?")) {
                Fail("unexpected processing instruction");
            } else {
                return;
            }
        }
    }
    std::string Name() {
        const size_t start = i_;
        auto nameChar = [](char c, bool first) {
            return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == ':' ||
                   (!first && (std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '.'));
        };
        while (i_ < s_.size() && nameChar(s_[i_], i_ == start)) ++i_;
        if (i_ == start) Fail("expected a name");
        if (i_ - start > 64) Fail("name too long");
        return s_.substr(start, i_ - start);
    }
    /// "<Name attr="v" ...>" or ".../>"; attributes into *attributes (duplicates refused).
    std::string OpenTag(std::map<std::string, std::string>* attributes, bool* selfClosing) {
        Expect('<');
        const std::string name = Name();
        for (;;) {
            const size_t before = i_;
            SkipSpace();
            if (Starts("/>")) {
                i_ += 2;
                *selfClosing = true;
                return name;
            }
            if (Starts(">")) {
                ++i_;
                *selfClosing = false;
                return name;
            }
            if (i_ == before) Fail("expected whitespace between attributes");
            const std::string key = Name();
            SkipSpace();
            Expect('=');
            SkipSpace();
            if (i_ >= s_.size() || (s_[i_] != '"' && s_[i_] != '\'')) Fail("attribute values must be quoted");
            const char quote = s_[i_++];
            const size_t end = s_.find(quote, i_);
            if (end == std::string::npos) Fail("unterminated attribute value");
            std::string value = s_.substr(i_, end - i_);
            if (value.find_first_of("<&") != std::string::npos) Fail("'<' or '&' in an attribute value");
            if (value.size() > 256) Fail("attribute value too long");
            i_ = end + 1;
            if (!attributes->emplace(key, std::move(value)).second) Fail("duplicate attribute " + key);
            if (attributes->size() > 32) Fail("too many attributes");
        }
    }
    int64_t Integer(const std::map<std::string, std::string>& attributes, const std::string& key, int64_t lo,
                    int64_t hi) const {
        const auto it = attributes.find(key);
        if (it == attributes.end()) Fail("missing " + key);
        const std::string& v = it->second;
        if (v.empty() || v.size() > 10 ||
            !std::all_of(v.begin(), v.end(), [](char c) { return c >= '0' && c <= '9'; })) {
            Fail(key + " is not a non-negative decimal integer");
        }
        const int64_t n = std::stoll(v);
        if (n < lo || n > hi) {
            Fail(key + " = " + v + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
        }
        return n;
    }

    const std::string& s_;
    std::string path_;
    size_t i_ = 0;
};

std::string ReadSmallFile(const std::string& path, size_t limit) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw IoError(path + ": file not found");
    if (!fs::is_regular_file(path, ec)) throw IoError(path + ": not a regular file");
    const uintmax_t size = fs::file_size(path, ec);
    if (ec) throw IoError(path + ": cannot read: " + ec.message());
    if (size > limit) throw FormatError(path + ": implausibly large (" + std::to_string(size) + " bytes)");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path + ": cannot open: " + std::strerror(errno));
    std::string text(static_cast<size_t>(size), '\0');
    in.read(text.data(), static_cast<std::streamsize>(size));
    if (static_cast<uintmax_t>(in.gcount()) != size) throw IoError(path + ": cannot read");
    return text;
}

// ------------------------------------------------------------------------------------------
// Sidecar (D18)

/// Validates "softcam:colorspace" (and "softcam:chromaticities" for "custom"); returns the
/// chromaticities. Throws `Err` naming `where`.
template <typename Err>
std::optional<color::Chromaticities> SidecarChromaticities(const std::map<std::string, std::string>& attributes,
                                                           const std::string& where) {
    const auto cs = attributes.find("softcam:colorspace");
    if (cs == attributes.end()) return std::nullopt;
    if (cs->second != "custom") {
        const auto c = color::ChromaticitiesByName(cs->second);
        if (!c) throw Err(where + ": unknown softcam:colorspace '" + cs->second + "'");
        return c;
    }
    const auto list = attributes.find("softcam:chromaticities");
    if (list == attributes.end()) throw Err(where + ": softcam:colorspace 'custom' needs softcam:chromaticities");
    std::array<double, 8> v{};
    std::istringstream s(list->second);
    for (size_t k = 0; k < 8; ++k) {
        std::string item;
        if (!std::getline(s, item, ',')) throw Err(where + ": softcam:chromaticities needs 8 values");
        char* end = nullptr;
        v[k] = std::strtod(item.c_str(), &end);
        if (end == item.c_str() || *end != '\0' || !std::isfinite(v[k]) || v[k] < -1 || v[k] > 2) {
            throw Err(where + ": bad value in softcam:chromaticities");
        }
    }
    std::string rest;
    if (std::getline(s, rest)) throw Err(where + ": softcam:chromaticities needs 8 values");
    return color::Chromaticities{v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]};
}

void CheckAttributeSizes(const std::map<std::string, std::string>& attributes, const std::string& where) {
    if (attributes.size() > 256) throw UsageError(where + ": too many sidecar attributes");
    for (const auto& [k, v] : attributes) {
        if (k.empty() || k.size() > 256 || v.size() > 4096)
            throw UsageError(where + ": sidecar attribute too long or empty");
    }
}

std::string SidecarJson(const std::map<std::string, std::string>& attributes) {
    nlohmann::ordered_json j;
    j["softcam_dzi_sidecar"] = 1;
    j["attributes"] = nlohmann::ordered_json::object();
    for (const auto& [k, v] : attributes) j["attributes"][k] = v;
    return j.dump(2) + "\n";
}

std::map<std::string, std::string> ParseSidecar(const std::string& text, const std::string& path) {
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text, nullptr, true, false);
    } catch (const std::exception& e) {
        throw FormatError(path + ": not valid JSON: " + e.what());
    }
    if (!j.is_object()) throw FormatError(path + ": the sidecar is not a JSON object");
    std::map<std::string, std::string> attributes;
    const auto it = j.find("attributes");
    if (it == j.end()) return attributes;
    if (!it->is_object()) throw FormatError(path + ": \"attributes\" is not an object");
    if (it->size() > 256) throw FormatError(path + ": too many attributes");
    for (const auto& [k, v] : it->items()) {
        if (k.empty() || k.size() > 256) throw FormatError(path + ": bad attribute name");
        std::string value;
        if (v.is_string()) {
            value = v.get<std::string>();
        } else if (v.is_number() || v.is_boolean()) {
            value = v.dump();
        } else {
            throw FormatError(path + ": attribute " + k + " is not a string or number");
        }
        if (value.size() > 4096) throw FormatError(path + ": attribute " + k + " is too long");
        attributes[k] = std::move(value);
    }
    return attributes;
}

// ------------------------------------------------------------------------------------------
// Locating a pyramid

struct DziPaths {
    fs::path dzi;
    fs::path files;
    fs::path sidecar;
    /// Over HTTP (issue 8): the same three as URLs; the paths above are then unused.
    bool remote = false;
    std::string dziUrl, filesUrl, sidecarUrl;
    std::string Where() const { return remote ? dziUrl : dzi.string(); }
};

DziPaths PathsFor(const fs::path& dzi) {
    const fs::path dir = dzi.parent_path();
    const std::string stem = dzi.stem().string();
    DziPaths paths;
    paths.dzi = dzi;
    paths.files = dir / (stem + "_files");
    paths.sidecar = dir / (stem + kSidecarSuffix);
    return paths;
}

/// The .dzi for a .dzi file, a NAME_files folder or a folder holding exactly one .dzi; nullopt
/// (with *why) when there is none.
std::optional<fs::path> ResolveDzi(const std::string& path, std::string* why) {
    std::error_code ec;
    const fs::path p(path);
    if (fs::is_regular_file(p, ec)) return p;
    if (!fs::is_directory(p, ec)) {
        *why = fs::exists(p, ec) ? "not a file or folder" : "file not found";
        return std::nullopt;
    }
    fs::path dir = p;
    if (dir.filename().empty()) dir = dir.parent_path();  // trailing slash
    const std::string name = dir.filename().string();
    if (EndsWith(name, "_files")) {
        const fs::path dzi = dir.parent_path() / (name.substr(0, name.size() - 6) + ".dzi");
        if (fs::is_regular_file(dzi, ec)) return dzi;
    }
    std::optional<fs::path> found;
    int count = 0;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        if (Lower(it->path().extension().string()) == ".dzi" && it->is_regular_file(ec)) {
            found = it->path();
            if (++count > 1) break;
        }
    }
    if (count == 1) return found;
    *why = count == 0 ? "no .dzi file in the folder" : "more than one .dzi file in the folder";
    return std::nullopt;
}

// ------------------------------------------------------------------------------------------
// The reader

class DziSource final : public TileSource {
public:
    DziSource(DziPaths paths, const DziRemoteOptions& remote) : paths_(std::move(paths)) {
        const std::string where = paths_.Where();
        const std::string manifest = paths_.remote ? HttpGet(where, kMaxDziXmlBytes) : ReadSmallFile(where, kMaxDziXmlBytes);
        header_ = DziXmlParser(manifest, where).Parse();
        std::error_code ec;
        if (paths_.remote) {
            // Fetched tiles are decoded from files (the decoders' strict checks apply as for a
            // local pyramid), one at a time per thread, in a private folder removed with the source.
            fetchDir_ = std::make_unique<TemporaryPath>(MakePrivateFolder("softcam-http", "fetched tiles"));
            HttpFetcher::Options fetch;
            fetch.maxConnections = remote.connections;
            if (!remote.diskCacheFolder.empty()) {
                diskCache_ = std::make_shared<DiskCache>(remote.diskCacheFolder, remote.diskCacheBytes);
                fetch.diskCache = diskCache_;
            }
            fetcher_ = std::make_unique<HttpFetcher>(std::move(fetch));
        } else if (!fs::is_directory(paths_.files, ec)) {
            throw IoError(paths_.files.string() + ": tile folder not found");
        }
        const int levels = DziLevelCount(header_.width, header_.height);
        const std::vector<int> ws = DziCeilChain(header_.width, levels);
        const std::vector<int> hs = DziCeilChain(header_.height, levels);
        info_.format = "dzi";
        info_.tileWidth = info_.tileHeight = header_.tileSize;
        for (int s = 0; s < levels; ++s) {  // softcam level s = DZI level N - s
            info_.levelWidths.push_back(ws[static_cast<size_t>(levels - 1 - s)]);
            info_.levelHeights.push_back(hs[static_cast<size_t>(levels - 1 - s)]);
        }
        ImageInfo& m = info_.metadata;
        m.path = where;
        m.format = "dzi";
        m.width = header_.width;
        m.height = header_.height;
        const bool exr = header_.format == "exr";
        m.channels = header_.format == "png" || exr ? 4 : 3;
        m.hasAlpha = header_.format == "png" || exr;
        m.pixelType = exr ? "half" : "uint8";
        m.tiled = true;
        m.tileWidth = m.tileHeight = header_.tileSize;
        m.mipLevels = levels;
        // EXR tiles hold linear radiance (the HDR layout), the others sRGB-encoded 8-bit codes.
        m.colorSpace = exr ? "linear" : "sRGB";
        m.srgbEncoded = !exr;
        std::optional<std::string> sidecarText;
        const std::string sidecarWhere = paths_.remote ? paths_.sidecarUrl : paths_.sidecar.string();
        if (paths_.remote) {
            try {
                sidecarText = HttpGet(paths_.sidecarUrl, kMaxSidecarBytes);
            } catch (const HttpNotFound&) {
                // Optional, as beside a local pyramid.
            }
        } else if (fs::exists(paths_.sidecar, ec)) {
            sidecarText = ReadSmallFile(sidecarWhere, kMaxSidecarBytes);
        }
        // The disk cache's keys carry the pyramid's version: a rebuilt pyramid (another manifest
        // or sidecar) at the same URL never reads the old one's tiles.
        if (paths_.remote) version_ = DiskCache::HashHex(manifest + "\n" + sidecarText.value_or(""));
        if (sidecarText) {
            m.attributes = ParseSidecar(*sidecarText, sidecarWhere);
            m.chromaticities = SidecarChromaticities<FormatError>(m.attributes, sidecarWhere);
            if (const auto e = m.attributes.find("envmap"); e != m.attributes.end()) {
                if (e->second != "latlong")
                    throw FormatError(sidecarWhere + ": unsupported envmap '" + e->second + "'");
                m.envmap = e->second;
            }
        }
        m.attributes["dzi:tilesize"] = std::to_string(header_.tileSize);
        m.attributes["dzi:overlap"] = std::to_string(header_.overlap);
        m.attributes["dzi:format"] = header_.format;
    }

    const PyramidInfo& Info() const override { return info_; }

    ImageRGBA ReadTile(const TileKey& key) const override {
        if (!info_.Contains(key)) throw FormatError(paths_.Where() + ": no " + key.ToString());
        const int dziLevel = info_.LevelCount() - 1 - key.level;
        const int64_t t = header_.tileSize, ov = header_.overlap;
        const auto [x0, x1] = TileSpan(key.x, t, ov, info_.Width(key.level));
        const auto [y0, y1] = TileSpan(key.y, t, ov, info_.Height(key.level));
        // Only validated integers and the Format constant make up the path.
        const std::string tileName = TileName(key.x, key.y, header_.format);
        std::string path = (paths_.files / std::to_string(dziLevel) / tileName).string();
        const int fileWidth = static_cast<int>(x1 - x0), fileHeight = static_cast<int>(y1 - y0);
        std::optional<FetchedTile> fetched;
        std::string url;
        if (paths_.remote) {
            const HttpFetcher::Request request = TileRequest(key);
            url = request.url;
            try {
                fetched.emplace(fs::path(fetchDir_->Path()) / (std::to_string(dziLevel) + "-" + tileName),
                                fetcher_->Get(request));
            } catch (const TransientIoError& e) {
                throw TransientIoError(std::string(e.what()) + " (" + key.ToString() + " of " + paths_.Where() + ")");
            } catch (const IoError& e) {
                throw IoError(std::string(e.what()) + " (" + key.ToString() + " of " + paths_.Where() + ")");
            } catch (const Error& e) {
                throw FormatError(std::string(e.what()) + " (" + key.ToString() + " of " + paths_.Where() + ")");
            }
            path = fetched->Path();
        }
        // Errors name the URL, not the private copy.
        const auto named = [&](const std::string& message) {
            if (url.empty()) return message;
            std::string m = message;
            for (size_t at = m.find(path); at != std::string::npos; at = m.find(path, at + url.size())) m.replace(at, path.size(), url);
            return m;
        };
        // D18: the texels this tile owns, not the overlap its neighbours own.
        const int ox = static_cast<int>(key.x * t - x0), oy = static_cast<int>(key.y * t - y0);
        const int w = info_.TileWidthAt(key), h = info_.TileHeightAt(key);
        ImageRGBA owned = ImageStoragePool::ForTiles().Make(w, h);
        auto take = [&](int fileRow, const float* row) {
            if (fileRow >= oy && fileRow < oy + h) {
                std::copy(row + 4 * static_cast<size_t>(ox), row + 4 * static_cast<size_t>(ox + w),
                          owned.Row(fileRow - oy));
            }
        };
        try {
            if (header_.format == "png" || header_.format == "exr") {
                // PNG: sRGB codes decoded to linear; EXR: linear premultiplied half, with D6's
                // sanitising of NaN and Inf. Either way at most the tile's own size is decoded.
                ReadOptions options;
                options.maxDecodedBytes = static_cast<uint64_t>(fileWidth) * static_cast<uint64_t>(fileHeight) * 16;
                // OpenEXR's chunk buffers come on top (ReadImage counts them): a few scanline
                // chunks of the tile's width per decoding thread.
                if (header_.format == "exr") options.maxDecodedBytes = 2 * options.maxDecodedBytes + (uint64_t{16} << 20);
                const LoadedImage tile = ReadImage(path, options);
                const std::string expected = header_.format == "png" ? "png" : "openexr";
                if (tile.info.format != expected) {
                    throw FormatError(path + ": a " + tile.info.format + " file, not " + expected);
                }
                if (tile.pixels.Width() != fileWidth || tile.pixels.Height() != fileHeight) {
                    throw FormatError(path + ": the " + Upper(header_.format) + " is " + std::to_string(tile.pixels.Width()) + "x" +
                                      std::to_string(tile.pixels.Height()) + ", expected " + std::to_string(fileWidth) +
                                      "x" + std::to_string(fileHeight));
                }
                for (int y = 0; y < fileHeight; ++y) take(y, tile.pixels.Row(y));
            } else {
                // libjpeg directly, strict: OpenImageIO lets a truncated JPEG through, patched grey.
                const auto jpeg = JpegRowSource::Open(path, fileWidth, fileHeight);
                if (!jpeg) throw FormatError(path + ": unsupported JPEG colour space (CMYK or YCCK)");
                const uint8_t* codes = nullptr;
                for (int y = 0; y < fileHeight; ++y) take(y, jpeg->NextRow(&codes));
            }
        } catch (const IoError& e) {
            ForgetCached(key);
            throw IoError(named(e.what()) + " (" + key.ToString() + " of " + paths_.Where() + ")");
        } catch (const Error& e) {
            ForgetCached(key);
            throw FormatError(named(e.what()) + " (" + key.ToString() + " of " + paths_.Where() + ")");
        }
        return owned;
    }

    void Close() const override {
        if (fetcher_) fetcher_->Shutdown();
    }

    std::string StatusLine() const override {
        if (!fetcher_) return "";
        const HttpFetcher::Stats f = fetcher_->GetStats();
        char line[192];
        int n = std::snprintf(line, sizeof line, "http %d active  %llu fetched  %.1f MiB  %llu cancelled  %llu retried",
                              f.active, (unsigned long long)f.completed, double(f.bytes) / 1048576.0,
                              (unsigned long long)f.cancelled, (unsigned long long)f.retried);
        if (diskCache_ && n > 0 && size_t(n) < sizeof line) {
            const DiskCache::Stats d = diskCache_->GetStats();
            std::snprintf(line + n, sizeof line - size_t(n), "  disk %llu hits %.1f / %.0f MiB", (unsigned long long)f.diskHits,
                          double(d.bytes) / 1048576.0, double(d.maxBytes) / 1048576.0);
        }
        return line;
    }

    void Prefetch(const std::vector<TileKey>& wanted) const override {
        if (!fetcher_) return;
        std::vector<HttpFetcher::Request> requests;
        requests.reserve(wanted.size());
        for (const TileKey& key : wanted) {
            if (info_.Contains(key)) requests.push_back(TileRequest(key));
        }
        fetcher_->Prefetch(requests);
    }

private:
    /// The request for a remote tile: its URL (the files URL, then validated integers and the
    /// Format constant only), its size bound and its disk-cache key.
    HttpFetcher::Request TileRequest(const TileKey& key) const {
        const int dziLevel = info_.LevelCount() - 1 - key.level;
        const int64_t t = header_.tileSize, ov = header_.overlap;
        const auto [x0, x1] = TileSpan(key.x, t, ov, info_.Width(key.level));
        const auto [y0, y1] = TileSpan(key.y, t, ov, info_.Height(key.level));
        HttpFetcher::Request request;
        request.url = paths_.filesUrl + "/" + std::to_string(dziLevel) + "/" + TileName(key.x, key.y, header_.format);
        // No tile of this size can need more than 16 bytes a texel (uncompressed float RGBA)
        // plus headers: a longer response is cut off and rejected.
        request.maxBytes = uint64_t(x1 - x0) * uint64_t(y1 - y0) * 16 + (uint64_t{1} << 20);
        request.cacheKey = request.url + "#" + version_;
        return request;
    }

    /// A tile that does not decode must not come back from the disk cache next time.
    void ForgetCached(const TileKey& key) const {
        if (diskCache_) diskCache_->Erase(TileRequest(key).cacheKey);
    }

    /// A fetched tile's bytes in a file of fetchDir_, removed when decoded. The name holds the
    /// level and tile (validated integers) and the thread, so concurrent reads never share one.
    class FetchedTile {
    public:
        FetchedTile(const fs::path& base, const std::string& bytes) {
            std::ostringstream name;
            name << base.string() << "." << std::this_thread::get_id() << "." << base.extension().string().substr(1);
            path_ = name.str();
            std::ofstream out(path_, std::ios::binary | std::ios::trunc);
            out.write(bytes.data(), std::streamsize(bytes.size()));
            out.close();
            if (!out) throw IoError(path_ + ": cannot store the fetched tile");
        }
        ~FetchedTile() {
            std::error_code ec;
            fs::remove(path_, ec);
        }
        FetchedTile(const FetchedTile&) = delete;
        FetchedTile& operator=(const FetchedTile&) = delete;
        const std::string& Path() const { return path_; }

    private:
        std::string path_;
    };

    DziPaths paths_;
    DziHeader header_;
    PyramidInfo info_;
    // Remote only: the fetched tiles' private folder, removed with the source, also when the
    // constructor throws after making it (a bad --http-cache folder left one behind per run).
    std::unique_ptr<TemporaryPath> fetchDir_;
    std::string version_;                  // hash of the manifest and sidecar (remote only)
    std::shared_ptr<DiskCache> diskCache_;  // optional (remote only)
    std::unique_ptr<HttpFetcher> fetcher_;  // remote only; destroyed first
};

// ------------------------------------------------------------------------------------------
// The builder

/// SIGINT, SIGTERM or SIGHUP during a build (DziBuildOptions::removeTemporaryOnSignal): the
/// handler only records the signal; the read stage throws Interrupted at the next row, unwinding
/// removes the temporary folder, and BuildDzi raises the signal again with the old handlers.
volatile sig_atomic_t gInterruptSignal = 0;
extern "C" void OnInterruptSignal(int sig) { gInterruptSignal = sig; }

struct Interrupted {
    int signal;
};

/// OnInterruptSignal, with no signal recorded yet (cleared before the handler is installed).
ScopedSignalHandler::Handler ClearedInterruptHandler() {
    gInterruptSignal = 0;
    return OnInterruptSignal;
}

class InterruptGuard {
public:
    explicit InterruptGuard(bool enabled) : handler_(ClearedInterruptHandler(), enabled) {}
    ~InterruptGuard() { gInterruptSignal = 0; }
    InterruptGuard(const InterruptGuard&) = delete;
    InterruptGuard& operator=(const InterruptGuard&) = delete;

private:
    ScopedSignalHandler handler_;
};

/// A full band of one level: the rows of one tile row with overlap, ready to cut into tiles.
struct Band {
    int level = 0;  ///< DZI level
    int tileRow = 0;
    int rows = 0;
    std::vector<uint8_t> pixels;
};

struct Batch {
    std::vector<Band> bands;
    int64_t rowsRead = 0;
    int64_t tiles = 0;
};

/// Band buffers, recycled per level so that steady state allocates nothing.
class BandPool {
public:
    explicit BandPool(size_t levels) : free_(levels) {}
    std::vector<uint8_t> Take(int level, size_t bytes) {
        std::lock_guard<std::mutex> lock(mutex_);
        auto& list = free_[static_cast<size_t>(level)];
        if (!list.empty()) {
            std::vector<uint8_t> b = std::move(list.back());
            list.pop_back();
            return b;
        }
        allocated_ += bytes;
        if (allocated_ > kMaxBandBytes) {
            throw UsageError("DZI build: band buffers would exceed " + std::to_string(kMaxBandBytes >> 20) +
                             " MiB; the input is too wide for this tile size");
        }
        return std::vector<uint8_t>(bytes);
    }
    void Give(int level, std::vector<uint8_t> b) {
        std::lock_guard<std::mutex> lock(mutex_);
        free_[static_cast<size_t>(level)].push_back(std::move(b));
    }
    uint64_t Allocated() const {
        std::lock_guard<std::mutex> lock(mutex_);
        return allocated_;
    }

private:
    mutable std::mutex mutex_;
    std::vector<std::vector<std::vector<uint8_t>>> free_;
    uint64_t allocated_ = 0;
};

class DziBuilder {
public:
    DziBuilder(RowSource& source, const DziBuildOptions& o, const std::string& format, int channels, double scale,
               const fs::path& filesDir)
        : source_(source),
          tile_(o.tileSize),
          overlap_(o.overlap),
          quality_(o.jpegQuality),
          pngCompression_(o.pngCompression),
          format_(format),
          channels_(channels),
          scale_(scale),
          filesDir_(filesDir),
          exr_(format == "exr"),
          texelBytes_(format == "exr" ? sizeof(Imf::Rgba) : size_t(channels)),
          useCodes_(scale == 1.0 && channels == 3 && format != "exr"),
          pool_(static_cast<size_t>(DziLevelCount(source.Width(), source.Height()))) {
        const int count = DziLevelCount(source.Width(), source.Height());
        const std::vector<int> ws = DziCeilChain(source.Width(), count);
        const std::vector<int> hs = DziCeilChain(source.Height(), count);
        levels_.resize(static_cast<size_t>(count));
        for (int d = 0; d < count; ++d) {
            Level& l = levels_[static_cast<size_t>(d)];
            l.d = d;
            l.w = ws[static_cast<size_t>(d)];
            l.h = hs[static_cast<size_t>(d)];
            l.tilesX = (l.w + tile_ - 1) / tile_;
            l.tilesY = (l.h + tile_ - 1) / tile_;
            l.bandCapacity = std::min(tile_ + 2 * overlap_, l.h);
            l.band = pool_.Take(d, BandBytes(l));
            if (d > 0) {
                // The coarser level d-1 over this one: ceil(n / 2) texels over n (D5), the area
                // filter's footprints (count 1 to 3, see dzi.h).
                l.fx = AreaFootprints(l.w, ws[static_cast<size_t>(d) - 1]);
                l.fy = AreaFootprints(l.h, hs[static_cast<size_t>(d) - 1]);
                l.ring.resize(4 * static_cast<size_t>(l.w) * 4);
                l.out.resize(static_cast<size_t>(ws[static_cast<size_t>(d) - 1]) * 4);
            }
            tilesTotal_ += static_cast<int64_t>(l.tilesX) * l.tilesY;
            rowBytes_ += (l.ring.size() + l.out.size()) * sizeof(float);
        }
    }

    int64_t TilesTotal() const { return tilesTotal_; }
    int LevelCount() const { return static_cast<int>(levels_.size()); }

    void Run(int threads, const DziProgressCallback& progress, DziBuildResult* result) {
        const int top = LevelCount() - 1;
        const int height = source_.Height();
        int64_t next = 0;
        std::atomic<uint64_t> tileBytes{0};
        int64_t tilesWritten = 0;
        std::vector<Batch> slots(kTokens);
        uint64_t batches = 0;

        auto read = [&](tbb::flow_control& fc) -> Batch* {
            if (next >= height) {
                fc.stop();
                return nullptr;
            }
            // At most kTokens batches are in flight and they finish in order, so the slot of the
            // batch kTokens back is free again.
            Batch* batch = &slots[static_cast<size_t>(batches++ % kTokens)];
            batch->bands.clear();
            batch_ = batch;
            // Read until the finest level hands on a band (or the input ends).
            finestBandDone_ = false;
            while (next < height && !finestBandDone_) {
                const uint8_t* codes = nullptr;
                const float* row = source_.NextRow(&codes);
                PushRow(top, static_cast<int>(next++), row, useCodes_ ? codes : nullptr);
                if (gInterruptSignal != 0) throw Interrupted{gInterruptSignal};
            }
            batch->rowsRead = next;
            batch_ = nullptr;
            peakBytes_ = std::max(peakBytes_, pool_.Allocated() + rowBytes_ + source_.BufferBytes());
            return batch;
        };

        auto encode = [&](Batch* batch) -> Batch* {
            std::vector<std::pair<int, int>> jobs;  // (band, column)
            for (size_t b = 0; b < batch->bands.size(); ++b) {
                const Level& l = levels_[static_cast<size_t>(batch->bands[b].level)];
                for (int c = 0; c < l.tilesX; ++c) jobs.emplace_back(static_cast<int>(b), c);
            }
            batch->tiles = static_cast<int64_t>(jobs.size());
            tbb::parallel_for(size_t{0}, jobs.size(), [&](size_t j) {
                const Band& band = batch->bands[static_cast<size_t>(jobs[j].first)];
                tileBytes += WriteTile(band, jobs[j].second);
            });
            return batch;
        };

        auto finish = [&](Batch* batch) {
            for (Band& b : batch->bands) pool_.Give(b.level, std::move(b.pixels));
            tilesWritten += batch->tiles;
            if (progress) progress(DziBuildProgress{batch->rowsRead, height, tilesWritten, tilesTotal_});
        };

        tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
        arena.execute([&] {
            tbb::parallel_pipeline(kTokens,
                                   tbb::make_filter<void, Batch*>(tbb::filter_mode::serial_in_order, read) &
                                       tbb::make_filter<Batch*, Batch*>(tbb::filter_mode::parallel, encode) &
                                       tbb::make_filter<Batch*, void>(tbb::filter_mode::serial_in_order, finish));
        });
        if (tilesWritten != tilesTotal_) {
            throw FormatError("DZI build: wrote " + std::to_string(tilesWritten) + " of " +
                              std::to_string(tilesTotal_) + " tiles");
        }
        result->tiles = tilesWritten;
        result->tileBytes = tileBytes.load();
        result->peakBufferBytes = peakBytes_;
        result->sanitizedCount = source_.SanitizedCount();
    }

private:
    struct Level {
        int d = 0, w = 0, h = 0, tilesX = 0, tilesY = 0;
        int bandCapacity = 0;
        std::vector<uint8_t> band;  ///< rows [bandY0, bandY0 + bandCapacity) of this level, 8-bit
        int bandY0 = 0;
        int tileRow = 0;
        std::vector<AxisFootprint> fx, fy;  ///< level d-1 over this one
        std::vector<float> ring;            ///< this level's four most recent float rows (y & 3)
        std::vector<float> out;             ///< one row of level d-1
        int nextOut = 0;                    ///< next row of level d-1 to compute
    };

    size_t BandBytes(const Level& l) const {
        return static_cast<size_t>(l.w) * texelBytes_ * static_cast<size_t>(l.bandCapacity);
    }

    /// Row y of DZI level d arrives: bake it into the band, feed the coarser level, hand on a
    /// full band.
    void PushRow(int d, int y, const float* linear, const uint8_t* raw) {
        Level& l = levels_[static_cast<size_t>(d)];
        const size_t rowBytes = static_cast<size_t>(l.w) * texelBytes_;
        uint8_t* dst = l.band.data() + static_cast<size_t>(y - l.bandY0) * rowBytes;
        if (exr_) {
            // Half RGBA, round to nearest even; the source already clamped to +-65504 (D6).
            Imf::Rgba* texels = reinterpret_cast<Imf::Rgba*>(dst);
            for (int x = 0; x < l.w; ++x) {
                const float* p = linear + 4 * static_cast<size_t>(x);
                texels[x] = Imf::Rgba(p[0], p[1], p[2], p[3]);
            }
        } else if (raw) {
            std::memcpy(dst, raw, rowBytes);
        } else {
            BakeRow(linear, l.w, channels_, scale_, dst);
        }
        if (d > 0) {
            const size_t floats = static_cast<size_t>(l.w) * 4;
            std::copy(linear, linear + floats, l.ring.data() + static_cast<size_t>(y & 3) * floats);
            const int coarserHeight = levels_[static_cast<size_t>(d) - 1].h;
            while (l.nextOut < coarserHeight) {
                const AxisFootprint& fy = l.fy[static_cast<size_t>(l.nextOut)];
                if (fy.first + fy.count - 1 > y) break;
                const float* rows[3] = {nullptr, nullptr, nullptr};
                for (int j = 0; j < fy.count; ++j)
                    rows[j] = l.ring.data() + static_cast<size_t>((fy.first + j) & 3) * floats;
                FilterRow(rows, fy, l.fx, l.out.data());
                PushRow(d - 1, l.nextOut, l.out.data(), nullptr);
                ++l.nextOut;
            }
        }
        // Several bands can end on the same row: when the last tile row lies within the overlap
        // of the one before (h = 128, tile 126, overlap 2: rows [0, 128) and [124, 128)).
        while (l.tileRow < l.tilesY) {
            const int bandEnd = static_cast<int>(TileSpan(l.tileRow, tile_, overlap_, l.h).second);
            if (y != bandEnd - 1) break;
            EmitBand(l, bandEnd);
        }
    }

    void EmitBand(Level& l, int bandEnd) {
        Band band;
        band.level = l.d;
        band.tileRow = l.tileRow;
        band.rows = bandEnd - l.bandY0;
        band.pixels = std::move(l.band);
        ++l.tileRow;
        if (l.tileRow < l.tilesY) {
            l.band = pool_.Take(l.d, BandBytes(l));
            // The next band starts overlap rows above this band's end: carry them over.
            const int nextY0 = static_cast<int>(TileSpan(l.tileRow, tile_, overlap_, l.h).first);
            const size_t rowBytes = static_cast<size_t>(l.w) * texelBytes_;
            std::memcpy(l.band.data(), band.pixels.data() + static_cast<size_t>(nextY0 - l.bandY0) * rowBytes,
                        static_cast<size_t>(bandEnd - nextY0) * rowBytes);
            l.bandY0 = nextY0;
        }
        batch_->bands.push_back(std::move(band));
        if (l.d == LevelCount() - 1) finestBandDone_ = true;
    }

    /// Encodes and writes one tile; returns its size in bytes.
    uint64_t WriteTile(const Band& band, int col) const {
        const Level& l = levels_[static_cast<size_t>(band.level)];
        const auto [x0, x1] = TileSpan(col, tile_, overlap_, l.w);
        const size_t stride = static_cast<size_t>(l.w) * texelBytes_;
        const uint8_t* pixels = band.pixels.data() + static_cast<size_t>(x0) * texelBytes_;
        const std::string path =
            (filesDir_ / std::to_string(band.level) / TileName(col, band.tileRow, format_)).string();
        const int w = static_cast<int>(x1 - x0);
        if (exr_) return WriteExrTile(path, reinterpret_cast<const Imf::Rgba*>(pixels), w, band.rows, l.w);
        if (format_ == "jpeg") return WriteJpegTile(path, pixels, w, band.rows, stride, quality_);
        return WritePngTile(path, pixels, w, band.rows, channels_, stride, pngCompression_);
    }

    RowSource& source_;
    int tile_, overlap_, quality_, pngCompression_;
    std::string format_;
    int channels_;
    double scale_;
    fs::path filesDir_;
    bool exr_;          ///< half-float EXR tiles (the HDR layout)
    size_t texelBytes_;  ///< bytes of one texel in a band: channels (8-bit), or an Imf::Rgba
    bool useCodes_;  ///< the source's code values are the finest level's tiles
    BandPool pool_;
    std::vector<Level> levels_;
    Batch* batch_ = nullptr;  ///< the batch the read stage is filling
    bool finestBandDone_ = false;
    int64_t tilesTotal_ = 0;
    uint64_t rowBytes_ = 0;
    uint64_t peakBytes_ = 0;
};

/// A hidden folder beside the target, removed with everything in it unless Release()d.
class TempFolder {
public:
    TempFolder(const fs::path& dir, const std::string& name) {
        std::string pattern = (dir / ("." + name + ".tmp-XXXXXX")).string();
        if (::mkdtemp(pattern.data()) == nullptr) {
            throw IoError((dir / name).string() + ": cannot create a folder in '" + dir.string() +
                          "': " + std::strerror(errno));
        }
        path_ = pattern;
    }
    ~TempFolder() {
        std::error_code ec;
        fs::remove_all(path_, ec);
    }
    TempFolder(const TempFolder&) = delete;
    TempFolder& operator=(const TempFolder&) = delete;
    const fs::path& Path() const { return path_; }

private:
    fs::path path_;
};

void Rename(const fs::path& from, const fs::path& to) {
    if (::rename(from.c_str(), to.c_str()) != 0) {
        throw IoError(to.string() + ": cannot move into place: " + std::strerror(errno));
    }
}

bool IsMappingKey(const std::string& k) {
    static const char* const kKeys[] = {
        "envmap",          "softcam:projection", "softcam:theta_min", "softcam:theta_max", "softcam:phi_min",
        "softcam:phi_max", "softcam:hfov",       "softcam:cx",        "softcam:cy",        "softcam:pose"};
    return std::find_if(std::begin(kKeys), std::end(kKeys), [&](const char* n) { return k == n; }) != std::end(kKeys);
}

/// The sidecar (D18): the input's own softcam:* attributes and envmap, replaced by the options'
/// mapping and pose when given (D20: explicit wins over metadata), the colour space, the bake.
std::map<std::string, std::string> SidecarAttributes(const ImageInfo& info, const DziBuildOptions& o) {
    std::map<std::string, std::string> a;
    for (const auto& [k, v] : info.attributes) {
        if (k.rfind("softcam:", 0) == 0) a[k] = v;
    }
    if (!info.envmap.empty()) a["envmap"] = info.envmap;
    if (o.mapping) {
        std::erase_if(a, [](const auto& kv) { return IsMappingKey(kv.first); });
        bool latLong = false;
        for (const auto& [k, v] : MappingAttributes(*o.mapping, &latLong)) a[k] = v;
        if (latLong) a["envmap"] = "latlong";
    }
    if (o.pose) a["softcam:pose"] = *o.pose;
    const color::Chromaticities c = o.chromaticities.value_or(info.chromaticities.value_or(color::Rec709()));
    const std::string name = color::NameOf(c);
    a["softcam:colorspace"] = name;
    a.erase("softcam:chromaticities");
    if (name == "custom") {
        std::ostringstream s;
        s.precision(17);
        s << c.redX << "," << c.redY << "," << c.greenX << "," << c.greenY << "," << c.blueX << "," << c.blueY << ","
          << c.whiteX << "," << c.whiteY;
        a["softcam:chromaticities"] = s.str();
    }
    // What the 8-bit values are: linear radiance x 2^bake_exposure, clipped, sRGB-encoded. EXR
    // tiles hold the radiance itself: nothing baked, the input's softcam:exposure kept.
    if (Lower(o.format) != "exr") {
        std::ostringstream bake;
        bake << (o.white ? -std::log2(*o.white) : o.exposure);
        a["softcam:dzi_bake_exposure"] = bake.str();
        a.erase("softcam:exposure");
    }
    for (const auto& [k, v] : o.sidecar) a[k] = v;
    return a;
}
}  // namespace

// ------------------------------------------------------------------------------------------
// Public API

std::vector<int> DziCeilChain(int size, int levels) {
    std::vector<int> sizes(static_cast<size_t>(std::max(levels, 0)));
    int64_t s = size;
    for (int d = levels - 1; d >= 0; --d) {
        sizes[static_cast<size_t>(d)] = static_cast<int>(s);
        s = (s + 1) / 2;
    }
    return sizes;
}

int DziLevelCount(int width, int height) {
    int n = 0;  // ceil(log2(max(W, H))), exactly, in integers
    while ((int64_t{1} << n) < std::max<int64_t>({width, height, 1})) ++n;
    return n + 1;
}

namespace {

DziBuildResult BuildDziUnguarded(const std::string& input, const std::string& outputDzi,
                                 const DziBuildOptions& options) {
    const auto start = std::chrono::steady_clock::now();
    const DziBuildOptions& o = options;
    if (o.tileSize < 1 || o.tileSize > kMaxTileSize) {
        throw UsageError("--tile-size must be within [1, " + std::to_string(kMaxTileSize) + "]");
    }
    if (o.overlap < 0 || o.overlap > std::min(o.tileSize, kMaxOverlap)) {
        throw UsageError("--overlap must be within [0, min(tile size, " + std::to_string(kMaxOverlap) + ")]");
    }
    const std::string format = Lower(o.format) == "jpg" ? "jpeg" : Lower(o.format);
    if (format != "jpeg" && format != "png" && format != "exr")
        throw UsageError("DZI tile format must be jpeg, png or exr, not '" + o.format + "'");
    if (format == "exr" && (o.white || o.exposure != 0)) {
        throw UsageError("--exposure and --white bake radiance into 8-bit tiles; EXR tiles keep the radiance itself");
    }
    if (o.jpegQuality < 1 || o.jpegQuality > 100) throw UsageError("JPEG quality must be within [1, 100]");
    if (o.pngCompression < 0 || o.pngCompression > 9) throw UsageError("PNG compression must be within [0, 9]");
    if (!std::isfinite(o.exposure) || std::fabs(o.exposure) > 64)
        throw UsageError("--exposure must be finite, within ±64 stops");
    if (o.white && !(std::isfinite(*o.white) && *o.white > 0)) throw UsageError("--white must be a positive number");
    if (o.threads < 0) throw UsageError("--threads must be 0 (all cores) or more");
    const double scale = o.white ? 1.0 / *o.white : std::exp2(o.exposure);

    const fs::path target(outputDzi);
    if (Lower(target.extension().string()) != ".dzi" || target.stem().empty()) {
        throw UsageError(outputDzi + ": a DZI output name must end in .dzi");
    }
    const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    const std::string name = target.stem().string();
    const DziPaths paths = PathsFor(target);
    // Never overwrite the input (D20 data safety): not the .dzi, the sidecar, or a tile.
    RefuseToOverwriteInputs(paths.dzi.string(), {input});
    RefuseToOverwriteInputs(paths.sidecar.string(), {input});
    {
        std::error_code ec;
        const fs::path in = fs::weakly_canonical(input, ec);
        const fs::path files = fs::weakly_canonical(paths.files, ec);
        const auto mismatch = std::mismatch(files.begin(), files.end(), in.begin(), in.end());
        if (!ec && mismatch.first == files.end())
            throw UsageError("refusing to replace " + paths.files.string() + ": it holds the input " + input);
    }
    std::error_code ec;
    if (fs::exists(paths.files, ec) && !fs::is_regular_file(paths.dzi, ec)) {
        throw IoError(paths.files.string() + ": exists and is not part of a DZI pyramid (no " +
                      paths.dzi.filename().string() + " beside it); remove it or choose another name");
    }

    const ImageInfo info = ProbeDziInput(input);
    if (info.width < 1 || info.height < 1 || info.width > kMaxDziSide || info.height > kMaxDziSide) {
        throw FormatError(input + ": unsupported size for a DZI pyramid");
    }
    const std::map<std::string, std::string> sidecar = SidecarAttributes(info, o);
    CheckAttributeSizes(sidecar, outputDzi);

    std::unique_ptr<RowSource> source = OpenRowSource(input, info);
    // EXR tiles: half RGBA, premultiplied, as OpenEXR stores them.
    const int channels = format == "exr" ? 4 : format == "png" && info.hasAlpha ? 4 : 3;

    TempFolder temp(dir, name + ".dzi");
    const fs::path tempFiles = temp.Path() / (name + "_files");
    DziBuilder builder(*source, o, format, channels, scale, tempFiles);
    fs::create_directory(tempFiles, ec);
    for (int d = 0; !ec && d < builder.LevelCount(); ++d) fs::create_directory(tempFiles / std::to_string(d), ec);
    if (ec) throw IoError(tempFiles.string() + ": cannot create: " + ec.message());

    DziBuildResult result;
    try {
        builder.Run(o.threads, o.progress, &result);
    } catch (const std::bad_alloc&) {
        throw FormatError(input + ": out of memory while building the DZI pyramid");
    }

    const fs::path tempDzi = temp.Path() / (name + ".dzi");
    const fs::path tempSidecar = temp.Path() / (name + kSidecarSuffix);
    const std::string xml = DziXml(o.tileSize, o.overlap, format, source->Width(), source->Height());
    WriteWholeFile(tempDzi.string(), reinterpret_cast<const unsigned char*>(xml.data()), xml.size());
    const std::string json = SidecarJson(sidecar);
    WriteWholeFile(tempSidecar.string(), reinterpret_cast<const unsigned char*>(json.data()), json.size());

    // Into place: the tile folder first, the .dzi last, so that a .dzi always names a complete
    // folder. An older pyramid's folder moves into the temporary folder and goes with it.
    if (fs::exists(paths.files, ec)) {
        if (!fs::is_regular_file(paths.dzi, ec)) {
            throw IoError(paths.files.string() + ": appeared during the build and is not part of a DZI pyramid");
        }
        Rename(paths.files, temp.Path() / "previous_files");
    }
    try {
        Rename(tempFiles, paths.files);
    } catch (...) {
        std::error_code ignored;
        if (fs::exists(temp.Path() / "previous_files", ignored))
            fs::rename(temp.Path() / "previous_files", paths.files, ignored);
        throw;
    }
    Rename(tempSidecar, paths.sidecar);
    Rename(tempDzi, paths.dzi);

    result.dziPath = paths.dzi.string();
    result.filesDir = paths.files.string();
    result.sidecarPath = paths.sidecar.string();
    result.width = source->Width();
    result.height = source->Height();
    result.levels = builder.LevelCount();
    result.channels = channels;
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

}  // namespace

DziBuildResult BuildDzi(const std::string& input, const std::string& outputDzi, const DziBuildOptions& options) {
    int signal = 0;
    {
        const InterruptGuard guard(options.removeTemporaryOnSignal);
        try {
            return BuildDziUnguarded(input, outputDzi, options);
        } catch (const Interrupted& e) {
            signal = e.signal;  // the temporary folder is gone; now the old handlers are back
        }
    }
    ::raise(signal);
    throw IoError(outputDzi + ": interrupted by signal " + std::to_string(signal));
}

std::unique_ptr<TileSource> OpenDzi(const std::string& pathToDziOrFolder, const DziRemoteOptions& remote) {
    if (IsHttpUrl(pathToDziOrFolder)) {
        // One manifest URL: NAME.dzi; NAME_files/ and NAME.softcam.json beside it. Tile URLs are
        // built from this prefix and validated integers only.
        const std::string& url = pathToDziOrFolder;
        if (url.find_first_of("?#") != std::string::npos) {
            throw UsageError(url + ": a DZI URL with a query or fragment is not supported");
        }
        if (!EndsWith(Lower(url), ".dzi")) throw UsageError(url + ": a DZI URL must name the .dzi file");
        DziPaths paths;
        paths.remote = true;
        paths.dziUrl = url;
        const std::string base = url.substr(0, url.size() - 4);
        paths.filesUrl = base + "_files";
        paths.sidecarUrl = base + kSidecarSuffix;
        return std::make_unique<DziSource>(std::move(paths), remote);
    }
    if (Lower(pathToDziOrFolder).rfind("file://", 0) == 0) return OpenDzi(pathToDziOrFolder.substr(7), remote);
    std::string why;
    const std::optional<fs::path> dzi = ResolveDzi(pathToDziOrFolder, &why);
    if (!dzi) {
        if (why == "file not found") throw IoError(pathToDziOrFolder + ": file not found");
        throw FormatError(pathToDziOrFolder + ": not a DZI pyramid: " + why);
    }
    return std::make_unique<DziSource>(PathsFor(*dzi), remote);
}

bool IsDzi(const std::string& path) {
    if (Lower(fs::path(path).extension().string()) == ".dzi") return true;
    std::error_code ec;
    if (!fs::is_directory(path, ec)) return false;
    std::string why;
    return ResolveDzi(path, &why).has_value();
}

}  // namespace softcam
