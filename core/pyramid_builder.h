// Out-of-core pyramid building (issue 3, D17): an image of any size becomes one tiled,
// mip-mapped OpenEXR file without ever being held in memory.
//
// The input is read top to bottom (RowReader: the same decoding as ReadImage: linear,
// premultiplied, sanitised, D6/D7). Level 0 rows go to a band of one tile row; each coarser
// level keeps the three most recent rows of the level above and computes a row with the area
// filter (FilterRow, AreaFootprints: THE filter of MipChain) as soon as its footprint is
// complete, so every level equals MipChain(level 0).Level(l) bit for bit before half rounding.
// A band is written (OpenEXR RANDOM_Y line order: tiles in any order) as soon as it is full.
// Levels follow the floor chain (GPU mip semantics, D5): OpenEXR MIPMAP_LEVELS, ROUND_DOWN.
//
// Memory is O(input width x tile height) (D17): per level one band in the output pixel type plus
// three float rows, plus the reader's decoded block. For a 65536-texel-wide input with 256x256
// half RGBA tiles that is about 256 MiB of bands.
//
// The file is written to a temporary name in the output's folder and renamed when complete; on
// any error the temporary is removed, and an existing output is left as it was.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>

#include "core/color.h"
#include "core/input_mapping.h"

namespace softcam {

/// How to build a pyramid.
struct BuildOptions {
    /// Tile width and height in texels (16 to 4096).
    int tileSize = 256;
    /// OpenEXR compression: none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa or dwab. Lossless
    /// (none, rle, zips, zip, piz) keeps the filter's values exactly.
    std::string compression = "zip";
    /// Half channels (the default, 65504 is D6's limit) or 32-bit float.
    bool halfFloat = true;
    /// Threads for OpenEXR's (de)compression and the filter (0: all cores).
    int threads = 0;
    /// The input's mapping, recorded as softcam:projection and extents in degrees, or as OpenEXR's
    /// `envmap` latlong when it is OpenEXR's lat-long mapping (D12). Absent: nothing recorded.
    std::optional<InputMapping> mapping;
    /// Recorded verbatim as softcam:pose ("yaw,pitch,roll" in degrees) when set.
    std::optional<std::string> pose;
    /// The `chromaticities` written. Absent: the input's EXR chromaticities, else Rec.709/sRGB.
    std::optional<color::Chromaticities> chromaticities;
    /// Further string attributes; softcam:exposure defaults to "0".
    std::map<std::string, std::string> attributes;
    /// Alpha channel: by default only when the input has one (RGB otherwise; a reader fills 1).
    std::optional<bool> writeAlpha;
    /// Remove the temporary file when SIGINT, SIGTERM or SIGHUP ends the process mid-build (the
    /// CLI sets this; the previous handlers are restored afterwards).
    bool removeTemporaryOnSignal = false;
};

/// Where a build stands, for progress display.
struct BuildProgress {
    int64_t rowsRead = 0;   ///< input rows read so far
    int64_t rowsTotal = 0;  ///< input height
    int64_t tilesWritten = 0;
    int64_t tilesTotal = 0;
};
using BuildProgressCallback = std::function<void(const BuildProgress&)>;

/// What a build did.
struct BuildResult {
    int width = 0;   ///< level 0
    int height = 0;
    int levels = 0;
    int64_t tiles = 0;
    int channels = 0;               ///< 3 (RGB) or 4 (RGBA)
    double seconds = 0;
    uint64_t peakBufferBytes = 0;   ///< the builder's own buffers at their largest (bands, rows, decode block)
    uint64_t sanitizedCount = 0;    ///< input values D6 replaced
};

/// Builds `output` (a tiled, mip-mapped OpenEXR) from `input` (anything ReadImage reads).
/// Throws UsageError (bad options, output == input), IoError or FormatError naming the file;
/// leaves no file behind on failure. `progress` is called from the calling thread.
BuildResult BuildExrPyramid(const std::string& input, const std::string& output, const BuildOptions& options = {},
                            const BuildProgressCallback& progress = {});

/// The header attributes that record a mapping (angles in degrees, as ResolveInputMapping reads
/// them back): softcam:projection with softcam:theta_min/theta_max/phi_min/phi_max for curved
/// inputs or softcam:hfov/cx/cy for planar ones. For OpenEXR's own lat-long mapping (D12) the map
/// is empty and *openExrLatLong is set: the file then carries `envmap` = latlong instead.
std::map<std::string, std::string> MappingAttributes(const InputMapping& mapping, bool* openExrLatLong);

/// OpenEXR's compression enum value for a name ("zip", ...); nullopt for an unknown name.
std::optional<int> ParseExrCompression(const std::string& name);

}  // namespace softcam
