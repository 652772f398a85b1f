// `softcam info FILE [--json] [--decode [--level N]]`: what an image file says about itself
// (core/image_io.h ProbeImage), and with --decode, whether its pixels decode (ReadImage) and
// what they hold. Bad files exit 1 with a message that names the file (D20, D22).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/color.h"
#include "core/dzi.h"
#include "core/exr_pyramid.h"
#include "core/icc_profile.h"
#include "core/error.h"
#include "core/image_io.h"
#include "viewer/cli_common.h"

namespace softcam::cli {

namespace {

struct InfoOptions {
    std::string file;
    bool json = false;
    bool decode = false;
    int level = 0;
};

/// One line of text from a file's metadata: control characters and bytes that are not valid
/// UTF-8 escaped, long values cut.
std::string Printable(const std::string& s, size_t limit = 100) {
    std::string out;
    auto escape = [&](unsigned char c) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\x%02x", c);
        out += buf;
    };
    for (size_t i = 0; i < s.size();) {
        if (out.size() >= limit) {
            out += "...";
            break;
        }
        const auto c = static_cast<unsigned char>(s[i]);
        if (c == '\n') {
            out += "\\n";
            ++i;
        } else if (c < 0x20 || c == 0x7f) {
            escape(c);
            ++i;
        } else if (c < 0x80) {
            out += static_cast<char>(c);
            ++i;
        } else {
            // A well-formed UTF-8 sequence is kept whole.
            const size_t len = c >= 0xf0 && c < 0xf5 ? 4 : c >= 0xe0 && c < 0xf0 ? 3 : c >= 0xc2 && c < 0xe0 ? 2 : 0;
            bool ok = len != 0 && i + len <= s.size();
            for (size_t k = 1; ok && k < len; ++k) ok = (static_cast<unsigned char>(s[i + k]) & 0xc0) == 0x80;
            if (ok) {
                out.append(s, i, len);
                i += len;
            } else {
                escape(c);
                ++i;
            }
        }
    }
    return out;
}

std::string Num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

struct DecodeSummary {
    int width = 0, height = 0;
    uint64_t sanitized = 0;
    double peak = 0;            // largest colour value
    double minimum = 0;         // smallest colour value
    double transparent = 0;     // fraction of pixels with alpha 0
};

/// Running colour range and coverage over decoded RGBA texels.
struct Accumulator {
    bool any = false;
    double peak = 0, minimum = 0;
    uint64_t texels = 0, clear = 0;
    void Add(const ImageRGBA& image) {
        const float* p = image.Data();
        const size_t n = image.PixelCount();
        for (size_t i = 0; i < n; ++i, p += 4) {
            for (int c = 0; c < 3; ++c) {
                const double v = p[c];
                if (!any) peak = minimum = v, any = true;
                peak = std::max(peak, v);
                minimum = std::min(minimum, v);
            }
            if (p[3] == 0.0f) ++clear;
        }
        texels += n;
    }
    void Into(DecodeSummary* s) const {
        s->peak = peak;
        s->minimum = minimum;
        s->transparent = texels ? static_cast<double>(clear) / static_cast<double>(texels) : 0.0;
    }
};

DecodeSummary Decode(const InfoOptions& o, const InputDescription& d) {
    DecodeSummary s;
    Accumulator acc;
    if (d.pyramid) {
        // A pyramid is decoded tile by tile: memory stays one tile whatever the level's size.
        const std::unique_ptr<TileSource> source = IsDzi(o.file) ? OpenDzi(o.file) : OpenExrPyramid(o.file);
        const PyramidInfo& p = source->Info();
        if (o.level >= p.LevelCount()) {
            throw UsageError("--level " + std::to_string(o.level) + ": " + o.file + " has levels 0 to " +
                             std::to_string(p.LevelCount() - 1));
        }
        s.width = p.Width(o.level);
        s.height = p.Height(o.level);
        for (int ty = 0; ty < p.TilesY(o.level); ++ty) {
            for (int tx = 0; tx < p.TilesX(o.level); ++tx) acc.Add(source->ReadTile({o.level, tx, ty}));
        }
    } else {
        ReadOptions ro;
        ro.mipLevel = o.level;
        const LoadedImage img = ReadImage(o.file, ro);
        s.width = img.pixels.Width();
        s.height = img.pixels.Height();
        s.sanitized = img.sanitizedCount;
        acc.Add(img.pixels);
    }
    acc.Into(&s);
    return s;
}

/// The input's mapping as softcam would render it without flags, and how it was decided.
std::string MappingLine(const ImageInfo& info, std::vector<std::string>* notes) {
    try {
        return ResolveInputMapping(info, {}, notes).ToString();
    } catch (const Error& e) {
        return std::string("(invalid metadata: ") + e.what() + ")";
    }
}

void Run(const InfoOptions& o) {
    const InputDescription described = DescribeInput(o.file);
    const ImageInfo& info = described.info;
    std::vector<std::string> mappingNotes;
    const std::string mapping = MappingLine(info, &mappingNotes);

    if (o.json) {
        std::optional<DecodeSummary> decoded;
        if (o.decode) decoded = Decode(o, described);
        nlohmann::json j;
        j["path"] = info.path;
        j["format"] = info.format;
        j["width"] = info.width;
        j["height"] = info.height;
        j["channels"] = info.channels;
        j["alpha"] = info.hasAlpha;
        j["pixelType"] = info.pixelType;
        j["tiled"] = info.tiled;
        if (info.tiled) j["tileSize"] = {info.tileWidth, info.tileHeight};
        j["mipLevels"] = info.mipLevels;
        if (described.pyramid) {
            const PyramidInfo& p = *described.pyramid;
            nlohmann::json levels = nlohmann::json::array();
            for (int l = 0; l < p.LevelCount(); ++l) levels.push_back({p.Width(l), p.Height(l)});
            j["pyramid"] = {{"format", p.format}, {"tileSize", {p.tileWidth, p.tileHeight}}, {"levels", levels}};
        }
        j["mapping"] = mapping;
        j["mappingNotes"] = mappingNotes;
        if (info.chromaticities) {
            const color::Chromaticities& c = *info.chromaticities;
            j["chromaticities"] = {c.redX, c.redY, c.greenX, c.greenY, c.blueX, c.blueY, c.whiteX, c.whiteY};
            j["chromaticitiesName"] = color::NameOf(c);
        }
        j["colorSpace"] = info.colorSpace;
        j["srgbEncoded"] = info.srgbEncoded;
        j["envmap"] = info.envmap;
        j["iccProfileBytes"] = info.iccProfile.size();
        nlohmann::json attrs = nlohmann::json::object();
        // Attribute values come from the file: replace invalid UTF-8 rather than throw.
        for (const auto& [k, v] : info.attributes) attrs[k] = v;
        j["attributes"] = attrs;
        if (decoded) {
            j["decoded"] = {{"width", decoded->width},          {"height", decoded->height},
                            {"level", o.level},                 {"sanitizedValues", decoded->sanitized},
                            {"peak", decoded->peak},            {"minimum", decoded->minimum},
                            {"transparentFraction", decoded->transparent}};
        }
        std::printf("%s\n", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
        return;
    }

    std::printf("file:           %s\n", Printable(info.path, 1000).c_str());
    std::printf("format:         %s\n", info.format.c_str());
    std::printf("size:           %d x %d\n", info.width, info.height);
    std::printf("channels:       %d (%s)\n", info.channels, info.hasAlpha ? "with alpha" : "no alpha");
    std::printf("pixel type:     %s\n", info.pixelType.c_str());
    if (info.tiled) {
        std::printf("storage:        tiled %d x %d\n", info.tileWidth, info.tileHeight);
    } else {
        std::printf("storage:        scanlines\n");
    }
    std::printf("mip levels:     %d\n", info.mipLevels);
    if (described.pyramid) {
        const PyramidInfo& p = *described.pyramid;
        std::string sizes;
        for (int l = 0; l < p.LevelCount(); ++l) {
            sizes += (l ? " " : "") + std::to_string(p.Width(l)) + "x" + std::to_string(p.Height(l));
        }
        std::printf("pyramid:        %s, %d levels of %dx%d tiles: %s\n", p.format.c_str(), p.LevelCount(),
                    p.tileWidth, p.tileHeight, sizes.c_str());
    } else {
        std::printf("pyramid:        none (a plain image: softcam builds its mip chain on load)\n");
    }
    std::printf("mapping:        %s\n", Printable(mapping, 300).c_str());
    for (const std::string& note : mappingNotes) std::printf("                (%s)\n", Printable(note, 300).c_str());
    if (info.chromaticities) {
        const color::Chromaticities& c = *info.chromaticities;
        std::printf("chromaticities: R (%s, %s) G (%s, %s) B (%s, %s) W (%s, %s): %s\n", Num(c.redX).c_str(),
                    Num(c.redY).c_str(), Num(c.greenX).c_str(), Num(c.greenY).c_str(), Num(c.blueX).c_str(),
                    Num(c.blueY).c_str(), Num(c.whiteX).c_str(), Num(c.whiteY).c_str(),
                    color::NameOf(c).c_str());
    } else {
        std::printf("chromaticities: none\n");
    }
    std::printf("colour space:   %s%s\n", info.colorSpace.empty() ? "(not given)" : Printable(info.colorSpace).c_str(),
                info.srgbEncoded ? " (sRGB-encoded, decoded to linear)" : "");
    std::printf("envmap:         %s\n", info.envmap.empty() ? "none" : info.envmap.c_str());
    if (info.iccProfile.empty()) {
        std::printf("ICC profile:    none\n");
    } else {
        const std::optional<IccColorSpace> icc = ParseIccProfile(info.iccProfile);
        if (icc) {
            std::printf("ICC profile:    %zu bytes, \"%s\": primaries %s, %s\n", info.iccProfile.size(),
                        Printable(icc->description).c_str(), color::NameOf(icc->primaries).c_str(),
                        icc->srgbCurve ? "sRGB curve"
                        : icc->curves  ? "its own tone curves (integer data decoded through them)"
                                       : "unreadable tone curves (decoded with the sRGB curve)");
        } else {
            std::printf("ICC profile:    %zu bytes (not an RGB matrix profile)\n", info.iccProfile.size());
        }
    }
    if (!info.attributes.empty()) {
        std::printf("attributes:\n");
        for (const auto& [k, v] : info.attributes) {
            std::printf("  %s: %s\n", Printable(k, 60).c_str(), Printable(v).c_str());
        }
    }
    // The header is printed before decoding, so that a file whose pixels fail to decode still
    // shows what its header says.
    std::fflush(stdout);
    if (o.decode) {
        const DecodeSummary d = Decode(o, described);
        const DecodeSummary* decoded = &d;
        std::printf("decoded:        %d x %d (level %d), %llu values sanitised (D6), colour %s .. %s, "
                    "%.4g%% transparent\n",
                    decoded->width, decoded->height, o.level,
                    static_cast<unsigned long long>(decoded->sanitized), Num(decoded->minimum).c_str(),
                    Num(decoded->peak).c_str(), 100.0 * decoded->transparent);
    }
}

}  // namespace

void AddInfoCommand(CLI::App& app) {
    auto options = std::make_shared<InfoOptions>();
    CLI::App* cmd = app.add_subcommand("info", "Print what an image file says about itself");
    cmd->add_option("file", options->file, "Image file (OpenEXR, PNG, JPEG, TIFF, HDR, ...)")->required();
    cmd->add_flag("--json", options->json, "Print JSON instead of text");
    cmd->add_flag("--decode", options->decode, "Also decode the pixels and summarise them");
    cmd->add_option("--level", options->level, "Mip level to decode with --decode (default 0)")
        ->check(CLI::NonNegativeNumber);
    cmd->callback([options] { Run(*options); });
}

}  // namespace softcam::cli
