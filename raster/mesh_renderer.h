// The GPU path on the CPU (ALGORITHMS §3.6 path B; RASTER_RULES; docs/rasterizer.md): the
// view's proxy mesh (raster/proxy_mesh.h) is culled, clipped and split at the output seam,
// snapped and set up (raster/setup.h), binned and rasterized in screen tiles by oneTBB
// (raster/rasterizer.h), and each covered 2x2 quad interpolates its texture coordinates
// (raster/interpolation.h), takes one LOD from its coarse derivatives and samples the pyramid
// trilinearly (raster/texture_sampler.h). `softcam render --renderer raster`, the default.
//
// Deterministic (D1): the mesh is built from pure functions of lattice points (evaluated in
// parallel, decided serially), the clipping and the setup are serial and in submission order;
// everything after snapping is integer arithmetic or a fixed sequence of float operations per
// pixel, so the frame is identical for any thread count, tile size and SIMD target.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <vector>

#include "core/image.h"
#include "core/input_mapping.h"
#include "core/level_texels.h"
#include "core/mip.h"
#include "core/tile_cache.h"
#include "core/view.h"
#include "raster/proxy_mesh.h"
#include "raster/rasterizer.h"
#include "raster/residency.h"

namespace softcam::raster {

/// Optional per-pixel buffers for `--debug` (allocated only when asked for).
struct RasterDebug {
    bool wanted = false;
    /// R: how many triangles covered the pixel (the watertight test: 1 inside the silhouette).
    ImageRGBA coverage;
    /// R, G: the level-0 texel coordinates u, v sampled (B: 0); A: 1 where covered.
    ImageRGBA uv;
    /// R: lambda8 / 256; G: the fine level; B: delta / 256; A: 1 where covered.
    ImageRGBA lod;
};

struct RasterRenderOptions {
    /// Screen tile side (even, >= 2) and worker threads (0 = all cores).
    int tileSize = kDefaultTileSize;
    int threads = 0;
    /// Trilinear between the two levels around lambda, or bilinear on the nearest level.
    bool trilinear = true;
    std::array<float, 3> background = {0, 0, 0};
    MeshOptions mesh;
    /// Every triangle on the int64 coverage kernel (R4's test).
    bool forceInt64 = false;
    /// Guard band beyond the viewport, pixels (R3); clipped coordinates stay within +-2^15.
    double guardBandPixels = 8192;
    RasterDebug* debug = nullptr;
    /// Called for every tile of the frame once the pass has drawn it, on the thread that drew
    /// it (tiles concurrently, in no fixed order), with the frame and the tile's pixels [x0, x1)
    /// x [y0, y1): for work that reads the tile while it is in the cache (the view histograms,
    /// tonemap::ViewHistogramCollector). A recording pass (residency.h) does not call it; a
    /// progressive frame's one-pass draw does, and may then be drawn again, calling it twice
    /// per tile (the collector notices: its counts no longer match the frame's). For one-pass
    /// renders, RenderRasterInto, the pixels it sees are the frame's.
    std::function<void(const ImageRGBA& frame, int x0, int y0, int x1, int y1)> tileDone;
};

/// What a frame did, in counts (deterministic) and stage times (wall clock, for reports only).
struct RasterFrameStats {
    MeshStats mesh;
    RasterStats raster;
    size_t meshTriangles = 0;
    size_t culledTriangles = 0;    ///< behind the camera, outside the lens's domain, wrapping the fisheye rim
    size_t clippedTriangles = 0;   ///< crossed the near plane or the guard band
    size_t seamCopies = 0;         ///< extra copies drawn across the output seam
    size_t setupTriangles = 0;     ///< set up and rasterized
    /// Stage times: mesh refinement and projection, clipping and triangle setup, binning, and
    /// rasterization with sampling (the tile pass).
    double meshMs = 0, setupMs = 0, binMs = 0, rasterMs = 0;
};

/// Renders the view from `source` (level 0 = the input; `mapping` its parameterisation).
/// Output: premultiplied linear RGBA, view.width x view.height; alpha 0 where no triangle covers.
ImageRGBA RenderRaster(const LevelTexels& source, const InputMapping& mapping, const View& view,
                       const RasterRenderOptions& options = {}, RasterFrameStats* stats = nullptr);
/// The same into `out`, reallocated only when its size differs from the view's: the viewer and
/// the benchmarks reuse one frame instead of faulting in a new one each time.
void RenderRasterInto(const LevelTexels& source, const InputMapping& mapping, const View& view,
                      const RasterRenderOptions& options, ImageRGBA& out, RasterFrameStats* stats = nullptr);
ImageRGBA RenderRaster(const MipChain& source, const InputMapping& mapping, const View& view,
                       const RasterRenderOptions& options = {}, RasterFrameStats* stats = nullptr);

/// One corner of a set-up triangle as a GPU receives it (issue 7's GL path, raster/gl_renderer.h):
/// the snapped position the CPU rasterizes, and the attributes its interpolation starts from.
struct SnappedVertex {
    FixedPoint position;   ///< 16.8 fixed point, y down, after clipping and the seam split
    double u = 0, v = 0;   ///< level-0 texel coordinates (texel centres at +0.5), absolute
    /// The clip w: perspective-correct interpolation weighs by 1 / w; 1 for curved lenses, which
    /// interpolate linearly in screen space.
    double w = 1;
};

/// The frame's triangles exactly as RenderRaster sets them up: in submission order, each with
/// its corners in the set-up's order (doubled area positive on the y-down screen). Only the
/// triangles RenderRaster draws are here: culled, degenerate and off-screen ones are not.
struct SnappedMesh {
    std::vector<std::array<SnappedVertex, 3>> triangles;
    bool perspective = false;  ///< interpolation weighs by 1 / w
    RasterFrameStats stats;    ///< the mesh and setup counts of the same frame
};

/// Builds the view's proxy mesh, culls, clips, splits and snaps it as RenderRaster does, and
/// returns the triangles instead of rasterizing them. Same options, same triangles.
SnappedMesh BuildSnappedMesh(const InputMapping& mapping, const View& view, const RasterRenderOptions& options = {});

/// Complete mode (D1) over a tile pyramid: records the tiles the frame samples, loads them all,
/// then renders from exactly that resident set.
ImageRGBA RenderRasterComplete(TileCache& cache, const InputMapping& mapping, const View& view,
                               const RasterRenderOptions& options = {}, RasterFrameStats* stats = nullptr,
                               size_t* fallbacks = nullptr);
/// Progressive mode: renders from what is resident, never waits (residency.h).
ProgressiveFrame RenderRasterProgressive(TileCache& cache, const InputMapping& mapping, const View& view,
                                         const RasterRenderOptions& options = {});
/// The same into `frame`, reusing its memory; `stats` (optional) receives the drawing pass's.
void RenderRasterProgressiveInto(TileCache& cache, const InputMapping& mapping, const View& view,
                                 const RasterRenderOptions& options, ProgressiveFrame& frame,
                                 RasterFrameStats* stats = nullptr);

}  // namespace softcam::raster
