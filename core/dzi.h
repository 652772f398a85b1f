// Deep Zoom (DZI) pyramids (issue 3, D5, D18): an out-of-core writer that any Deep Zoom viewer
// (OpenSeadragon, `vips dzsave --layout dz` readers) can show, and a TileSource reader for DZI
// folders that softcam or other tools (`vips dzsave`) made.
//
// Layout (Deep Zoom, as `vips dzsave --layout dz` writes it):
//   NAME.dzi            <Image TileSize="254" Overlap="1" Format="jpeg" xmlns="...deepzoom/2008">
//                         <Size Width="W" Height="H"/></Image>
//   NAME_files/L/C_R.F  the tile of level L, column C, row R, F = the Format attribute
//   NAME.softcam.json   softcam's sidecar (D18): projection, extents and colour space
// DZI level N = ceil(log2(max(W, H))) is full size; each level below halves with ceil (D5: "DZI
// ceil"), down to level 0 = 1x1. The tile (C, R) covers [C T - overlap, (C + 1) T + overlap) on
// both axes, clipped to the level: neighbours share 2 overlap texels, which lossy coding makes
// differ, so the reader takes every texel from the tile that owns it (D18).
//
// HDR layout (issue 8): Format="exr" tiles hold half-float linear premultiplied RGBA (ZIP, lossless),
// the radiance itself, in the input's primaries (recorded in the sidecar), so that a static web
// server can serve a scene-referred pyramid tile per file. Not a Deep Zoom standard format: web
// viewers show the 8-bit layouts; softcam reads all three.
//
// Colour: jpeg and png tiles hold 8-bit sRGB-encoded values. HDR input is baked (D18): linear radiance times
// 2^exposure (or 1/white), clipped to [0, 1], sRGB-encoded, rounded. PNG tiles keep alpha (colour
// un-premultiplied first); JPEG tiles have none and hold the colour composited over black (the
// premultiplied value), which is what vips dzsave does with its default background.
//
// Downsampling happens in linear light, premultiplied (D7), with THE area filter of core/mip.h
// (AreaFootprints + FilterRow). On a ceil chain a level of n texels becomes m = ceil(n / 2):
// output texel i covers [i n / m, (i + 1) n / m) of the finer level. n even: exactly two texels
// (weights 1/2). n odd: n / m < 2, and a window can straddle three texels (n = 5, m = 3: texel 1
// covers [5/3, 10/3)), which the footprints handle (count 1 to 3; their precondition m <= n < 3m
// holds for every n >= 1).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "core/color.h"
#include "core/input_mapping.h"
#include "core/tile_source.h"

namespace softcam {

/// Where a DZI build stands, for progress display.
struct DziBuildProgress {
    int64_t rowsRead = 0;      ///< input rows read and filtered so far
    int64_t rowsTotal = 0;     ///< input height
    int64_t tilesWritten = 0;  ///< tiles encoded and written so far
    int64_t tilesTotal = 0;
};
using DziProgressCallback = std::function<void(const DziBuildProgress&)>;

/// How to build a DZI pyramid.
struct DziBuildOptions {
    /// Tile size without overlap (1 to 8192). 254 + 2 x 1 overlap = 256-texel inner tiles, the
    /// Deep Zoom and vips default.
    int tileSize = 254;
    /// Texels each tile repeats from its neighbours on every side (0 to min(tileSize, 1024)).
    int overlap = 1;
    /// "jpeg" (alias "jpg", written as "jpeg"), "png" or "exr" (half-float radiance; exposure and
    /// white must stay unset).
    std::string format = "jpeg";
    /// JPEG quality, 1 to 100 (75: vips dzsave's default). Chroma is subsampled 4:2:0 below 90
    /// and kept 4:4:4 from 90 up (vips's "auto" rule: both tools make the same trade at the same
    /// quality).
    int jpegQuality = 75;
    /// PNG zlib level, 0 to 9 (6: the zlib and vips default).
    int pngCompression = 6;
    /// Bake scale 2^exposure (stops) applied to linear radiance before clipping (D18).
    double exposure = 0;
    /// Linear radiance that maps to 1 (display white); overrides `exposure` when set. > 0.
    std::optional<double> white;
    /// The input's mapping, recorded in the sidecar as MappingAttributes (core/pyramid_builder.h)
    /// makes it (or envmap = latlong, D12). Absent: the input's own softcam:* attributes and envmap.
    std::optional<InputMapping> mapping;
    /// Recorded as softcam:pose ("yaw,pitch,roll" in degrees) when set.
    std::optional<std::string> pose;
    /// Recorded as softcam:colorspace (and softcam:chromaticities for "custom"). Absent: the
    /// input's EXR chromaticities, else sRGB.
    std::optional<color::Chromaticities> chromaticities;
    /// Further sidecar attributes, written last (they win).
    std::map<std::string, std::string> sidecar;
    /// Worker threads (0: all cores). The result is identical for any count (D1).
    int threads = 0;
    /// Called serially (never concurrently, not necessarily on the caller's thread).
    DziProgressCallback progress;
    /// Remove the temporary folder when SIGINT, SIGTERM or SIGHUP arrives mid-build, then raise
    /// the signal again under the previous handlers (the CLI sets this).
    bool removeTemporaryOnSignal = false;
};

/// What a DZI build made.
struct DziBuildResult {
    std::string dziPath;      ///< NAME.dzi
    std::string filesDir;     ///< NAME_files
    std::string sidecarPath;  ///< NAME.softcam.json
    int width = 0;            ///< full-size level
    int height = 0;
    int levels = 0;    ///< DZI levels 0..N: N + 1
    int channels = 0;  ///< 3, or 4 for PNG tiles of an input with alpha
    int64_t tiles = 0;
    uint64_t tileBytes = 0;  ///< bytes of all tile files
    double seconds = 0;
    uint64_t peakBufferBytes = 0;  ///< the builder's band and row buffers at their largest
    uint64_t sanitizedCount = 0;   ///< input values D6 replaced
};

/// What BuildDzi knows of its input: ProbeImage's ImageInfo, or for `procedural:WxH`
/// (core/patterns.h) PanoramaTexel's panorama as linear RGB tagged spherical.
ImageInfo ProbeDziInput(const std::string& input);

/// Builds NAME.dzi, NAME_files/ and NAME.softcam.json from `input` (anything ReadImage reads, or
/// `procedural:WxH`, its rows computed as they are read),
/// streaming it top to bottom: memory O(width x tile height) (D17), whatever the height.
/// `outputDzi` must end in ".dzi". Everything is built in a hidden temporary folder beside the
/// target and renamed into place at the end (the .dzi last); a failed build leaves nothing, and
/// an existing pyramid of that name stays as it was until the new one is complete. An existing
/// NAME_files folder without NAME.dzi is refused (it may not be a pyramid). Never overwrites the
/// input. Throws UsageError (options, output names the input), IoError or FormatError naming
/// the file and the cause.
DziBuildResult BuildDzi(const std::string& input, const std::string& outputDzi, const DziBuildOptions& options = {});

/// How OpenDzi reaches a pyramid over HTTP (issue 8); ignored for local ones.
struct DziRemoteOptions {
    /// Tile requests at once, over as many kept-alive connections (1 to 64).
    int connections = 6;
    /// An on-disk tile cache (core/disk_cache.h) shared across sessions; empty: none.
    std::string diskCacheFolder;
    /// Its size limit.
    uint64_t diskCacheBytes = uint64_t{1} << 30;
};

/// Opens a DZI pyramid: the .dzi file, its NAME_files folder, or a folder holding exactly one
/// .dzi. Level 0 is the finest (DZI level N), sizes follow the DZI ceil chain (D5), the tile size
/// is the DZI TileSize (without overlap). ReadTile reads the tile file, checks that its size is
/// the expected one with overlap, and returns only the texels the tile owns (D18), as linear
/// premultiplied float RGBA (sRGB-decoded like ReadImage; EXR tiles as stored, D6-sanitised). The .dzi is validated strictly
/// (integer attributes within bounds, Format jpeg, jpg, png or exr, no unknown elements); tile paths
/// are built only from validated integers and the Format constant. The optional sidecar fills
/// metadata.attributes and the chromaticities. Throws IoError or FormatError naming the file.
/// An http://, https:// or file:// URL of the .dzi opens it over the network (issue 8): tiles are
/// fetched in parallel through an HttpFetcher, in the cache's order (TileSource::Prefetch).
std::unique_ptr<TileSource> OpenDzi(const std::string& pathToDziOrFolder, const DziRemoteOptions& remote = {});

/// True when `path` names a DZI: a name ending in ".dzi" (any case, existing or not: an output
/// name), or an existing folder that OpenDzi would open (NAME_files beside NAME.dzi, or a folder
/// holding exactly one .dzi). For `--format` detection; does not validate the XML.
bool IsDzi(const std::string& path);

/// DZI level sizes, DZI level 0 (1x1) first: size_N = full size, size_{l-1} = ceil(size_l / 2).
std::vector<int> DziCeilChain(int size, int levels);
/// N + 1 for a full-size image: the number of DZI levels.
int DziLevelCount(int width, int height);

}  // namespace softcam
