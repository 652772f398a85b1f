// OpenEXR structure validation (DECISIONS D22), private to core/image_io.cpp.
//
// A small, bounds-checked parser of the OpenEXR file layout (magic, version flags, every part's
// header, the chunk offset tables and every chunk's header), written so that no file can make it
// read outside the file, allocate more than the file's own size, loop for long, or overflow an
// integer. It runs before OpenEXR's own reader ever sees a file: OpenEXR 3.1 and OpenImageIO 2.4
// trust several header fields (attribute sizes, preview sizes, data windows, chunk tables) and
// crash, hang or allocate gigabytes on hostile files; once a file has passed ValidateExr those
// fields are known to be consistent and bounded.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/color.h"

namespace softcam::exr {

/// Structural limits. A file beyond any of these is refused with a FormatError.
inline constexpr int64_t kMaxDimension = int64_t{1} << 24;     ///< data window width/height
inline constexpr int64_t kMaxCoordinate = int64_t{1} << 30;    ///< |data window coordinate|
inline constexpr int kMaxChannels = 64;
inline constexpr int kMaxParts = 64;
inline constexpr int kMaxAttributes = 4096;                   ///< per header
inline constexpr int64_t kMaxTileSize = int64_t{1} << 16;      ///< tile width/height
/// Largest unpacked scanline block, and largest tile (OpenEXR allocates whole-tile buffers even
/// for tiles that the data window clips): OpenEXR keeps a few of these per thread.
inline constexpr uint64_t kMaxChunkBytes = uint64_t{256} << 20;
inline constexpr uint64_t kMaxTileBytes = uint64_t{64} << 20;

enum class PixelType : int { kUint = 0, kHalf = 1, kFloat = 2 };

struct Channel {
    std::string name;
    PixelType type = PixelType::kHalf;
    bool pLinear = false;
    int xSampling = 1;
    int ySampling = 1;
};

struct Box {
    int64_t xMin = 0, yMin = 0, xMax = -1, yMax = -1;
    int64_t Width() const { return xMax - xMin + 1; }
    int64_t Height() const { return yMax - yMin + 1; }
};

/// A header attribute other than the structural ones, rendered as text for ImageInfo.
struct Attribute {
    std::string name;
    std::string type;
    std::string value;  ///< strings verbatim, numbers in decimal, vectors comma-separated
};

struct Part {
    std::string name;   ///< `name` attribute (multi-part files) or ""
    std::string type;   ///< "scanlineimage" or "tiledimage"
    std::vector<Channel> channels;
    int compression = 0;  ///< OpenEXR Compression enum (0 none ... 9 dwab)
    int lineOrder = 0;
    Box dataWindow;
    Box displayWindow;
    bool tiled = false;
    int64_t tileWidth = 0, tileHeight = 0;
    int levelMode = 0;     ///< 0 one level, 1 mipmap, 2 ripmap
    int roundingMode = 0;  ///< 0 round down, 1 round up
    int numXLevels = 1, numYLevels = 1;
    uint64_t chunkCount = 0;
    uint64_t maxChunkUnpackedBytes = 0;  ///< largest unpacked chunk of this part
    std::optional<color::Chromaticities> chromaticities;
    std::string envmap;  ///< "latlong", "cube" or ""
    std::vector<Attribute> attributes;

    /// Number of mip levels a caller may select: numXLevels for mipmaps, 1 for one level,
    /// min(numXLevels, numYLevels) (the diagonal) for ripmaps.
    int MipLevels() const;
    /// Data window size of level (l, l) (round-down/round-up rules of the file).
    std::pair<int64_t, int64_t> LevelSize(int level) const;
};

struct File {
    uint64_t fileSize = 0;
    bool multiPart = false;
    std::vector<Part> parts;
};

/// True when the file starts with the OpenEXR magic number. Throws IoError when unreadable.
bool HasExrMagic(const std::string& path);

/// Validates the whole structure of an OpenEXR file and returns what it found. Throws
/// IoError (missing, unreadable) or FormatError (corrupt, hostile, deep, unsupported), with
/// `path` and the cause in the message.
File ValidateExr(const std::string& path);

/// OpenEXR's name for a compression enum value ("zip", "piz", ...).
std::string CompressionName(int compression);

/// The channels of a part that become R, G, B and A (shared by whole-image reads and the tiled
/// pyramid reader, so both show the same channels of a file).
struct ChannelPick {
    std::string r, g, b, a;  // grey: r holds the Y (or only) channel, g and b are empty
    bool grey = false;
    bool yc = false;  // luminance/chroma (Y, RY, BY)
};
/// The channel of that name, or nullptr.
const Channel* FindChannel(const Part& p, const std::string& name);
/// R, G, B (and A); else Y (and A); else the first layer "x.R", "x.G", "x.B"; else the only
/// channel as grey. nullopt when the part has none softcam can show.
std::optional<ChannelPick> PickChannels(const Part& p);

}  // namespace softcam::exr
