// Tiled, mip-mapped OpenEXR files as pyramid sources (issue 3): softcam's own pyramids
// (`softcam build`), `maketx` output and OpenEXR's multi-resolution files.
//
// Level geometry is the file's (D5): "round down" files follow the floor chain, "round up" files
// the ceil chain; the tile size is the file's (64x64, 256x256, ...). Single-level tiled files open
// as a one-level pyramid; rip-maps expose their diagonal (level l = (l, l)). Tiles decode to float
// RGBA, linear, premultiplied (OpenEXR's convention, D7), sanitised (D6). The header is validated
// on open (D22) before OpenEXR's reader sees the file.
#pragma once

#include <memory>
#include <string>

#include "core/tile_source.h"

namespace softcam {

/// Opens a tiled OpenEXR file (first part) as a TileSource. ReadTile is thread-safe: concurrent
/// calls decode through separate OpenEXR readers. Throws IoError (missing, unreadable) or
/// FormatError (not OpenEXR, not tiled, deep, hostile, no colour channels) naming the file.
std::unique_ptr<TileSource> OpenExrPyramid(const std::string& path);

/// True when the file is an OpenEXR whose first part is tiled, with any level mode (a one-level
/// tiled file is read tile by tile too). False for any other format. Throws IoError when the file
/// cannot be read and FormatError when it claims to be OpenEXR but is corrupt or hostile.
bool IsTiledExr(const std::string& path);

/// True when the file is an OpenEXR whose first part is tiled and mip-mapped (or rip-mapped):
/// what `softcam build` writes. Throws as IsTiledExr.
bool IsTiledMipmappedExr(const std::string& path);

}  // namespace softcam
