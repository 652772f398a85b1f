// OpenEXR structure validation (DECISIONS D22). See exr_validate.h.
//
// The layout follows "The OpenEXR File Layout" (openexr.com): magic 20000630, a version word
// (version 2 plus flag bits), one header (or, for multi-part files, several headers and an empty
// one) made of attributes `name\0 type\0 int32-size value`, one chunk offset table per part
// (uint64 each), then the chunks. Everything is little-endian.
//
// Every read is bounds-checked against the file size; every allocation is bounded by bytes the
// file really contains; every count is checked before it drives a loop. Fields that OpenEXR's
// C++ reader consumes without checking are checked here so that it never sees an inconsistent
// header: attribute sizes of fixed-size types, channel lists that end exactly where their size
// says, preview sizes, data windows and sampling, tile descriptions, chunk counts, and every chunk
// offset and chunk header (its coordinates and packed size, and the ratio of unpacked to packed
// size, which no codec can push past a known bound).
#include "core/exr_validate.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <set>

#include "core/error.h"

namespace softcam::exr {
namespace {

constexpr uint32_t kMagic = 20000630;
constexpr uint32_t kVersionMask = 0xff;
constexpr uint32_t kTiledFlag = 0x200;
constexpr uint32_t kLongNamesFlag = 0x400;
constexpr uint32_t kNonImageFlag = 0x800;
constexpr uint32_t kMultiPartFlag = 0x1000;
constexpr uint32_t kKnownFlags = kTiledFlag | kLongNamesFlag | kNonImageFlag | kMultiPartFlag;

/// No single header attribute may be larger than this (a preview image of 4 Mpx fits).
constexpr int64_t kMaxAttributeBytes = int64_t{64} << 20;

/// Scanlines per chunk for each compression (OpenEXR's numLinesInBuffer).
constexpr std::array<int, 10> kLinesPerChunk = {1, 1, 1, 16, 32, 16, 32, 32, 32, 256};
constexpr std::array<const char*, 10> kCompressionNames = {
    "none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"};

/// Largest ratio of unpacked to packed bytes that each codec can produce for one chunk, with
/// margin: RLE emits at least 2 bytes per 128; deflate at least 1 per 1032 (PXR24 first drops
/// float32 to 24 bits); PIZ's Huffman coder at least 10 bits per 255 run-length-coded values;
/// B44A at least 3 bytes per 32; DWA codes each 8x8 block as one DC value (deflated) plus an
/// end-of-block AC code. Measured on constant 65536-pixel-wide images written by OpenEXR 3.1:
/// rle 64, zips 1002, zip 1028, piz 409, pxr24 1369 (float), b44a 10.7, dwaa 30803 and
/// dwab 36532 (float; half about half of that).
constexpr std::array<double, 10> kMaxRatio = {1.0,    70.0,   1100.0, 1100.0, 1100.0,
                                              1500.0, 12.0,   12.0,   80000.0, 80000.0};

int64_t FloorDiv(int64_t a, int64_t b) {
    int64_t q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
    return q;
}

/// Number of integers x in [lo, hi] with x mod s == 0.
int64_t CountMultiples(int64_t lo, int64_t hi, int64_t s) {
    if (hi < lo) return 0;
    return FloorDiv(hi, s) - FloorDiv(lo - 1, s);
}

int BytesPerSample(PixelType t) { return t == PixelType::kHalf ? 2 : 4; }

int FloorLog2(int64_t x) {
    int y = 0;
    while (x > 1) {
        ++y;
        x >>= 1;
    }
    return y;
}
int CeilLog2(int64_t x) {
    int y = 0, r = 0;
    while (x > 1) {
        if (x & 1) r = 1;
        ++y;
        x >>= 1;
    }
    return y + r;
}
int64_t LevelDim(int64_t size, int level, int rounding) {
    const int64_t b = int64_t{1} << level;
    int64_t s = size / b;
    if (rounding == 1 && s * b < size) ++s;
    return std::max<int64_t>(s, 1);
}

std::string FormatDouble(double v) {
    char buf[64];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}
std::string FormatFloat(float v) {
    char buf[64];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
}

uint32_t U32(const uint8_t* p) {
    return uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24;
}
int32_t I32(const uint8_t* p) { return static_cast<int32_t>(U32(p)); }
uint64_t U64(const uint8_t* p) { return uint64_t{U32(p)} | uint64_t{U32(p + 4)} << 32; }
float F32(const uint8_t* p) {
    const uint32_t u = U32(p);
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}
double F64(const uint8_t* p) {
    const uint64_t u = U64(p);
    double d;
    std::memcpy(&d, &u, 8);
    return d;
}

/// An open file with bounds-checked positional reads.
class FileReader {
public:
    FileReader(const std::string& path) : path_(path) {
        fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd_ < 0) {
            const int e = errno;
            if (e == ENOENT) throw IoError(path + ": file not found");
            throw IoError(path + ": cannot open: " + std::strerror(e));
        }
        struct stat st {};
        if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
            ::close(fd_);
            throw IoError(path + ": not a regular file");
        }
        size_ = static_cast<uint64_t>(st.st_size);
    }
    ~FileReader() { ::close(fd_); }
    FileReader(const FileReader&) = delete;
    FileReader& operator=(const FileReader&) = delete;

    uint64_t Size() const { return size_; }

    /// Reads exactly n bytes at offset; false when they are not all inside the file.
    bool ReadAt(uint64_t offset, void* dst, size_t n) const {
        if (offset > size_ || n > size_ - offset) return false;
        auto* out = static_cast<uint8_t*>(dst);
        size_t done = 0;
        while (done < n) {
            const ssize_t r = ::pread(fd_, out + done, n - done, static_cast<off_t>(offset + done));
            if (r < 0) {
                if (errno == EINTR) continue;
                throw IoError(path_ + ": read error: " + std::strerror(errno));
            }
            if (r == 0) return false;  // the file shrank
            done += static_cast<size_t>(r);
        }
        return true;
    }

private:
    std::string path_;
    int fd_ = -1;
    uint64_t size_ = 0;
};

/// Sequential reading of the header region through a buffer.
class HeaderStream {
public:
    HeaderStream(const FileReader& file, const std::string& path) : file_(file), path_(path) {}

    [[noreturn]] void Fail(const std::string& why) const { throw FormatError(path_ + ": " + why); }

    uint64_t Pos() const { return pos_; }
    uint64_t Remaining() const { return file_.Size() - pos_; }

    void Read(void* dst, size_t n, const char* what) {
        if (n > Remaining()) Fail(std::string("truncated file (in ") + what + ")");
        auto* out = static_cast<uint8_t*>(dst);
        while (n > 0) {
            if (pos_ < bufStart_ || pos_ >= bufStart_ + buf_.size()) Fill();
            const size_t at = static_cast<size_t>(pos_ - bufStart_);
            const size_t take = std::min(n, buf_.size() - at);
            std::memcpy(out, buf_.data() + at, take);
            out += take;
            n -= take;
            pos_ += take;
        }
    }
    uint8_t Byte(const char* what) {
        uint8_t b;
        Read(&b, 1, what);
        return b;
    }
    int32_t Int(const char* what) {
        uint8_t b[4];
        Read(b, 4, what);
        return I32(b);
    }
    /// A null-terminated name of at most maxLength characters.
    std::string Name(size_t maxLength, const char* what) {
        std::string s;
        for (;;) {
            const char c = static_cast<char>(Byte(what));
            if (c == '\0') return s;
            if (s.size() >= maxLength) Fail(std::string(what) + " is longer than allowed");
            s.push_back(c);
        }
    }
    void Skip(uint64_t n, const char* what) {
        if (n > Remaining()) Fail(std::string("truncated file (in ") + what + ")");
        pos_ += n;
    }

private:
    void Fill() {
        const uint64_t want = std::min<uint64_t>(kBuffer, file_.Size() - pos_);
        buf_.resize(static_cast<size_t>(want));
        if (!file_.ReadAt(pos_, buf_.data(), buf_.size())) Fail("truncated file");
        bufStart_ = pos_;
    }

    static constexpr uint64_t kBuffer = 64 * 1024;
    const FileReader& file_;
    const std::string& path_;
    uint64_t pos_ = 0;
    uint64_t bufStart_ = 0;
    std::vector<uint8_t> buf_;
};

/// Fixed value sizes of the attribute types OpenEXR reads without looking at the size field.
int FixedSize(const std::string& type) {
    static const std::pair<const char*, int> kSizes[] = {
        {"box2i", 16},   {"box2f", 16},     {"chromaticities", 32}, {"compression", 1},
        {"double", 8},   {"envmap", 1},     {"float", 4},           {"int", 4},
        {"keycode", 28}, {"lineOrder", 1},  {"m33f", 36},           {"m33d", 72},
        {"m44f", 64},    {"m44d", 128},     {"rational", 8},        {"tiledesc", 9},
        {"timecode", 8}, {"v2i", 8},        {"v2f", 8},             {"v2d", 16},
        {"v3i", 12},     {"v3f", 12},       {"v3d", 24},            {"deepImageState", 1}};
    for (const auto& [name, size] : kSizes) {
        if (type == name) return size;
    }
    return -1;
}

struct RawHeader {
    Part part;
    bool hasChannels = false, hasCompression = false, hasDataWindow = false,
         hasDisplayWindow = false, hasLineOrder = false, hasTiles = false, hasType = false,
         hasName = false;
    std::optional<int64_t> chunkCountAttr;
};

std::string JoinNumbers(const std::vector<std::string>& v) {
    std::string s;
    for (size_t i = 0; i < v.size(); ++i) {
        if (i) s += ", ";
        s += v[i];
    }
    return s;
}

/// Parses one attribute value (already read into `v`) into `h`.
void ParseAttribute(HeaderStream& in, RawHeader& h, const std::string& name,
                    const std::string& type, const std::vector<uint8_t>& v) {
    Part& p = h.part;
    const uint8_t* d = v.data();
    const size_t n = v.size();
    auto expectType = [&](const char* t) {
        if (type != t) in.Fail("attribute '" + name + "' has type '" + type + "', not '" + t + "'");
    };
    auto box = [&](Box& b) {
        b.xMin = I32(d);
        b.yMin = I32(d + 4);
        b.xMax = I32(d + 8);
        b.yMax = I32(d + 12);
    };

    if (name == "channels") {
        expectType("chlist");
        h.hasChannels = true;
        size_t at = 0;
        std::set<std::string> seen;
        for (;;) {
            if (at >= n) in.Fail("channel list is not terminated");
            if (d[at] == 0) {
                if (at + 1 != n) in.Fail("channel list size disagrees with its contents");
                break;
            }
            const void* nul = std::memchr(d + at, 0, n - at);
            if (nul == nullptr) in.Fail("channel list is not terminated");
            const size_t len = static_cast<const uint8_t*>(nul) - (d + at);
            if (len > 255) in.Fail("channel name is too long");
            Channel c;
            c.name.assign(reinterpret_cast<const char*>(d + at), len);
            at += len + 1;
            if (n - at < 16) in.Fail("channel list is truncated");
            const int32_t t = I32(d + at);
            if (t < 0 || t > 2) in.Fail("channel '" + c.name + "' has an invalid pixel type");
            c.type = static_cast<PixelType>(t);
            c.pLinear = d[at + 4] != 0;
            c.xSampling = I32(d + at + 8);
            c.ySampling = I32(d + at + 12);
            at += 16;
            if (!seen.insert(c.name).second) in.Fail("channel '" + c.name + "' appears twice");
            if (p.channels.size() >= static_cast<size_t>(kMaxChannels)) {
                in.Fail("implausible channel list (more than " + std::to_string(kMaxChannels) +
                        " channels)");
            }
            p.channels.push_back(std::move(c));
        }
    } else if (name == "compression") {
        expectType("compression");
        h.hasCompression = true;
        if (d[0] > 9) in.Fail("unknown compression " + std::to_string(d[0]));
        p.compression = d[0];
        p.attributes.push_back({name, type, kCompressionNames[d[0]]});
    } else if (name == "dataWindow") {
        expectType("box2i");
        h.hasDataWindow = true;
        box(p.dataWindow);
    } else if (name == "displayWindow") {
        expectType("box2i");
        h.hasDisplayWindow = true;
        box(p.displayWindow);
    } else if (name == "lineOrder") {
        expectType("lineOrder");
        h.hasLineOrder = true;
        if (d[0] > 2) in.Fail("invalid line order " + std::to_string(d[0]));
        p.lineOrder = d[0];
    } else if (name == "tiles") {
        expectType("tiledesc");
        h.hasTiles = true;
        p.tileWidth = U32(d);
        p.tileHeight = U32(d + 4);
        p.levelMode = d[8] & 0x0f;
        p.roundingMode = d[8] >> 4;
    } else if (name == "type") {
        expectType("string");
        h.hasType = true;
        p.type.assign(reinterpret_cast<const char*>(d), n);
    } else if (name == "name") {
        expectType("string");
        h.hasName = true;
        p.name.assign(reinterpret_cast<const char*>(d), n);
    } else if (name == "chunkCount") {
        expectType("int");
        h.chunkCountAttr = I32(d);
    } else if (name == "chromaticities" && type == "chromaticities") {
        color::Chromaticities c{F32(d),      F32(d + 4),  F32(d + 8),  F32(d + 12),
                                F32(d + 16), F32(d + 20), F32(d + 24), F32(d + 28)};
        const double vals[] = {c.redX,   c.redY,   c.greenX, c.greenY,
                               c.blueX,  c.blueY,  c.whiteX, c.whiteY};
        bool ok = true;
        for (double x : vals) ok = ok && std::isfinite(x) && std::fabs(x) < 100;
        if (!ok) in.Fail("invalid chromaticities");
        p.chromaticities = c;
    } else if (name == "envmap" && type == "envmap") {
        p.envmap = d[0] == 0 ? "latlong" : d[0] == 1 ? "cube" : "";
    } else if (name == "version" && type == "int") {
        // Multi-part files may carry a per-part version; only 1 is defined.
        if (I32(d) != 1) in.Fail("unsupported part version " + std::to_string(I32(d)));
    } else {
        // Other metadata, rendered as text.
        std::string value;
        bool keep = true;
        if (type == "string") {
            value.assign(reinterpret_cast<const char*>(d), n);
        } else if (type == "int") {
            value = std::to_string(I32(d));
        } else if (type == "float") {
            value = FormatFloat(F32(d));
        } else if (type == "double") {
            value = FormatDouble(F64(d));
        } else if (type == "v2i" || type == "v3i" || type == "box2i") {
            std::vector<std::string> parts;
            for (size_t i = 0; i < n; i += 4) parts.push_back(std::to_string(I32(d + i)));
            value = JoinNumbers(parts);
        } else if (type == "v2f" || type == "v3f" || type == "box2f" || type == "m33f" ||
                   type == "m44f" || type == "chromaticities") {
            std::vector<std::string> parts;
            for (size_t i = 0; i < n; i += 4) parts.push_back(FormatFloat(F32(d + i)));
            value = JoinNumbers(parts);
        } else if (type == "v2d" || type == "v3d" || type == "m33d" || type == "m44d") {
            std::vector<std::string> parts;
            for (size_t i = 0; i < n; i += 8) parts.push_back(FormatDouble(F64(d + i)));
            value = JoinNumbers(parts);
        } else if (type == "rational") {
            value = std::to_string(I32(d)) + "/" + std::to_string(U32(d + 4));
        } else if (type == "stringvector") {
            size_t at = 0;
            std::vector<std::string> items;
            while (at < n) {
                if (n - at < 4) in.Fail("attribute '" + name + "' is malformed");
                const int32_t len = I32(d + at);
                at += 4;
                if (len < 0 || static_cast<size_t>(len) > n - at) {
                    in.Fail("attribute '" + name + "' is malformed");
                }
                items.emplace_back(reinterpret_cast<const char*>(d + at), static_cast<size_t>(len));
                at += static_cast<size_t>(len);
            }
            value = JoinNumbers(items);
        } else if (type == "floatvector") {
            if (n % 4 != 0) in.Fail("attribute '" + name + "' is malformed");
            std::vector<std::string> parts;
            for (size_t i = 0; i < n && parts.size() < 64; i += 4) {
                parts.push_back(FormatFloat(F32(d + i)));
            }
            value = JoinNumbers(parts);
        } else if (type == "preview") {
            const uint64_t w = U32(d), hh = U32(d + 4);
            if (8 + w * hh * 4 != n) in.Fail("preview image size disagrees with its attribute");
            value = std::to_string(w) + "x" + std::to_string(hh);
        } else if (type == "lineOrder" || type == "compression" || type == "envmap" ||
                   type == "deepImageState") {
            value = std::to_string(d[0]);
        } else {
            keep = false;  // keycode, timecode, tiledesc, opaque types
        }
        if (keep) p.attributes.push_back({name, type, std::move(value)});
    }
}

RawHeader ReadHeader(HeaderStream& in, uint32_t flags, const uint8_t firstByte) {
    RawHeader h;
    const size_t maxName = (flags & kLongNamesFlag) ? 255 : 31;
    std::set<std::string> names;
    uint8_t lead = firstByte;  // the first byte of the attribute name, already read
    for (int count = 0;; ++count) {
        if (lead == 0) break;  // end of header
        if (count >= kMaxAttributes) in.Fail("implausible header (too many attributes)");
        std::string name(1, static_cast<char>(lead));
        {
            std::string rest = in.Name(maxName - 1, "attribute name");
            name += rest;
        }
        const std::string type = in.Name(maxName, "attribute type name");
        const int32_t size = in.Int("attribute size");
        if (size < 0) in.Fail("attribute '" + name + "' has a negative size");
        if (static_cast<uint64_t>(size) > in.Remaining()) {
            in.Fail("attribute '" + name + "' is larger than the file (truncated or corrupt)");
        }
        if (size > kMaxAttributeBytes) in.Fail("attribute '" + name + "' is implausibly large");
        if (!names.insert(name).second) in.Fail("attribute '" + name + "' appears twice");
        const int fixed = FixedSize(type);
        if (fixed >= 0 && size != fixed) {
            in.Fail("attribute '" + name + "' of type " + type + " has size " +
                    std::to_string(size) + ", not " + std::to_string(fixed));
        }
        if (type == "idmanifest" && size < 4) in.Fail("attribute '" + name + "' is malformed");
        const bool parse = fixed >= 0 || type == "string" || type == "stringvector" ||
                           type == "chlist" || type == "floatvector" || type == "preview";
        if (parse) {
            if (type == "preview" && size < 8) in.Fail("preview attribute is malformed");
            std::vector<uint8_t> value(static_cast<size_t>(size));
            in.Read(value.data(), value.size(), "attribute value");
            ParseAttribute(in, h, name, type, value);
        } else {
            in.Skip(static_cast<uint64_t>(size), "attribute value");
        }
        lead = in.Byte("header");
    }
    return h;
}

/// Checks one part's header for consistency and computes its chunk count.
void CheckPart(HeaderStream& in, RawHeader& h, uint32_t flags, bool multiPart, int index) {
    Part& p = h.part;
    const std::string where = multiPart ? "part " + std::to_string(index) + ": " : "";
    auto fail = [&](const std::string& why) { in.Fail(where + why); };

    if (multiPart || h.hasType) {
        if (!h.hasType) fail("missing 'type' attribute");
        if (p.type == "deepscanline" || p.type == "deeptile") {
            fail("deep images are not supported");
        }
        if (p.type != "scanlineimage" && p.type != "tiledimage") {
            fail("unknown part type '" + p.type + "'");
        }
    }
    if (multiPart) {
        if (!h.hasName) fail("missing 'name' attribute");
        if (!h.chunkCountAttr) fail("missing 'chunkCount' attribute");
        p.tiled = p.type == "tiledimage";
    } else {
        p.tiled = (flags & kTiledFlag) != 0;
        if (h.hasType && p.tiled != (p.type == "tiledimage")) {
            fail("'type' attribute disagrees with the version flags");
        }
        if (p.type.empty()) p.type = p.tiled ? "tiledimage" : "scanlineimage";
    }
    if (!h.hasChannels) fail("missing 'channels' attribute");
    if (!h.hasCompression) fail("missing 'compression' attribute");
    if (!h.hasDataWindow) fail("missing 'dataWindow' attribute");
    if (!h.hasDisplayWindow) fail("missing 'displayWindow' attribute");
    if (!h.hasLineOrder) fail("missing 'lineOrder' attribute");
    if (p.tiled && !h.hasTiles) fail("tiled image without a 'tiles' attribute");
    if (p.channels.empty()) fail("implausible channel list (no channels)");

    const Box& dw = p.dataWindow;
    const Box& dsp = p.displayWindow;
    for (int64_t c : {dw.xMin, dw.yMin, dw.xMax, dw.yMax, dsp.xMin, dsp.yMin, dsp.xMax, dsp.yMax}) {
        if (c < -kMaxCoordinate || c > kMaxCoordinate) fail("absurd data or display window");
    }
    if (dw.xMax < dw.xMin || dw.yMax < dw.yMin) fail("invalid data window");
    if (dsp.xMax < dsp.xMin || dsp.yMax < dsp.yMin) fail("invalid display window");
    const int64_t width = dw.Width(), height = dw.Height();
    if (width > kMaxDimension || height > kMaxDimension) {
        fail("absurd dimensions " + std::to_string(width) + "x" + std::to_string(height));
    }
    for (const Attribute& a : p.attributes) {
        if (a.name == "pixelAspectRatio" && a.type == "float") {
            const double r = std::strtod(a.value.c_str(), nullptr);
            if (!(r >= 1e-6 && r <= 1e6)) fail("invalid pixel aspect ratio");
        }
    }

    for (const Channel& c : p.channels) {
        if (c.xSampling < 1 || c.ySampling < 1 || c.xSampling > width || c.ySampling > height) {
            fail("channel '" + c.name + "' has invalid sampling");
        }
        if (p.tiled && (c.xSampling != 1 || c.ySampling != 1)) {
            fail("channel '" + c.name + "' is subsampled in a tiled image");
        }
        if (dw.xMin % c.xSampling != 0 || dw.yMin % c.ySampling != 0 ||
            width % c.xSampling != 0 || height % c.ySampling != 0) {
            fail("channel '" + c.name + "' sampling does not divide the data window");
        }
    }

    uint64_t count = 0;
    if (p.tiled) {
        if (p.tileWidth < 1 || p.tileHeight < 1 || p.tileWidth > kMaxTileSize ||
            p.tileHeight > kMaxTileSize) {
            fail("invalid tile size " + std::to_string(p.tileWidth) + "x" +
                 std::to_string(p.tileHeight));
        }
        if (p.levelMode > 2) fail("invalid tile level mode");
        if (p.roundingMode > 1) fail("invalid tile rounding mode");
        switch (p.levelMode) {
            case 0: p.numXLevels = p.numYLevels = 1; break;
            case 1: {
                const int64_t m = std::max(width, height);
                p.numXLevels = p.numYLevels =
                    (p.roundingMode ? CeilLog2(m) : FloorLog2(m)) + 1;
                break;
            }
            default:
                p.numXLevels = (p.roundingMode ? CeilLog2(width) : FloorLog2(width)) + 1;
                p.numYLevels = (p.roundingMode ? CeilLog2(height) : FloorLog2(height)) + 1;
        }
        int64_t bytesPerPixel = 0;
        for (const Channel& c : p.channels) bytesPerPixel += BytesPerSample(c.type);
        const uint64_t tileBytes =
            static_cast<uint64_t>(p.tileWidth * p.tileHeight) * static_cast<uint64_t>(bytesPerPixel);
        if (tileBytes > kMaxTileBytes) {
            fail("implausible tile size (" + std::to_string(p.tileWidth) + "x" +
                 std::to_string(p.tileHeight) + ", " + std::to_string(tileBytes) + " bytes)");
        }
        p.maxChunkUnpackedBytes = tileBytes;
        auto tilesIn = [&](int lx, int ly) {
            const int64_t lw = LevelDim(width, lx, p.roundingMode);
            const int64_t lh = LevelDim(height, ly, p.roundingMode);
            return static_cast<uint64_t>((lw + p.tileWidth - 1) / p.tileWidth) *
                   static_cast<uint64_t>((lh + p.tileHeight - 1) / p.tileHeight);
        };
        if (p.levelMode == 2) {
            for (int ly = 0; ly < p.numYLevels; ++ly) {
                for (int lx = 0; lx < p.numXLevels; ++lx) count += tilesIn(lx, ly);
            }
        } else {
            for (int l = 0; l < p.numXLevels; ++l) count += tilesIn(l, l);
        }
    } else {
        const int lpc = kLinesPerChunk[static_cast<size_t>(p.compression)];
        count = static_cast<uint64_t>((height + lpc - 1) / lpc);
        uint64_t rowBytes = 0;  // upper bound for one chunk: every channel's full rows
        for (const Channel& c : p.channels) {
            rowBytes += static_cast<uint64_t>(width / c.xSampling) *
                        static_cast<uint64_t>(BytesPerSample(c.type));
        }
        const uint64_t chunkBytes = rowBytes * static_cast<uint64_t>(std::min<int64_t>(lpc, height));
        if (chunkBytes > kMaxChunkBytes) {
            fail("implausible scanline block size (" + std::to_string(chunkBytes) + " bytes)");
        }
        p.maxChunkUnpackedBytes = chunkBytes;
    }
    if (h.chunkCountAttr && static_cast<uint64_t>(*h.chunkCountAttr) != count) {
        fail("'chunkCount' attribute (" + std::to_string(*h.chunkCountAttr) +
             ") disagrees with the image size (" + std::to_string(count) + " chunks)");
    }
    p.chunkCount = count;
}

/// Unpacked size of scanline chunk `i` of part `p`.
uint64_t ScanlineChunkBytes(const Part& p, uint64_t i, int64_t* firstY) {
    const int lpc = kLinesPerChunk[static_cast<size_t>(p.compression)];
    const int64_t y0 = p.dataWindow.yMin + static_cast<int64_t>(i) * lpc;
    const int64_t y1 = std::min(y0 + lpc - 1, p.dataWindow.yMax);
    *firstY = y0;
    uint64_t bytes = 0;
    for (const Channel& c : p.channels) {
        const int64_t lines = CountMultiples(y0, y1, c.ySampling);
        const int64_t samples = CountMultiples(p.dataWindow.xMin, p.dataWindow.xMax, c.xSampling);
        bytes += static_cast<uint64_t>(lines * samples) * static_cast<uint64_t>(BytesPerSample(c.type));
    }
    return bytes;
}

/// Reads the offset table of part `index` and checks every chunk it points to.
void CheckChunks(const FileReader& file, HeaderStream& in, const Part& p, int index,
                 bool multiPart, const std::vector<uint64_t>& offsets, uint64_t dataStart) {
    const std::string where = multiPart ? "part " + std::to_string(index) + ": " : "";
    auto fail = [&](const std::string& why) { in.Fail(where + why); };
    const uint64_t fileSize = file.Size();
    int64_t bytesPerPixel = 0;
    for (const Channel& c : p.channels) bytesPerPixel += BytesPerSample(c.type);

    uint64_t chunk = 0;
    auto check = [&](uint64_t unpacked, const int32_t* expect, int nExpect) {
        const uint64_t offset = offsets[chunk];
        const std::string which = "chunk " + std::to_string(chunk);
        if (offset == 0) fail("broken chunk table (" + which + " missing: incomplete file)");
        const size_t headerBytes = static_cast<size_t>(4 * (nExpect + 1) + (multiPart ? 4 : 0));
        if (offset < dataStart || offset >= fileSize || headerBytes > fileSize - offset) {
            fail("broken chunk table (" + which + " offset " + std::to_string(offset) +
                 " outside the file)");
        }
        uint8_t buf[28];
        if (!file.ReadAt(offset, buf, headerBytes)) fail("truncated file (" + which + ")");
        const uint8_t* q = buf;
        if (multiPart) {
            if (I32(q) != index) fail("broken chunk table (" + which + " belongs to another part)");
            q += 4;
        }
        for (int k = 0; k < nExpect; ++k) {
            if (I32(q + 4 * k) != expect[k]) {
                fail("broken chunk table (" + which + " has unexpected coordinates)");
            }
        }
        const int32_t packed = I32(q + 4 * nExpect);
        if (packed <= 0) fail(which + " has an invalid size");
        if (static_cast<uint64_t>(packed) > fileSize - offset - headerBytes) {
            fail("truncated file (" + which + " extends past the end)");
        }
        if (static_cast<uint64_t>(packed) > unpacked) {
            fail(which + " holds more bytes than its pixels need");
        }
        const double ratio = static_cast<double>(unpacked) / static_cast<double>(packed);
        if (static_cast<uint64_t>(packed) < unpacked &&
            ratio > kMaxRatio[static_cast<size_t>(p.compression)]) {
            fail(which + " claims " + std::to_string(unpacked) + " bytes of pixels from " +
                 std::to_string(packed) + " compressed bytes, more than " +
                 CompressionName(p.compression) + " compression can hold");
        }
        ++chunk;
    };

    if (p.tiled) {
        auto level = [&](int lx, int ly) {
            const int64_t lw = LevelDim(p.dataWindow.Width(), lx, p.roundingMode);
            const int64_t lh = LevelDim(p.dataWindow.Height(), ly, p.roundingMode);
            const int64_t nx = (lw + p.tileWidth - 1) / p.tileWidth;
            const int64_t ny = (lh + p.tileHeight - 1) / p.tileHeight;
            for (int64_t ty = 0; ty < ny; ++ty) {
                for (int64_t tx = 0; tx < nx; ++tx) {
                    const int64_t tw = std::min(p.tileWidth, lw - tx * p.tileWidth);
                    const int64_t th = std::min(p.tileHeight, lh - ty * p.tileHeight);
                    const int32_t expect[4] = {static_cast<int32_t>(tx), static_cast<int32_t>(ty),
                                               lx, ly};
                    check(static_cast<uint64_t>(tw * th * bytesPerPixel), expect, 4);
                }
            }
        };
        if (p.levelMode == 2) {
            for (int ly = 0; ly < p.numYLevels; ++ly) {
                for (int lx = 0; lx < p.numXLevels; ++lx) level(lx, ly);
            }
        } else {
            for (int l = 0; l < p.numXLevels; ++l) level(l, l);
        }
    } else {
        for (uint64_t i = 0; i < p.chunkCount; ++i) {
            int64_t y0 = 0;
            const uint64_t unpacked = ScanlineChunkBytes(p, i, &y0);
            const int32_t expect[1] = {static_cast<int32_t>(y0)};
            check(unpacked, expect, 1);
        }
    }
}

}  // namespace

int Part::MipLevels() const {
    if (!tiled || levelMode == 0) return 1;
    if (levelMode == 1) return numXLevels;
    return std::min(numXLevels, numYLevels);
}

std::pair<int64_t, int64_t> Part::LevelSize(int level) const {
    if (level <= 0 || !tiled) return {dataWindow.Width(), dataWindow.Height()};
    return {LevelDim(dataWindow.Width(), level, roundingMode),
            LevelDim(dataWindow.Height(), level, roundingMode)};
}

std::string CompressionName(int compression) {
    if (compression < 0 || compression > 9) return "unknown";
    return kCompressionNames[static_cast<size_t>(compression)];
}

bool HasExrMagic(const std::string& path) {
    FileReader file(path);
    uint8_t b[4];
    if (!file.ReadAt(0, b, 4)) return false;
    return U32(b) == kMagic;
}

File ValidateExr(const std::string& path) {
    FileReader file(path);
    HeaderStream in(file, path);
    File result;
    result.fileSize = file.Size();

    uint8_t start[8];
    if (file.Size() < 8) in.Fail("not an OpenEXR file (too short)");
    in.Read(start, 8, "file header");
    if (U32(start) != kMagic) in.Fail("not an OpenEXR file (bad magic number)");
    const uint32_t version = U32(start + 4);
    if ((version & kVersionMask) != 2) {
        in.Fail("unsupported OpenEXR version " + std::to_string(version & kVersionMask));
    }
    const uint32_t flags = version & ~kVersionMask;
    if (flags & ~kKnownFlags) in.Fail("unknown OpenEXR version flags");
    if (flags & kNonImageFlag) in.Fail("deep images are not supported");
    result.multiPart = (flags & kMultiPartFlag) != 0;
    if (result.multiPart && (flags & kTiledFlag)) in.Fail("invalid version flags");

    // Headers.
    std::vector<RawHeader> headers;
    if (!result.multiPart) {
        headers.push_back(ReadHeader(in, flags, in.Byte("header")));
    } else {
        for (;;) {
            const uint8_t lead = in.Byte("header");
            if (lead == 0) break;  // the empty header ends the list
            if (headers.size() >= static_cast<size_t>(kMaxParts)) {
                in.Fail("implausible multi-part file (more than " + std::to_string(kMaxParts) +
                        " parts)");
            }
            headers.push_back(ReadHeader(in, flags, lead));
        }
        if (headers.empty()) in.Fail("multi-part file without parts");
        std::set<std::string> names;
        for (const RawHeader& h : headers) {
            if (!names.insert(h.part.name).second) in.Fail("two parts have the same name");
        }
    }
    for (size_t i = 0; i < headers.size(); ++i) {
        CheckPart(in, headers[i], flags, result.multiPart, static_cast<int>(i));
    }

    // Offset tables: chunkCount uint64 per part, each part's right after the previous one's.
    std::vector<std::vector<uint64_t>> tables;
    for (const RawHeader& h : headers) {
        const uint64_t count = h.part.chunkCount;
        if (count > in.Remaining() / 8) {
            in.Fail("truncated file or absurd size: the chunk table of " + std::to_string(count) +
                    " entries does not fit in the file");
        }
        std::vector<uint8_t> raw(static_cast<size_t>(count * 8));
        in.Read(raw.data(), raw.size(), "chunk table");
        std::vector<uint64_t> table(static_cast<size_t>(count));
        for (size_t k = 0; k < table.size(); ++k) table[k] = U64(raw.data() + 8 * k);
        tables.push_back(std::move(table));
    }
    const uint64_t dataStart = in.Pos();
    for (size_t i = 0; i < headers.size(); ++i) {
        CheckChunks(file, in, headers[i].part, static_cast<int>(i), result.multiPart, tables[i],
                    dataStart);
    }
    for (RawHeader& h : headers) result.parts.push_back(std::move(h.part));
    return result;
}

const Channel* FindChannel(const Part& p, const std::string& name) {
    for (const Channel& c : p.channels) {
        if (c.name == name) return &c;
    }
    return nullptr;
}

namespace {
std::string AlphaName(const Part& p, const std::string& prefix) {
    return FindChannel(p, prefix + "A") ? prefix + "A" : "";
}
}  // namespace

std::optional<ChannelPick> PickChannels(const Part& p) {
    ChannelPick pick;
    if (FindChannel(p, "R") && FindChannel(p, "G") && FindChannel(p, "B")) {
        pick.r = "R", pick.g = "G", pick.b = "B", pick.a = AlphaName(p, "");
        return pick;
    }
    if (FindChannel(p, "Y")) {
        pick.grey = true;
        pick.r = "Y";
        pick.a = AlphaName(p, "");
        pick.yc = FindChannel(p, "RY") && FindChannel(p, "BY");
        return pick;
    }
    // Layered files ("diffuse.R", ...): the first layer with all three colour channels.
    for (const Channel& c : p.channels) {
        const std::string& n = c.name;
        if (n.size() > 2 && n.compare(n.size() - 2, 2, ".R") == 0) {
            const std::string prefix = n.substr(0, n.size() - 1);
            if (FindChannel(p, prefix + "G") && FindChannel(p, prefix + "B")) {
                pick.r = prefix + "R", pick.g = prefix + "G", pick.b = prefix + "B";
                pick.a = AlphaName(p, prefix);
                return pick;
            }
        }
    }
    if (p.channels.size() == 1) {
        pick.grey = true;
        pick.r = p.channels[0].name;
        return pick;
    }
    return std::nullopt;
}

}  // namespace softcam::exr
