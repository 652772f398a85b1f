// The frame pipeline (DECISIONS D24): open an input, decide how its texels map to directions,
// render a view, and deliver it scene-referred (EXR) or display-encoded (PNG). Shared by the CLI,
// the viewer (issue 6) and bench/.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/atomic_file.h"
#include "core/color.h"
#include "core/dzi.h"
#include "core/image_io.h"
#include "core/input_mapping.h"
#include "core/mip.h"
#include "core/patterns.h"
#include "core/pyramid_builder.h"
#include "core/tile_cache.h"
#include "core/view.h"
#include "raster/exact_renderer.h"
#include "raster/mesh_renderer.h"
#include "tonemap/statistics.h"

namespace softcam {

/// The input-mapping options every subcommand shares (D20). Unset fields come from the file's
/// metadata, else from inference. All angles in degrees.
struct InputMappingOptions {
    std::optional<std::string> projection;  ///< planar | cylindrical | spherical
    std::optional<double> thetaMin, thetaMax;  ///< longitude extent
    std::optional<double> phiMin, phiMax;      ///< latitude (spherical) or elevation (cylindrical) extent
    std::optional<double> hfov, vfov;          ///< planar: field of view; curved: extent centred on 0
    std::optional<double> cx, cy;              ///< planar principal point, texels
    std::optional<std::string> pose;           ///< "yaw,pitch,roll"
    std::optional<std::string> colorspace;     ///< input colour space name (core/color.h)
};

/// Decides the mapping of an image from explicit options, then the file's metadata ("softcam:*"
/// attributes, OpenEXR `envmap`, D12), then inference (2:1 -> full sphere). Appends a line to
/// `notes` for everything it inferred. Throws UsageError for inconsistent combinations.
InputMapping ResolveInputMapping(const ImageInfo& info, const InputMappingOptions& options,
                                 std::vector<std::string>* notes);
/// The input's primaries: --colorspace, else EXR chromaticities, else an embedded ICC profile's
/// (D21, core/icc_profile.h), else Rec.709/sRGB.
color::Chromaticities ResolveInputPrimaries(const ImageInfo& info, const InputMappingOptions& options,
                                            std::vector<std::string>* notes);

/// What an input is, without decoding its pixels: the header (for a DZI, what its .dzi and
/// sidecar say) and, for a pyramid, its level geometry.
struct InputDescription {
    ImageInfo info;
    /// Set for pyramids: tiled mip-mapped OpenEXR files and DZI folders.
    std::optional<PyramidInfo> pyramid;
};
/// Throws IoError or FormatError naming the file.
InputDescription DescribeInput(const std::string& path);

/// How LoadScene holds an input's texels.
struct SceneOptions {
    /// The tile cache's byte budget (--cache-mb); 0: TileCache::DefaultBudgetBytes(). A plain image
    /// whose in-memory mip chain would exceed it is built into a temporary on-disk pyramid (D19).
    uint64_t cacheBytes = 0;
    /// Concurrency of the cache's loader arena (D23).
    int loaderThreads = 2;
    /// How a pyramid over HTTP is reached (connections, disk cache).
    DziRemoteOptions remote;
    /// Where D19's temporary pyramid goes; empty: $TMPDIR, else /tmp.
    std::string temporaryDir;
    /// Progress of D19's temporary pyramid build (called on the loading thread).
    BuildProgressCallback buildProgress;
};

/// An input ready to render: its texels, its mapping and colour space. Exactly one of `mips` and
/// `cache` is set:
///  - `mips`: a plain image that fits the cache budget, decoded whole into a mip chain (D5 floor
///    chain) and sampled in place (no second copy in tiles);
///  - `cache`: a pyramid (tiled mip-mapped OpenEXR, DZI, D19's temporary pyramid of a big plain image),
///    read tile by tile through the budgeted cache.
/// Both render through the same filter code and give the same bits for the same levels.
struct Scene {
    ImageInfo info;
    InputMapping mapping;
    color::Chromaticities primaries;
    /// What holds the texels, for messages: "image in memory", "tiled OpenEXR pyramid", ...
    std::string storage;
    std::shared_ptr<const MipChain> mips;
    /// Declared before `cache` so that it is removed after the cache (and its readers) are gone.
    std::shared_ptr<TemporaryPath> temporary;
    std::shared_ptr<TileCache> cache;
    std::vector<std::string> notes;
};
/// Opens an input: `procedural:WxH` (patterns::ParseProceduralInput: PanoramaTexel's spherical
/// panorama of that size, its tiles computed on demand, a gigapixel or terapixel source without a
/// file, for the viewer, renders and benchmarks); an http(s):// or file:// DZI manifest (issue 8); a tiled, mip-mapped OpenEXR or a DZI as a pyramid; any other image decoded whole when
/// its mip chain fits the cache budget, else built into a temporary pyramid first (D19). The
/// mapping and primaries are resolved as ResolveInputMapping and ResolveInputPrimaries say.
Scene LoadScene(const std::string& path, const InputMappingOptions& options, const SceneOptions& sceneOptions = {});

/// Renders a view of the scene with the exact renderer: in place for an in-memory image, in
/// complete mode (D1: the frame's tiles loaded first) for a pyramid. `fallbacks` (optional)
/// receives how many texel fetches came from a coarser level because a tile failed.
ImageRGBA RenderScene(Scene& scene, const View& view, const raster::ExactOptions& options,
                      size_t* fallbacks = nullptr);
/// The same with the rasterizer (the GPU path, issue 4); `stats` (optional) receives the frame's
/// counts and stage times.
ImageRGBA RenderScene(Scene& scene, const View& view, const raster::RasterRenderOptions& options,
                      size_t* fallbacks = nullptr, raster::RasterFrameStats* stats = nullptr);

/// The frame's histograms (issue 5): the view's from the rendered scene-referred `frame`; the
/// context's and the gradients' from the scene's texels, for a pyramid in complete mode (D1: the
/// tiles they read are loaded first, so the statistics do not depend on what was resident).
tonemap::FrameHistograms MeterFrame(Scene& scene, const View& view, const ImageRGBA& frame,
                                    const tonemap::LumaWeights& luma, const tonemap::StatisticsOptions& options = {});

/// The viewer's metering for a pyramid in progressive mode: the context's and gradients'
/// histograms from the resident tiles only (TileCache::Find; a missing tile is read from its
/// finest resident ancestor), so it never waits for I/O and requests nothing. `missing` (if not
/// null) receives the tiles it lacked, coarsest first (the tiles it read and the ancestors that
/// would stand in for them; none that failed for good): the viewer asks for them with its next frame
/// (ProgressiveFrame::alsoWanted), since the context reaches beyond the tiles a frame draws. For
/// an in-memory image it is MeterFrame (and nothing is missing).
tonemap::FrameHistograms MeterFrameResident(Scene& scene, const View& view, const ImageRGBA& frame,
                                            const tonemap::LumaWeights& luma,
                                            const tonemap::StatisticsOptions& options = {},
                                            std::vector<TileKey>* missing = nullptr);
/// MeterFrameResident's half that does not read the frame: the context's and gradients' histograms
/// (and the plan), `missing` as there; CollectViewHistograms of the frame completes it. The viewer
/// runs it beside the frame's rendering, whose mesh building leaves a core idle (docs/viewer.md).
tonemap::FrameHistograms MeterTexelsResident(Scene& scene, const View& view, const tonemap::LumaWeights& luma,
                                             const tonemap::StatisticsOptions& options = {},
                                             std::vector<TileKey>* missing = nullptr);

/// MeterFrameResident split around the frame's rendering, as the viewer and `softcam bench
/// --stage frame` run it: the constructor starts MeterTexelsResident as a oneTBB task in the
/// calling arena (`missing` as there, written by that task: read it after Finish), the caller
/// renders, Finish waits for the task (rethrowing its exception) and adds the frame's view
/// histograms. The same histograms as MeterFrameResident over the same resident tiles. If Finish is
/// never called (the rendering threw), the destructor still waits for the task.
class TexelMeterBeside {
public:
    TexelMeterBeside(Scene& scene, const View& view, const tonemap::LumaWeights& luma,
                     std::vector<TileKey>* missing = nullptr);
    ~TexelMeterBeside();
    TexelMeterBeside(const TexelMeterBeside&) = delete;
    TexelMeterBeside& operator=(const TexelMeterBeside&) = delete;
    tonemap::FrameHistograms Finish(const ImageRGBA& frame);
    /// Counts the frame's view histograms tile by tile as `options` draws it (width x height;
    /// RasterRenderOptions::tileDone, tonemap::ViewHistogramCollector), while each tile is in the
    /// cache, instead of in Finish, which then only adds them (the same histograms). For a render
    /// that draws the frame once (RenderRasterInto); where the tiles did not cover the frame once,
    /// Finish reads the frame as before.
    void CountViewWhileRendering(raster::RasterRenderOptions& options, int width, int height);

private:
    struct Task;
    std::unique_ptr<Task> task_;
};

}  // namespace softcam
