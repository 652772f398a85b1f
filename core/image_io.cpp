// Image reading and writing (DECISIONS D6, D7, D21, D22). See image_io.h.
//
// OpenEXR files never reach OpenImageIO: they are recognised by their magic number (whatever
// their name), validated structurally by exr_validate.cpp, and only then decoded with OpenEXR's
// C++ API into the float RGBA buffer directly (tiled parts through TiledInputPart, so no
// row-of-tiles cache whose size depends on the image width). Everything else goes through
// OpenImageIO's ImageInput, with alpha kept unassociated so that premultiplication happens
// here, in linear light, after the exact sRGB decode.
#include "core/image_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <ImfChannelList.h>
#include <ImfChromaticities.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputPart.h>
#include <ImfMultiPartInputFile.h>
#include <ImfOutputFile.h>
#include <ImfRgbaFile.h>
#include <ImfStandardAttributes.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>
#include <ImfTiledInputPart.h>
#include <half.h>

#include <OpenImageIO/imageio.h>
#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <mutex>
#include <thread>
#include <tuple>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/exr_validate.h"
#include "core/icc_profile.h"

namespace softcam {

namespace fs = std::filesystem;

namespace {

constexpr float kHalfMax = 65504.0f;

/// Threads OpenEXR may use to decode one file.
int ExrThreads() {
    static const int threads = [] {
        const unsigned n = std::thread::hardware_concurrency();
        const int t = static_cast<int>(std::clamp(n, 1u, 8u));
        Imf::setGlobalThreadCount(t);
        return t;
    }();
    return threads;
}

std::string MiB(uint64_t bytes) {
    return std::to_string((bytes + (uint64_t{1} << 20) - 1) >> 20) + " MiB";
}

/// D6 on n channel values; returns the number of values replaced.
uint64_t SanitizeValues(float* p, size_t n) {
    uint64_t count = 0;
    for (size_t i = 0; i < n; ++i) {
        const float v = p[i];
        if (std::isnan(v)) {
            p[i] = 0.0f;
            ++count;
        } else if (v > kHalfMax) {
            p[i] = kHalfMax;
            ++count;
        } else if (v < -kHalfMax) {
            p[i] = -kHalfMax;
            ++count;
        }
    }
    return count;
}

/// D6 on every channel value of the image; returns the number of values replaced.
uint64_t Sanitize(ImageRGBA& image) {
    return SanitizeValues(image.Data(), image.PixelCount() * ImageRGBA::kChannels);
}

/// Throws IoError when the file is missing or cannot be opened for reading.
void CheckReadable(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        const int e = errno;
        if (e == ENOENT || e == ENOTDIR) throw IoError(path + ": file not found");
        throw IoError(path + ": cannot open: " + std::strerror(e));
    }
    struct stat st {};
    const bool regular = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode);
    ::close(fd);
    if (!regular) throw IoError(path + ": not a regular file");
}

std::string LowerExtension(const std::string& path) {
    std::string ext = fs::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return ext;
}

// ------------------------------------------------------------------------------------------
// OpenEXR

std::string PixelTypeName(exr::PixelType t) {
    switch (t) {
        case exr::PixelType::kHalf: return "half";
        case exr::PixelType::kFloat: return "float";
        default: return "uint";
    }
}

ImageInfo ExrInfo(const std::string& path, const exr::File& file) {
    const exr::Part& p = file.parts.front();
    ImageInfo info;
    info.path = path;
    info.format = "openexr";
    info.width = static_cast<int>(p.dataWindow.Width());
    info.height = static_cast<int>(p.dataWindow.Height());
    info.channels = static_cast<int>(p.channels.size());
    const std::optional<exr::ChannelPick> pick = exr::PickChannels(p);
    info.hasAlpha = pick ? !pick->a.empty() : exr::FindChannel(p, "A") != nullptr;
    // The pixel type of the colour channels (the widest when they differ).
    const exr::Channel* typed = pick ? exr::FindChannel(p, pick->r) : &p.channels.front();
    exr::PixelType type = typed->type;
    if (pick && !pick->grey) {
        for (const std::string* n : {&pick->g, &pick->b}) {
            const exr::PixelType t = exr::FindChannel(p, *n)->type;
            if (t == exr::PixelType::kFloat || (t == exr::PixelType::kUint && type == exr::PixelType::kHalf)) {
                type = t;
            }
        }
    }
    info.pixelType = PixelTypeName(type);
    info.tiled = p.tiled;
    info.tileWidth = p.tiled ? static_cast<int>(p.tileWidth) : 0;
    info.tileHeight = p.tiled ? static_cast<int>(p.tileHeight) : 0;
    info.mipLevels = p.MipLevels();
    info.chromaticities = p.chromaticities;
    info.colorSpace = "Linear";
    info.srgbEncoded = false;
    info.envmap = p.envmap;
    for (const exr::Attribute& a : p.attributes) info.attributes[a.name] = a.value;
    if (file.parts.size() > 1) info.attributes["openexr:parts"] = std::to_string(file.parts.size());
    auto box = [](const exr::Box& b) {
        return std::to_string(b.xMin) + ", " + std::to_string(b.yMin) + ", " + std::to_string(b.xMax) + ", " +
               std::to_string(b.yMax);
    };
    info.attributes["dataWindow"] = box(p.dataWindow);
    info.attributes["displayWindow"] = box(p.displayWindow);
    if (p.tiled) {
        info.attributes["openexr:levelmode"] =
            p.levelMode == 0 ? "one level" : p.levelMode == 1 ? "mipmap" : "ripmap";
        info.attributes["openexr:roundingmode"] = p.roundingMode == 0 ? "down" : "up";
    }
    return info;
}

/// Float RGBA slices for the picked channels over `box` (data window coordinates; `base` holds
/// box.min, rows `ys` bytes apart). Grey lands in R only (the caller copies it to G and B).
Imf::FrameBuffer ExrFrameBuffer(const exr::ChannelPick& pick, char* base, const Imath::Box2i& box, size_t ys) {
    const size_t xs = 4 * sizeof(float);
    Imf::FrameBuffer fb;
    fb.insert(pick.r, Imf::Slice::Make(Imf::FLOAT, base, box, xs, ys, 1, 1, 0.0));
    if (!pick.grey) {
        fb.insert(pick.g, Imf::Slice::Make(Imf::FLOAT, base + 4, box, xs, ys, 1, 1, 0.0));
        fb.insert(pick.b, Imf::Slice::Make(Imf::FLOAT, base + 8, box, xs, ys, 1, 1, 0.0));
    }
    // A missing alpha channel is filled with 1 by OpenEXR.
    fb.insert(pick.a.empty() ? std::string("A") : pick.a, Imf::Slice::Make(Imf::FLOAT, base + 12, box, xs, ys, 1, 1, 1.0));
    return fb;
}

LoadedImage ReadExr(const std::string& path, const ReadOptions& options) {
    const exr::File file = exr::ValidateExr(path);
    const exr::Part& p = file.parts.front();
    LoadedImage result;
    result.info = ExrInfo(path, file);

    const std::optional<exr::ChannelPick> pick = exr::PickChannels(p);
    if (!pick) {
        std::string names;
        for (const exr::Channel& c : p.channels) names += (names.empty() ? "" : ", ") + c.name;
        throw FormatError(path + ": no R, G, B or Y channels to read (channels: " + names + ")");
    }
    if (pick->yc && file.multiPart) {
        throw FormatError(path + ": luminance/chroma images in multi-part files are not supported");
    }
    for (const std::string* n : {&pick->r, &pick->g, &pick->b, &pick->a}) {
        if (n->empty() || pick->yc) continue;
        const exr::Channel* c = exr::FindChannel(p, *n);
        if (c->xSampling != 1 || c->ySampling != 1) {
            throw FormatError(path + ": subsampled channel '" + *n + "' is not supported");
        }
    }
    const int levels = p.MipLevels();
    if (options.mipLevel < 0 || options.mipLevel >= levels) {
        throw UsageError(path + ": mip level " + std::to_string(options.mipLevel) +
                         " does not exist (the file has " + std::to_string(levels) + ")");
    }
    if (pick->yc && options.mipLevel != 0) {
        throw FormatError(path + ": mip levels of luminance/chroma images are not supported");
    }
    const auto [lw, lh] = p.LevelSize(options.mipLevel);

    // Memory: the float RGBA result, plus OpenEXR's chunk buffers (packed data, unpacked data
    // and codec scratch, for two chunks per thread, or one without threads), plus the half
    // RGBA copy of the luminance/chroma path. Files with huge chunks decode with fewer threads.
    constexpr uint64_t kChunkBudget = uint64_t{256} << 20;
    const uint64_t perChunk = 3 * std::max<uint64_t>(p.maxChunkUnpackedBytes, 1);
    int threads = ExrThreads();
    while (threads > 0 && perChunk * 2 * static_cast<uint64_t>(threads) > kChunkBudget) --threads;
    const uint64_t outBytes = static_cast<uint64_t>(lw) * static_cast<uint64_t>(lh) * 16;
    const uint64_t estimate = outBytes + perChunk * std::max<uint64_t>(1, 2 * static_cast<uint64_t>(threads)) +
                              (pick->yc ? outBytes / 2 : 0);
    if (estimate > options.maxDecodedBytes) {
        throw FormatError(path + ": decoding " + std::to_string(lw) + "x" + std::to_string(lh) +
                          " pixels needs about " + MiB(estimate) + ", more than the limit of " +
                          MiB(options.maxDecodedBytes));
    }

    try {
        result.pixels = ImageRGBA(static_cast<int>(lw), static_cast<int>(lh));
        const Imath::Box2i box(
            Imath::V2i(static_cast<int>(p.dataWindow.xMin), static_cast<int>(p.dataWindow.yMin)),
            Imath::V2i(static_cast<int>(p.dataWindow.xMin + lw - 1),
                       static_cast<int>(p.dataWindow.yMin + lh - 1)));
        if (pick->yc) {
            Imf::RgbaInputFile in(path.c_str(), threads);
            std::vector<Imf::Rgba> buffer(static_cast<size_t>(lw) * static_cast<size_t>(lh));
            // Base pointer for data window coordinates, computed without pointer overflow.
            const intptr_t origin = static_cast<intptr_t>(box.min.y) * static_cast<intptr_t>(lw) +
                                    static_cast<intptr_t>(box.min.x);
            auto* base = reinterpret_cast<Imf::Rgba*>(
                reinterpret_cast<uintptr_t>(buffer.data()) -
                static_cast<uintptr_t>(origin * static_cast<intptr_t>(sizeof(Imf::Rgba))));
            in.setFrameBuffer(base, 1, static_cast<size_t>(lw));
            in.readPixels(box.min.y, box.max.y);
            float* out = result.pixels.Data();
            for (const Imf::Rgba& px : buffer) {
                out[0] = px.r, out[1] = px.g, out[2] = px.b;
                out[3] = pick->a.empty() ? 1.0f : static_cast<float>(px.a);
                out += 4;
            }
        } else {
            Imf::MultiPartInputFile in(path.c_str(), threads, /*reconstructChunkOffsetTable=*/false);
            char* base = reinterpret_cast<char*>(result.pixels.Data());
            const size_t ys = 4 * sizeof(float) * static_cast<size_t>(lw);
            const Imf::FrameBuffer fb = ExrFrameBuffer(*pick, base, box, ys);
            if (p.tiled) {
                Imf::TiledInputPart part(in, 0);
                part.setFrameBuffer(fb);
                const int l = options.mipLevel;
                part.readTiles(0, part.numXTiles(l) - 1, 0, part.numYTiles(l) - 1, l, l);
            } else {
                Imf::InputPart part(in, 0);
                part.setFrameBuffer(fb);
                part.readPixels(box.min.y, box.max.y);
            }
            if (pick->grey) {
                float* px = result.pixels.Data();
                for (size_t i = 0; i < result.pixels.PixelCount(); ++i, px += 4) px[1] = px[2] = px[0];
            }
        }
    } catch (const std::bad_alloc&) {
        throw FormatError(path + ": out of memory while decoding");
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw FormatError(path + ": " + e.what());
    }
    result.sanitizedCount = Sanitize(result.pixels);
    return result;
}

// ------------------------------------------------------------------------------------------
// Everything else, through OpenImageIO

/// How the integer code values of a file map to linear light. kIcc: each channel through its
/// own tone curve of the embedded ICC profile.
enum class Encoding { kLinear, kSrgb, kGamma, kIcc };

/// The embedded ICC profile of a file (OpenImageIO's `ICCProfile`), or no bytes.
std::vector<uint8_t> IccBytes(const OIIO::ImageSpec& spec) {
    std::vector<uint8_t> out;
    if (const OIIO::ParamValue* icc = spec.find_attribute("ICCProfile")) {
        if (icc->type().basetype == OIIO::TypeDesc::UINT8 || icc->type().basetype == OIIO::TypeDesc::INT8) {
            const auto* bytes = static_cast<const uint8_t*>(icc->data());
            out.assign(bytes, bytes + icc->type().numelements() * icc->nvalues());
        }
    }
    return out;
}

/// How an embedded ICC profile decodes integer code values (D21), parsed once per profile.
struct IccDecoding {
    bool usable = false;  ///< an RGB matrix/TRC profile with three readable tone curves
    bool srgb = false;    ///< ... that match the sRGB curve: decoded with the exact sRGB table
    std::array<IccToneCurve, 3> curves;
    /// Per-channel tables for 8- and 16-bit code values, built on first use (under the mutex).
    std::shared_ptr<const std::array<std::vector<float>, 3>> tables[2];
};

std::mutex& IccMutex() {
    static std::mutex mutex;
    return mutex;
}

/// The decoding of a profile; nullptr when the file has none. Garbage bytes give an unusable
/// decoding (lcms2 refuses them: D22), never an exception.
std::shared_ptr<IccDecoding> IccDecodingOf(const OIIO::ImageSpec& spec) {
    std::vector<uint8_t> bytes = IccBytes(spec);
    if (bytes.empty()) return nullptr;
    // A few profiles at a time (one per input, in practice), compared by their bytes.
    static std::vector<std::pair<std::vector<uint8_t>, std::shared_ptr<IccDecoding>>> cache;
    auto find = [&]() -> std::shared_ptr<IccDecoding> {
        for (const auto& [key, value] : cache) {
            if (key.size() == bytes.size() && std::equal(key.begin(), key.end(), bytes.begin())) return value;
        }
        return nullptr;
    };
    {
        std::lock_guard<std::mutex> lock(IccMutex());
        if (std::shared_ptr<IccDecoding> d = find()) return d;
    }
    auto d = std::make_shared<IccDecoding>();
    if (const std::optional<IccColorSpace> cs = ParseIccProfile(bytes); cs && cs->curves) {
        d->usable = true;
        d->srgb = cs->srgbCurve;
        d->curves = *cs->curves;
    }
    std::lock_guard<std::mutex> lock(IccMutex());
    if (std::shared_ptr<IccDecoding> other = find()) return other;  // parsed meanwhile by another thread
    if (cache.size() >= 16) cache.erase(cache.begin());  // holders keep theirs (shared_ptr)
    cache.emplace_back(std::move(bytes), d);
    return d;
}

/// Exact per-channel decoding tables of a usable profile for 8- or 16-bit code values: entry i
/// of channel c is curves[c].Eval(i / (2^bits - 1)) rounded to float once, deterministic (D2).
std::shared_ptr<const std::array<std::vector<float>, 3>> IccTables(IccDecoding& d, int bits) {
    std::lock_guard<std::mutex> lock(IccMutex());
    auto& t = d.tables[bits == 8 ? 0 : 1];
    if (!t) {
        auto tables = std::make_shared<std::array<std::vector<float>, 3>>();
        const int n = 1 << bits;
        for (size_t c = 0; c < 3; ++c) {
            (*tables)[c].resize(static_cast<size_t>(n));
            for (int i = 0; i < n; ++i) {
                const double v = static_cast<double>(i) / (n - 1);
                (*tables)[c][static_cast<size_t>(i)] = static_cast<float>(d.curves[c].Eval(v));
            }
        }
        t = std::move(tables);
    }
    return t;
}

/// `icc` receives the profile's decoding when the result is kIcc.
Encoding EncodingOf(const OIIO::ImageSpec& spec, float* gamma, std::shared_ptr<IccDecoding>* icc = nullptr) {
    const OIIO::TypeDesc f = spec.format;
    const bool integer = f.basetype != OIIO::TypeDesc::FLOAT && f.basetype != OIIO::TypeDesc::HALF &&
                         f.basetype != OIIO::TypeDesc::DOUBLE;
    if (!integer) return Encoding::kLinear;
    // D21: an embedded RGB matrix/TRC profile says how the code values decode, ahead of
    // oiio:ColorSpace (PNG: iCCP overrides gAMA). Grey data, LUT-based, grey and unreadable
    // profiles keep the decoding below (the sRGB curve unless the file says otherwise).
    const int colour = spec.nchannels - (spec.alpha_channel >= 0 && spec.alpha_channel < spec.nchannels ? 1 : 0);
    if (colour >= 3) {
        if (std::shared_ptr<IccDecoding> d = IccDecodingOf(spec); d && d->usable) {
            if (d->srgb) return Encoding::kSrgb;
            if (icc) *icc = std::move(d);
            return Encoding::kIcc;
        }
    }
    std::string cs = spec.get_string_attribute("oiio:ColorSpace");
    std::transform(cs.begin(), cs.end(), cs.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (cs == "linear" || cs == "scene_linear" || cs == "lin_srgb" || cs == "lin_rec709") {
        return Encoding::kLinear;
    }
    if (cs.rfind("gamma", 0) == 0) {
        const float g = spec.get_float_attribute("oiio:Gamma", 2.2f);
        // A PNG gAMA of 1/2.2 is what the PNG specification has sRGB writers emit beside (or
        // instead of) the sRGB chunk: decode it with the sRGB curve.
        if (std::fabs(g - 2.2f) < 0.01f) return Encoding::kSrgb;
        if (g > 0.1f && g < 10.0f) {
            *gamma = g;
            return Encoding::kGamma;
        }
    }
    return Encoding::kSrgb;
}

/// Exact decoding tables for 8- and 16-bit code values.
const std::vector<float>& DecodeTable(int bits, Encoding e, float gamma) {
    static std::mutex mutex;
    static std::map<std::tuple<int, int, float>, std::vector<float>> tables;
    std::lock_guard<std::mutex> lock(mutex);
    auto& t = tables[{bits, static_cast<int>(e), e == Encoding::kGamma ? gamma : 0.0f}];
    if (t.empty()) {
        const int n = 1 << bits;
        t.resize(static_cast<size_t>(n));
        for (int i = 0; i < n; ++i) {
            const double v = static_cast<double>(i) / (n - 1);
            t[static_cast<size_t>(i)] = static_cast<float>(
                e == Encoding::kSrgb ? color::SrgbDecode(v) : e == Encoding::kGamma ? std::pow(v, gamma) : v);
        }
    }
    return t;
}

/// One value in [0, 1] (clamped) decoded; `curve` is the channel's ICC curve for kIcc.
float DecodeValue(double v, Encoding e, float gamma, const IccToneCurve* curve) {
    v = std::clamp(v, 0.0, 1.0);
    if (e == Encoding::kIcc) return static_cast<float>(curve->Eval(v));
    if (e == Encoding::kSrgb) return static_cast<float>(color::SrgbDecode(v));
    if (e == Encoding::kGamma) return static_cast<float>(std::pow(v, gamma));
    return static_cast<float>(v);
}

std::unique_ptr<OIIO::ImageInput> OpenOiio(const std::string& path) {
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);  // premultiply here, in linear light (D7)
    auto in = OIIO::ImageInput::open(path, &config);
    if (!in) {
        std::string err = OIIO::geterror();
        if (err.empty()) err = "unknown or unsupported image format";
        throw FormatError(path + ": " + err);
    }
    return in;
}

ImageInfo OiioInfo(const std::string& path, OIIO::ImageInput& in) {
    const OIIO::ImageSpec& spec = in.spec();
    ImageInfo info;
    info.path = path;
    info.format = in.format_name();
    if (spec.deep) throw FormatError(path + ": deep images are not supported");
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) {
        throw FormatError(path + ": invalid image size or channel count");
    }
    if (spec.nchannels > 64) throw FormatError(path + ": implausible channel count");
    info.width = spec.width;
    info.height = spec.height;
    info.channels = spec.nchannels;
    info.hasAlpha = spec.alpha_channel >= 0;
    info.pixelType = spec.format.c_str();
    info.tiled = spec.tile_width > 0;
    info.tileWidth = spec.tile_width;
    info.tileHeight = spec.tile_height;
    info.colorSpace = spec.get_string_attribute("oiio:ColorSpace");
    float gamma = 1.0f;
    info.srgbEncoded = EncodingOf(spec, &gamma) == Encoding::kSrgb;
    info.iccProfile = IccBytes(spec);
    for (const OIIO::ParamValue& pv : spec.extra_attribs) {
        const std::string name = pv.name().string();
        if (name == "ICCProfile" || name == "oiio:ColorSpace") continue;
        const OIIO::TypeDesc t = pv.type();
        const bool text = t == OIIO::TypeDesc::STRING;
        const bool number = t.basetype >= OIIO::TypeDesc::UINT8 && t.basetype <= OIIO::TypeDesc::DOUBLE &&
                            t.numelements() * t.aggregate * static_cast<size_t>(pv.nvalues()) <= 16;
        if (text || number) info.attributes[name] = pv.get_string(16);
    }
    // Count the mip levels of subimage 0.
    int levels = 1;
    OIIO::ImageSpec levelSpec;
    while (levels < 32 && in.seek_subimage(0, levels, levelSpec)) ++levels;
    in.seek_subimage(0, 0);
    info.mipLevels = levels;
    return info;
}

/// How the values OpenImageIO delivers for one subimage become linear, premultiplied float RGBA:
/// the one conversion that ReadImage and RowReader share, so that they agree bit for bit.
struct OiioConversion {
    int alpha = -1;              // file channel of alpha, or -1
    std::array<int, 3> rgb{};    // file channels of R, G, B (all the same for grey)
    int chend = 0;               // channels read: [0, chend)
    Encoding encoding = Encoding::kLinear;
    float gamma = 1.0f;
    bool straightAlpha = false;
    int bits = 0;                // 8 or 16 for integer data decoded through a table, else 0
    OIIO::TypeDesc readType = OIIO::TypeDesc::FLOAT;
    std::array<const std::vector<float>*, 3> tables{};  // per output channel R, G, B
    std::shared_ptr<IccDecoding> icc;                     // kIcc only
    std::shared_ptr<const std::array<std::vector<float>, 3>> iccTables;
    std::array<const IccToneCurve*, 3> curves{};          // kIcc only

    OiioConversion(const std::string& path, const OIIO::ImageSpec& spec, const std::string& format) {
        const int nch = spec.nchannels;
        // Which file channels become R, G, B and A.
        alpha = spec.alpha_channel;
        int colour = 0;
        for (int c = 0; c < nch && colour < 3; ++c) {
            if (c != alpha) rgb[static_cast<size_t>(colour++)] = c;
        }
        if (colour == 0) throw FormatError(path + ": no colour channels");
        if (colour < 3) rgb = {rgb[0], rgb[0], rgb[0]};  // grey
        chend = std::max({rgb[0], rgb[1], rgb[2], alpha}) + 1;
        encoding = EncodingOf(spec, &gamma, &icc);
        straightAlpha = alpha >= 0 && (spec.get_int_attribute("oiio:UnassociatedAlpha", 0) != 0 || format == "png");
        const OIIO::TypeDesc native = spec.channelformats.empty() ? spec.format : OIIO::TypeDesc::FLOAT;
        bits = native == OIIO::TypeDesc::UINT8 ? 8 : native == OIIO::TypeDesc::UINT16 ? 16 : 0;
        readType = bits == 8 ? OIIO::TypeDesc::UINT8 : bits == 16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::FLOAT;
        if (encoding == Encoding::kIcc) {
            for (size_t c = 0; c < 3; ++c) curves[c] = &icc->curves[c];
            if (bits) {
                iccTables = IccTables(*icc, bits);
                for (size_t c = 0; c < 3; ++c) tables[c] = &(*iccTables)[c];
            }
        } else if (bits) {
            const std::vector<float>* t = &DecodeTable(bits, encoding, gamma);
            tables = {t, t, t};
        }
    }

    /// Bytes of one row of w pixels as read (chend channels of readType).
    size_t RowBytes(int w) const {
        return static_cast<size_t>(w) * static_cast<size_t>(chend) * readType.size();
    }

    /// Converts one row of w pixels (RowBytes(w) bytes) to float RGBA (not yet sanitised).
    void ConvertRow(const unsigned char* row, int w, float* out) const {
        for (int x = 0; x < w; ++x, out += 4) {
            const size_t at = static_cast<size_t>(x) * static_cast<size_t>(chend);
            auto raw = [&](int c) -> double {  // code value in [0, 1] or float value
                const size_t i = at + static_cast<size_t>(c);
                if (bits == 8) return row[i] / 255.0;
                if (bits == 16) return reinterpret_cast<const uint16_t*>(row)[i] / 65535.0;
                return reinterpret_cast<const float*>(row)[i];
            };
            // File channel ch decoded as output channel c (whose curve it takes).
            auto decoded = [&](int ch, size_t c) -> float {
                const size_t i = at + static_cast<size_t>(ch);
                if (bits == 8) return (*tables[c])[row[i]];
                if (bits == 16) return (*tables[c])[reinterpret_cast<const uint16_t*>(row)[i]];
                const float v = reinterpret_cast<const float*>(row)[i];
                return encoding == Encoding::kLinear ? v : DecodeValue(v, encoding, gamma, curves[c]);
            };
            const float a = alpha >= 0 ? static_cast<float>(raw(alpha)) : 1.0f;
            for (size_t c = 0; c < 3; ++c) {
                const int ch = rgb[c];
                float v;
                if (straightAlpha || alpha < 0 || encoding == Encoding::kLinear) {
                    v = decoded(ch, c);
                    if (straightAlpha) v *= a;  // D7: premultiply in linear light
                } else {
                    // Associated alpha on encoded values: un-premultiply, decode, premultiply again.
                    v = a > 0.0f ? DecodeValue(raw(ch) / a, encoding, gamma, curves[c]) * a : 0.0f;
                }
                out[c] = v;
            }
            out[3] = a;
        }
    }
};

LoadedImage ReadOiio(const std::string& path, const ReadOptions& options) {
    auto in = OpenOiio(path);
    LoadedImage result;
    result.info = OiioInfo(path, *in);
    if (options.mipLevel < 0 || options.mipLevel >= result.info.mipLevels) {
        throw UsageError(path + ": mip level " + std::to_string(options.mipLevel) +
                         " does not exist (the file has " + std::to_string(result.info.mipLevels) + ")");
    }
    OIIO::ImageSpec spec;
    if (!in->seek_subimage(0, options.mipLevel, spec)) {
        throw FormatError(path + ": cannot read mip level " + std::to_string(options.mipLevel));
    }
    const int w = spec.width, h = spec.height, nch = spec.nchannels;
    if (w <= 0 || h <= 0 || nch <= 0 || nch > 64) throw FormatError(path + ": invalid image size");
    const uint64_t outBytes = static_cast<uint64_t>(w) * static_cast<uint64_t>(h) * 16;
    if (outBytes > options.maxDecodedBytes) {
        throw FormatError(path + ": decoding " + std::to_string(w) + "x" + std::to_string(h) +
                          " pixels needs " + MiB(outBytes) + ", more than the limit of " +
                          MiB(options.maxDecodedBytes));
    }

    const OiioConversion conversion(path, spec, result.info.format);
    const size_t rowBytes = conversion.RowBytes(w);
    const int stripRows = static_cast<int>(std::clamp<size_t>((size_t{16} << 20) / rowBytes, 1, 256));

    try {
        result.pixels = ImageRGBA(w, h);
        std::vector<unsigned char> strip(rowBytes * static_cast<size_t>(stripRows));
        for (int y0 = 0; y0 < h; y0 += stripRows) {
            const int rows = std::min(stripRows, h - y0);
            if (!in->read_scanlines(0, options.mipLevel, spec.y + y0, spec.y + y0 + rows, spec.z, 0, conversion.chend,
                                    conversion.readType, strip.data())) {
                std::string err = in->geterror();
                throw FormatError(path + ": " + (err.empty() ? "cannot decode pixels" : err));
            }
            for (int r = 0; r < rows; ++r) {
                conversion.ConvertRow(strip.data() + rowBytes * static_cast<size_t>(r), w, result.pixels.Row(y0 + r));
            }
        }
    } catch (const std::bad_alloc&) {
        throw FormatError(path + ": out of memory while decoding");
    }
    result.sanitizedCount = Sanitize(result.pixels);
    return result;
}

// ------------------------------------------------------------------------------------------
// Streaming rows (D17): the same decoding as above, a block of rows at a time

/// Largest decoded block a RowReader holds (D22: images are read by tiles or scanlines, never
/// with buffers that a header alone can make arbitrarily large).
constexpr uint64_t kMaxRowBlockBytes = uint64_t{1} << 30;
/// Decoded block size a RowReader aims for when the file leaves the choice open.
constexpr uint64_t kRowBlockTarget = uint64_t{16} << 20;

/// Scanlines per chunk for an OpenEXR compression (the smallest block that decodes each chunk
/// once).
int ExrLinesPerChunk(int compression) {
    switch (compression) {
        case 3: case 5: return 16;              // zip, pxr24
        case 4: case 6: case 7: case 8: return 32;  // piz, b44, b44a, dwaa
        case 9: return 256;                      // dwab
        default: return 1;                       // none, rle, zips
    }
}

/// Rows per block: a multiple of `unit` near kRowBlockTarget, at most the image height.
int BlockRows(int width, int height, int unit, bool fixedUnit, const std::string& path) {
    const uint64_t rowBytes = static_cast<uint64_t>(width) * 16;
    if (rowBytes * static_cast<uint64_t>(unit) > kMaxRowBlockBytes) {
        throw FormatError(path + ": a block of " + std::to_string(unit) + " rows of " + std::to_string(width) +
                          " pixels needs " + MiB(rowBytes * static_cast<uint64_t>(unit)) + ", more than the limit of " +
                          MiB(kMaxRowBlockBytes));
    }
    int rows = unit;
    if (!fixedUnit) {
        const uint64_t units = std::max<uint64_t>(1, kRowBlockTarget / (rowBytes * static_cast<uint64_t>(unit)));
        rows = static_cast<int>(std::min<uint64_t>(units * static_cast<uint64_t>(unit), 1024));
    }
    return std::clamp(rows, 1, std::max(1, height));
}

class RowReaderBase : public RowReader {
public:
    const ImageInfo& Info() const override { return info_; }
    uint64_t SanitizedCount() const override { return sanitized_; }
    uint64_t BufferBytes() const override { return block_.capacity() * sizeof(float) + rawBytes_; }

    const float* NextRow() override {
        if (next_ >= info_.height) {
            throw UsageError(info_.path + ": read past the last row (" + std::to_string(info_.height) + ")");
        }
        if (next_ >= blockStart_ + blockRows_ || blockRows_ == 0) {
            const int rows = std::min(blockHeight_, info_.height - next_);
            try {
                Decode(next_, rows);
            } catch (const Error&) {
                throw;
            } catch (const std::bad_alloc&) {
                throw FormatError(info_.path + ": out of memory while decoding");
            } catch (const std::exception& e) {
                throw FormatError(info_.path + ": " + e.what());
            }
            blockStart_ = next_;
            blockRows_ = rows;
            sanitized_ += SanitizeValues(block_.data(), static_cast<size_t>(rows) * RowValues());
        }
        return block_.data() + static_cast<size_t>(next_++ - blockStart_) * RowValues();
    }

protected:
    size_t RowValues() const { return static_cast<size_t>(info_.width) * 4; }
    /// Decodes rows [y0, y0 + rows) (image coordinates, 0 = top) into block_, unsanitised.
    virtual void Decode(int y0, int rows) = 0;
    void Allocate() { block_.assign(static_cast<size_t>(blockHeight_) * RowValues(), 0.0f); }

    ImageInfo info_;
    int blockHeight_ = 1;
    std::vector<float> block_;
    uint64_t rawBytes_ = 0;

private:
    int next_ = 0;
    int blockStart_ = 0;
    int blockRows_ = 0;
    uint64_t sanitized_ = 0;
};

class ExrRowReader final : public RowReaderBase {
public:
    explicit ExrRowReader(const std::string& path) {
        const exr::File file = exr::ValidateExr(path);
        const exr::Part& p = file.parts.front();
        info_ = ExrInfo(path, file);
        const std::optional<exr::ChannelPick> pick = exr::PickChannels(p);
        if (!pick) {
            std::string names;
            for (const exr::Channel& c : p.channels) names += (names.empty() ? "" : ", ") + c.name;
            throw FormatError(path + ": no R, G, B or Y channels to read (channels: " + names + ")");
        }
        pick_ = *pick;
        if (pick_.yc && file.multiPart) {
            throw FormatError(path + ": luminance/chroma images in multi-part files are not supported");
        }
        for (const std::string* n : {&pick_.r, &pick_.g, &pick_.b, &pick_.a}) {
            if (n->empty() || pick_.yc) continue;
            const exr::Channel* c = exr::FindChannel(p, *n);
            if (c->xSampling != 1 || c->ySampling != 1) {
                throw FormatError(path + ": subsampled channel '" + *n + "' is not supported");
            }
        }
        xMin_ = static_cast<int>(p.dataWindow.xMin);
        yMin_ = static_cast<int>(p.dataWindow.yMin);
        tiled_ = p.tiled;
        const int unit = p.tiled ? static_cast<int>(p.tileHeight) : ExrLinesPerChunk(p.compression);
        blockHeight_ = BlockRows(info_.width, info_.height, unit, p.tiled, path);
        // OpenEXR keeps a few unpacked chunks per thread.
        rawBytes_ = p.maxChunkUnpackedBytes * 3 * (2 * static_cast<uint64_t>(ExrThreads()) + 1);
        try {
            if (pick_.yc) {
                rgba_ = std::make_unique<Imf::RgbaInputFile>(path.c_str(), ExrThreads());
                rgbaBlock_.resize(static_cast<size_t>(blockHeight_) * static_cast<size_t>(info_.width));
            } else {
                file_ = std::make_unique<Imf::MultiPartInputFile>(path.c_str(), ExrThreads(),
                                                                  /*reconstructChunkOffsetTable=*/false);
                if (tiled_) {
                    tiledPart_ = std::make_unique<Imf::TiledInputPart>(*file_, 0);
                } else {
                    part_ = std::make_unique<Imf::InputPart>(*file_, 0);
                }
            }
        } catch (const std::bad_alloc&) {
            throw FormatError(path + ": out of memory while opening");
        } catch (const std::exception& e) {
            throw FormatError(path + ": " + e.what());
        }
        Allocate();
    }

private:
    void Decode(int y0, int rows) override {
        const int w = info_.width;
        const Imath::Box2i box(Imath::V2i(xMin_, yMin_ + y0), Imath::V2i(xMin_ + w - 1, yMin_ + y0 + rows - 1));
        if (pick_.yc) {
            // Base pointer for data window coordinates, computed without pointer overflow.
            const intptr_t origin = static_cast<intptr_t>(box.min.y) * static_cast<intptr_t>(w) +
                                    static_cast<intptr_t>(box.min.x);
            auto* base = reinterpret_cast<Imf::Rgba*>(
                reinterpret_cast<uintptr_t>(rgbaBlock_.data()) -
                static_cast<uintptr_t>(origin * static_cast<intptr_t>(sizeof(Imf::Rgba))));
            rgba_->setFrameBuffer(base, 1, static_cast<size_t>(w));
            rgba_->readPixels(box.min.y, box.max.y);
            float* out = block_.data();
            const size_t n = static_cast<size_t>(w) * static_cast<size_t>(rows);
            for (size_t i = 0; i < n; ++i, out += 4) {
                const Imf::Rgba& px = rgbaBlock_[i];
                out[0] = px.r, out[1] = px.g, out[2] = px.b;
                out[3] = pick_.a.empty() ? 1.0f : static_cast<float>(px.a);
            }
            return;
        }
        const size_t ys = 4 * sizeof(float) * static_cast<size_t>(w);
        const Imf::FrameBuffer fb = ExrFrameBuffer(pick_, reinterpret_cast<char*>(block_.data()), box, ys);
        if (tiled_) {
            tiledPart_->setFrameBuffer(fb);
            const int th = tiledPart_->tileYSize();
            tiledPart_->readTiles(0, tiledPart_->numXTiles(0) - 1, y0 / th, (y0 + rows - 1) / th, 0, 0);
        } else {
            part_->setFrameBuffer(fb);
            part_->readPixels(box.min.y, box.max.y);
        }
        if (pick_.grey) {
            float* px = block_.data();
            const size_t n = static_cast<size_t>(w) * static_cast<size_t>(rows);
            for (size_t i = 0; i < n; ++i, px += 4) px[1] = px[2] = px[0];
        }
    }

    exr::ChannelPick pick_;
    int xMin_ = 0, yMin_ = 0;
    bool tiled_ = false;
    std::unique_ptr<Imf::MultiPartInputFile> file_;
    std::unique_ptr<Imf::InputPart> part_;
    std::unique_ptr<Imf::TiledInputPart> tiledPart_;
    std::unique_ptr<Imf::RgbaInputFile> rgba_;
    std::vector<Imf::Rgba> rgbaBlock_;
};

class OiioRowReader final : public RowReaderBase {
public:
    explicit OiioRowReader(const std::string& path) : in_(OpenOiio(path)) {
        info_ = OiioInfo(path, *in_);
        OIIO::ImageSpec spec;
        if (!in_->seek_subimage(0, 0, spec)) throw FormatError(path + ": cannot read the first image");
        spec_ = spec;
        if (spec_.width <= 0 || spec_.height <= 0 || spec_.nchannels <= 0 || spec_.nchannels > 64) {
            throw FormatError(path + ": invalid image size");
        }
        conversion_.emplace(path, spec_, info_.format);
        tiled_ = spec_.tile_width > 0 && spec_.tile_height > 0;
        if (tiled_) {
            blockHeight_ = BlockRows(info_.width, info_.height, spec_.tile_height, true, path);
        } else {
            // As ReadImage: strips of at most 256 rows of about 16 MiB of file values.
            const size_t rowBytes = conversion_->RowBytes(info_.width);
            blockHeight_ = BlockRows(info_.width, info_.height,
                                     static_cast<int>(std::clamp<size_t>((size_t{16} << 20) / rowBytes, 1, 256)),
                                     true, path);
        }
        raw_.resize(conversion_->RowBytes(info_.width) * static_cast<size_t>(blockHeight_));
        rawBytes_ = raw_.size();
        Allocate();
    }

private:
    void Decode(int y0, int rows) override {
        const OiioConversion& conv = *conversion_;
        const int w = info_.width;
        bool ok;
        if (tiled_) {
            ok = in_->read_tiles(0, 0, spec_.x, spec_.x + w, spec_.y + y0, spec_.y + y0 + rows, spec_.z,
                                 spec_.z + std::max(1, spec_.depth), 0, conv.chend, conv.readType, raw_.data());
        } else {
            ok = in_->read_scanlines(0, 0, spec_.y + y0, spec_.y + y0 + rows, spec_.z, 0, conv.chend, conv.readType,
                                     raw_.data());
        }
        if (!ok) {
            std::string err = in_->geterror();
            throw FormatError(info_.path + ": " + (err.empty() ? "cannot decode pixels" : err));
        }
        const size_t rowBytes = conv.RowBytes(w);
        for (int r = 0; r < rows; ++r) {
            conv.ConvertRow(raw_.data() + rowBytes * static_cast<size_t>(r), w,
                            block_.data() + static_cast<size_t>(r) * RowValues());
        }
    }

    std::unique_ptr<OIIO::ImageInput> in_;
    OIIO::ImageSpec spec_;
    std::optional<OiioConversion> conversion_;
    bool tiled_ = false;
    std::vector<unsigned char> raw_;
};

// ------------------------------------------------------------------------------------------
// Writing


/// An ICC profile (lcms2) for RGB primaries with the sRGB curve or a pure gamma
/// (core/icc_profile.h MakeIccProfile, the one curve shared by the three channels).
std::vector<uint8_t> MakeIccProfile(const color::Chromaticities& c, bool srgbCurve, double gamma,
                                    const char* description) {
    const IccToneCurve curve = srgbCurve ? IccToneCurve::Srgb() : IccToneCurve::Gamma(gamma);
    return softcam::MakeIccProfile(c, {curve, curve, curve}, description);
}

}  // namespace

// ------------------------------------------------------------------------------------------
// Public API

ImageInfo ProbeImage(const std::string& path) {
    CheckReadable(path);
    if (exr::HasExrMagic(path)) return ExrInfo(path, exr::ValidateExr(path));
    if (LowerExtension(path) == ".exr") throw FormatError(path + ": not an OpenEXR file (bad magic number)");
    try {
        auto in = OpenOiio(path);
        return OiioInfo(path, *in);
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw FormatError(path + ": " + e.what());
    }
}

LoadedImage ReadImage(const std::string& path, const ReadOptions& options) {
    CheckReadable(path);
    if (exr::HasExrMagic(path)) return ReadExr(path, options);
    if (LowerExtension(path) == ".exr") throw FormatError(path + ": not an OpenEXR file (bad magic number)");
    try {
        return ReadOiio(path, options);
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw FormatError(path + ": " + e.what());
    }
}

std::unique_ptr<RowReader> OpenRowReader(const std::string& path) {
    CheckReadable(path);
    if (exr::HasExrMagic(path)) return std::make_unique<ExrRowReader>(path);
    if (LowerExtension(path) == ".exr") throw FormatError(path + ": not an OpenEXR file (bad magic number)");
    try {
        return std::make_unique<OiioRowReader>(path);
    } catch (const Error&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw FormatError(path + ": out of memory while opening");
    } catch (const std::exception& e) {
        throw FormatError(path + ": " + e.what());
    }
}

namespace {

/// The tag of a display colour space (D21): the sRGB chunk for "srgb" (through OpenImageIO's
/// oiio:ColorSpace), an ICC profile for the others, nothing for "".
void TagColorSpace(const std::string& path, const std::string& colorSpace, const std::vector<uint8_t>& iccProfile,
                   bool srgbChunk, OIIO::ImageSpec* spec) {
    std::string cs = colorSpace;
    std::transform(cs.begin(), cs.end(), cs.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    std::vector<uint8_t> icc = iccProfile;
    if (!icc.empty()) {
        // The caller's profile (a monitor's) replaces the tag.
    } else if (cs == "srgb" || cs == "rec709") {
        if (srgbChunk) {
            spec->attribute("oiio:ColorSpace", "sRGB");  // PNG sRGB chunk (with gAMA and cHRM)
        } else {
            icc = MakeIccProfile(color::Rec709(), true, 0.0, "sRGB (softcam)");
        }
    } else if (cs == "p3" || cs == "display-p3") {
        icc = MakeIccProfile(color::DisplayP3(), true, 0.0, "Display P3 (softcam)");
    } else if (cs == "rec2020") {
        icc = MakeIccProfile(color::Rec2020(), false, 2.4, "Rec. 2020, gamma 2.4 (softcam)");
    } else if (!cs.empty()) {
        throw UsageError(path + ": unknown display colour space '" + colorSpace + "'");
    }
    if (!icc.empty()) {
        spec->attribute("ICCProfile", OIIO::TypeDesc(OIIO::TypeDesc::UINT8, static_cast<int>(icc.size())),
                        icc.data());
    }
}

uint32_t Crc32(const uint8_t* data, size_t n) {
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) {
        crc ^= data[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

/// Inserts an sBIT chunk (significant bits per channel) after a PNG's IHDR chunk: OpenImageIO
/// does not write one.
void InsertPngSbit(const std::string& path, const std::string& file, int channels, int bits) {
    std::ifstream in(file, std::ios::binary);
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    // Signature (8) + IHDR: length (4) + type (4) + 13 data bytes + CRC (4).
    const size_t afterIhdr = 8 + 4 + 4 + 13 + 4;
    if (bytes.size() < afterIhdr || std::memcmp(bytes.data() + 12, "IHDR", 4) != 0)
        throw IoError(path + ": cannot add the sBIT chunk (unexpected PNG layout)");
    std::vector<uint8_t> chunk = {0, 0, 0, uint8_t(channels), 's', 'B', 'I', 'T'};
    for (int c = 0; c < channels; ++c) chunk.push_back(uint8_t(bits));
    const uint32_t crc = Crc32(chunk.data() + 4, chunk.size() - 4);
    for (int shift = 24; shift >= 0; shift -= 8) chunk.push_back(uint8_t(crc >> shift));
    bytes.insert(bytes.begin() + static_cast<std::ptrdiff_t>(afterIhdr), chunk.begin(), chunk.end());
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw IoError(path + ": cannot write PNG");
}

}  // namespace

void WritePng(const std::string& path, const PngImage& image) {
    if (image.width <= 0 || image.height <= 0) throw UsageError(path + ": cannot write an empty image");
    if (image.channels != 3 && image.channels != 4) throw UsageError(path + ": PNG output needs 3 or 4 channels");
    if (image.bits != 8 && image.bits != 10 && image.bits != 16) throw UsageError(path + ": PNG output is 8, 10 or 16 bit");
    const size_t count = static_cast<size_t>(image.width) * static_cast<size_t>(image.height) *
                         static_cast<size_t>(image.channels);
    if (image.pixels.size() != count) throw UsageError(path + ": pixel buffer size does not match the image");

    OIIO::ImageSpec spec(image.width, image.height, image.channels,
                         image.bits == 8 ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::UINT16);
    spec.alpha_channel = image.channels == 4 ? 3 : -1;
    spec.attribute("oiio:UnassociatedAlpha", 1);  // the pixels carry straight alpha already
    TagColorSpace(path, image.colorSpace, image.iccProfile, true, &spec);

    AtomicFile file(path);
    auto out = OIIO::ImageOutput::create(file.TempPath());
    if (!out) throw IoError(path + ": cannot write PNG: " + OIIO::geterror());
    bool ok = out->open(file.TempPath(), spec);
    if (ok) {
        if (image.bits == 8) {
            std::vector<uint8_t> bytes(count);
            for (size_t i = 0; i < count; ++i) bytes[i] = static_cast<uint8_t>(std::min<uint16_t>(image.pixels[i], 255));
            ok = out->write_image(OIIO::TypeDesc::UINT8, bytes.data());
        } else if (image.bits == 10) {
            std::vector<uint16_t> wide(count);
            for (size_t i = 0; i < count; ++i) {
                const uint16_t v = std::min<uint16_t>(image.pixels[i], 1023);
                wide[i] = static_cast<uint16_t>((v << 6) | (v >> 4));
            }
            ok = out->write_image(OIIO::TypeDesc::UINT16, wide.data());
        } else {
            ok = out->write_image(OIIO::TypeDesc::UINT16, image.pixels.data());
        }
    }
    std::string err = ok ? "" : out->geterror();
    if (!out->close() && ok) {
        ok = false;
        err = out->geterror();
    }
    out.reset();
    if (!ok) throw IoError(path + ": cannot write PNG: " + (err.empty() ? "unknown error" : err));
    if (image.bits == 10) InsertPngSbit(path, file.TempPath(), image.channels, 10);
    file.Commit();
}

void WriteDisplayFloatTiff(const std::string& path, const ImageRGBA& image, const std::string& colorSpace,
                           const std::vector<uint8_t>& iccProfile) {
    if (image.Empty()) throw UsageError(path + ": cannot write an empty image");
    OIIO::ImageSpec spec(image.Width(), image.Height(), 4, OIIO::TypeDesc::FLOAT);
    spec.alpha_channel = 3;
    spec.attribute("oiio:UnassociatedAlpha", 1);
    spec.attribute("compression", "zip");
    TagColorSpace(path, colorSpace, iccProfile, false, &spec);
    AtomicFile file(path);
    auto out = OIIO::ImageOutput::create("tiff");
    if (!out) throw IoError(path + ": cannot write TIFF: " + OIIO::geterror());
    bool ok = out->open(file.TempPath(), spec) && out->write_image(OIIO::TypeDesc::FLOAT, image.Row(0));
    std::string err = ok ? "" : out->geterror();
    if (!out->close() && ok) {
        ok = false;
        err = out->geterror();
    }
    out.reset();
    if (!ok) throw IoError(path + ": cannot write TIFF: " + (err.empty() ? "unknown error" : err));
    file.Commit();
}

void WriteExr(const std::string& path, const ImageRGBA& image, const ExrWriteOptions& options) {
    if (image.Empty()) throw UsageError(path + ": cannot write an empty image");
    const int w = image.Width(), h = image.Height();
    AtomicFile file(path);
    try {
        Imf::Header header(w, h);
        header.compression() = Imf::ZIP_COMPRESSION;
        const Imf::PixelType type = options.halfFloat ? Imf::HALF : Imf::FLOAT;
        const char* names[] = {"R", "G", "B", "A"};
        const int channels = options.writeAlpha ? 4 : 3;
        for (int c = 0; c < channels; ++c) header.channels().insert(names[c], Imf::Channel(type));
        const color::Chromaticities& cc = options.chromaticities;
        Imf::addChromaticities(header, Imf::Chromaticities(
                                           Imath::V2f(static_cast<float>(cc.redX), static_cast<float>(cc.redY)),
                                           Imath::V2f(static_cast<float>(cc.greenX), static_cast<float>(cc.greenY)),
                                           Imath::V2f(static_cast<float>(cc.blueX), static_cast<float>(cc.blueY)),
                                           Imath::V2f(static_cast<float>(cc.whiteX), static_cast<float>(cc.whiteY))));
        for (const auto& [name, value] : options.attributes) {
            if (name.empty()) throw UsageError(path + ": empty attribute name");
            header.insert(name, Imf::StringAttribute(value));
        }
        Imf::OutputFile out(file.TempPath().c_str(), header, ExrThreads());
        // Strips of sanitised rows (D6), so that half output never overflows to infinity, in
        // the file's own pixel type (OpenEXR converts on input, not on output).
        const int stripRows = 64;
        const size_t stripValues = static_cast<size_t>(w) * stripRows * 4;
        std::vector<float> floats(options.halfFloat ? 0 : stripValues);
        std::vector<half> halves(options.halfFloat ? stripValues : 0);
        for (int y0 = 0; y0 < h; y0 += stripRows) {
            const int rows = std::min(stripRows, h - y0);
            const float* src = image.Row(y0);
            const size_t n = static_cast<size_t>(w) * static_cast<size_t>(rows) * 4;
            for (size_t i = 0; i < n; ++i) {
                const float v = std::isnan(src[i]) ? 0.0f : std::clamp(src[i], -kHalfMax, kHalfMax);
                if (options.halfFloat) {
                    halves[i] = half(v);
                } else {
                    floats[i] = v;
                }
            }
            const size_t valueBytes = options.halfFloat ? sizeof(half) : sizeof(float);
            char* base = options.halfFloat ? reinterpret_cast<char*>(halves.data())
                                           : reinterpret_cast<char*>(floats.data());
            const size_t xs = 4 * valueBytes, ys = xs * static_cast<size_t>(w);
            const Imath::Box2i box(Imath::V2i(0, y0), Imath::V2i(w - 1, y0 + rows - 1));
            Imf::FrameBuffer fb;
            for (int c = 0; c < channels; ++c) {
                fb.insert(names[c], Imf::Slice::Make(type, base + valueBytes * static_cast<size_t>(c), box, xs, ys));
            }
            out.setFrameBuffer(fb);
            out.writePixels(rows);
        }
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot write OpenEXR: " + e.what());
    }
    file.Commit();
}

void RefuseToOverwriteInputs(const std::string& output, const std::vector<std::string>& inputs) {
    std::error_code ec;
    if (!fs::exists(output, ec)) return;
    for (const std::string& input : inputs) {
        std::error_code e1, e2;
        if (fs::exists(input, e1) && fs::equivalent(output, input, e2) && !e2) {
            throw UsageError("refusing to overwrite input file " + input);
        }
    }
}

}  // namespace softcam
