// Frames over a tile pyramid, for any renderer that samples a LevelTexels (the exact renderer and
// the rasterizer share this): complete mode (D1) and progressive mode (the viewer's).
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "core/image.h"
#include "core/input_mapping.h"
#include "core/level_texels.h"
#include "core/tile_cache.h"

namespace softcam::raster {

/// Renders one frame from the given texels into `out` (which may hold an earlier frame whose
/// memory it can reuse). Called once with a TileRecorder (which returns black and records the
/// tiles touched) and once with the resident tiles.
using TexelFrameRenderer = std::function<void(const LevelTexels&, ImageRGBA& out)>;

/// Complete mode (D1): a first pass records every tile the frame samples, the cache loads them all
/// (and the ancestors of any that fail), then the frame renders from exactly that resident set.
/// `fallbacks` (optional) receives how many texel fetches came from a coarser level.
ImageRGBA RenderCompleteFrame(TileCache& cache, const TexelFrameRenderer& render, size_t* fallbacks = nullptr);

/// What of a frame's working set is resident now, for progressive mode: never waits, never
/// requests.
struct ResidentSet {
    /// The touched tiles that are resident, and for every absent one (missing or failed) its
    /// resident ancestors: TileSetTexels samples the finest of them.
    TileSetTexels::TileMap tiles;
    std::vector<TileKey> missing;           ///< touched, not resident, not failed for good
    std::vector<TileKey> missingAncestors;  ///< ancestors of absent tiles, not resident, not failed; coarsest first
    /// Absent tiles (touched, or standing in) that failed transiently and will be retried.
    size_t retrying = 0;
};
ResidentSet GatherResident(TileCache& cache, const std::vector<TileKey>& touched);

/// A frame drawn from whatever is resident (the viewer's mode): nothing waits for I/O.
struct ProgressiveFrame {
    ImageRGBA image;
    /// The recording pass's frame (black, never shown), kept so that rendering again into this
    /// ProgressiveFrame reuses both frames' memory instead of faulting in new pages.
    ImageRGBA recording;
    /// Every tile the frame samples was resident (or has failed for good): drawing again with
    /// the same view gives the same frame.
    bool complete = false;
    size_t tilesTouched = 0;
    size_t tilesMissing = 0;   ///< sampled from coarser resident ancestors instead
    /// Tiles the frame lacks that failed transiently (a server away): `complete` may be true, but
    /// drawing again after their wait may bring them in (the viewer redraws a few times a second).
    size_t tilesRetrying = 0;
    size_t fallbacks = 0;      ///< texel fetches that came from a coarser level
    /// The tiles this frame touched: rendering again into this ProgressiveFrame takes them as
    /// the prediction of the next frame's (RenderProgressiveFrameInto).
    std::vector<TileKey> touched;
    /// Set by the caller: tiles wanted besides the frame's own, requested after its missing
    /// tiles and before the prefetch ring (the viewer: what the last frame's metering lacked,
    /// viewer/pipeline.h MeterFrameResident). They do not make the frame incomplete.
    std::vector<TileKey> alsoWanted;
    /// Frames drawn into this ProgressiveFrame in one pass (the prediction held) and those drawn
    /// again because it missed a resident tile.
    uint64_t predictedFrames = 0, redrawnFrames = 0;
};
/// Progressive mode: renders from the resident tiles, a missing tile sampled from its finest
/// resident ancestor, and asks the cache (Request, asynchronous) for what the frame lacks: the
/// missing tiles' ancestors (coarsest first), then the missing visible tiles, then a prefetch
/// ring around the view (wrapping across the seam of 360-degree inputs). Never waits for a tile.
ProgressiveFrame RenderProgressiveFrame(TileCache& cache, const InputMapping& mapping,
                                        const TexelFrameRenderer& render);
/// The same into `frame`, reusing its memory (the viewer keeps one across frames). When `frame`
/// holds an earlier frame's touched tiles, they predict this one's: a single pass draws from the
/// resident tiles of the prediction (those tiles, the ring around them, their children and
/// parents) while recording what it touches, and is kept when the prediction held every needed
/// resident tile (a complete frame is then exactly complete mode's: the same tiles, and for a
/// failed one the same finest ancestor), or when the prediction named every tile it touched and
/// only tiles that arrived during the pass are missing from it (the frame is then the one the
/// tiles resident when it began give, and not complete, so that the next frame draws them);
/// otherwise it is drawn again from exactly the needed set. Without an earlier frame: the
/// recording pass, then the drawing pass.
void RenderProgressiveFrameInto(TileCache& cache, const InputMapping& mapping, const TexelFrameRenderer& render,
                                ProgressiveFrame& frame);

}  // namespace softcam::raster
