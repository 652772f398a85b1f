#include "viewer/pipeline.h"

#include <stdlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <sstream>

#include <tbb/task_group.h>

#include "core/error.h"
#include "core/atomic_file.h"
#include "core/dzi.h"
#include "core/exr_pyramid.h"
#include "core/fp_env.h"
#include "core/icc_profile.h"
#include "core/math.h"
#include "core/patterns.h"
#include "core/tile_source.h"
#include "raster/residency.h"
#include "tonemap/color_pipeline.h"

namespace softcam {

namespace {

std::optional<double> Attribute(const ImageInfo& info, const std::string& key) {
    const auto it = info.attributes.find(key);
    if (it == info.attributes.end()) return std::nullopt;
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    while (*end == ' ' || *end == '\t') ++end;
    if (end == it->second.c_str() || *end != '\0' || !std::isfinite(v)) {
        throw FormatError(info.path + ": metadata " + key + " = '" + it->second + "' is not a number");
    }
    return v;
}

Mat3 ParsePose(const std::string& text) {
    std::stringstream s(text);
    double angles[3];
    char comma1 = 0, comma2 = 0;
    if (!(s >> angles[0] >> comma1 >> angles[1] >> comma2 >> angles[2]) || !s.eof() || comma1 != ',' || comma2 != ',' ||
        !std::isfinite(angles[0] + angles[1] + angles[2])) {
        throw UsageError("--pose expects yaw,pitch,roll in degrees, got '" + text + "'");
    }
    return YawPitchRoll(angles[0] * kDegrees, angles[1] * kDegrees, angles[2] * kDegrees);
}

std::string Degrees(double v) {
    std::ostringstream s;
    s << v;
    return s.str();
}

}  // namespace

InputMapping ResolveInputMapping(const ImageInfo& info, const InputMappingOptions& o,
                                 std::vector<std::string>* notes) {
    const int w = info.width, h = info.height;
    InputMappingOptions m = o;  // explicit flags, completed from metadata below
    bool fromMetadata = false;
    if (!m.projection) {
        if (const auto it = info.attributes.find("softcam:projection"); it != info.attributes.end()) {
            m.projection = it->second;
            fromMetadata = true;
            auto fill = [&](std::optional<double>& field, const char* key) {
                if (!field) field = Attribute(info, key);
            };
            fill(m.thetaMin, "softcam:theta_min");
            fill(m.thetaMax, "softcam:theta_max");
            fill(m.phiMin, "softcam:phi_min");
            fill(m.phiMax, "softcam:phi_max");
            fill(m.hfov, "softcam:hfov");
            fill(m.cx, "softcam:cx");
            fill(m.cy, "softcam:cy");
            if (!m.pose) {
                if (const auto p = info.attributes.find("softcam:pose"); p != info.attributes.end()) m.pose = p->second;
            }
        }
    }
    if (!m.projection && info.envmap == "latlong" && !o.thetaMin && !o.thetaMax && !o.phiMin &&
        !o.phiMax && !o.hfov && !o.vfov) {
        // D12: OpenEXR's own lat-long convention.
        InputMapping mapping = InputMapping::OpenExrLatLong(w, h);
        if (m.pose) mapping.pose = ParsePose(*m.pose);
        mapping.Validate();
        return mapping;
    }
    if (!m.projection) {
        if (w == 2 * h) {
            m.projection = "spherical";
            notes->push_back("no projection metadata; " + std::to_string(w) + "x" + std::to_string(h) +
                             " is 2:1, inferring a full spherical panorama (override with --projection)");
        } else if (!o.thetaMin && !o.thetaMax && !o.phiMin && !o.phiMax) {
            m.projection = "planar";
            if (!m.hfov && !m.vfov) {
                m.hfov = 60.0;
                notes->push_back("no projection metadata; inferring a planar image with a 60 degree "
                                 "horizontal field of view (override with --projection and --hfov)");
            } else {
                notes->push_back("no projection metadata; inferring a planar image");
            }
        } else {
            m.projection = "spherical";
            notes->push_back("no projection metadata; longitude/latitude extents given, inferring spherical");
        }
    }
    const std::optional<Projection> projection = ParseProjection(*m.projection);
    if (!projection) {
        if (fromMetadata) throw FormatError(info.path + ": unknown softcam:projection '" + *m.projection + "'");
        throw UsageError("--projection must be planar, cylindrical or spherical, not '" + *m.projection + "'");
    }

    InputMapping mapping;
    if (*projection == Projection::Planar) {
        if (m.thetaMin || m.thetaMax || m.phiMin || m.phiMax) {
            throw UsageError("--theta-min/--theta-max/--phi-min/--phi-max describe curved inputs; a planar "
                             "input takes --hfov or --vfov");
        }
        double hfov;
        if (m.hfov && m.vfov) {
            // Both given: they must agree with the image's aspect ratio for square texels.
            const double fromV = 2.0 * dmath::Atan(dmath::Tan(0.5 * *m.vfov * kDegrees) * w / h) / kDegrees;
            if (std::fabs(fromV - *m.hfov) > 0.01 * *m.hfov) {
                throw UsageError("--hfov " + Degrees(*m.hfov) + " and --vfov " + Degrees(*m.vfov) +
                                 " disagree for a " + std::to_string(w) + "x" + std::to_string(h) +
                                 " image (square texels would need --vfov for hfov " + Degrees(fromV) + ")");
            }
            hfov = *m.hfov;
        } else if (m.vfov) {
            hfov = 2.0 * dmath::Atan(dmath::Tan(0.5 * *m.vfov * kDegrees) * w / h) / kDegrees;
        } else if (m.hfov) {
            hfov = *m.hfov;
        } else {
            throw UsageError("a planar input needs --hfov or --vfov");
        }
        if (!(hfov > 0 && hfov < 180)) throw UsageError("--hfov must be within (0, 180) degrees for a planar input");
        mapping = InputMapping::Planar(w, h, hfov * kDegrees, m.cx ? *m.cx : NAN, m.cy ? *m.cy : NAN);
    } else {
        if (m.cx || m.cy) throw UsageError("--cx/--cy (principal point) apply to planar inputs only");
        if (m.hfov && (m.thetaMin || m.thetaMax)) {
            throw UsageError("give the longitude extent either as --hfov or as --theta-min/--theta-max, not both");
        }
        if (m.vfov && (m.phiMin || m.phiMax)) {
            throw UsageError("give the vertical extent either as --vfov or as --phi-min/--phi-max, not both");
        }
        if (m.thetaMin.has_value() != m.thetaMax.has_value()) throw UsageError("--theta-min and --theta-max go together");
        if (m.phiMin.has_value() != m.phiMax.has_value()) throw UsageError("--phi-min and --phi-max go together");
        double thetaMin = -180, thetaMax = 180;
        if (m.hfov) thetaMin = -0.5 * *m.hfov, thetaMax = 0.5 * *m.hfov;
        if (m.thetaMin) thetaMin = *m.thetaMin, thetaMax = *m.thetaMax;
        if (!(thetaMax > thetaMin)) throw UsageError("--theta-max must exceed --theta-min");
        const double extent = (thetaMax - thetaMin) * kDegrees;
        if (*projection == Projection::Spherical) {
            double phiMin, phiMax;
            if (m.phiMin) {
                phiMin = *m.phiMin, phiMax = *m.phiMax;
            } else if (m.vfov) {
                phiMin = -0.5 * *m.vfov, phiMax = 0.5 * *m.vfov;
            } else {  // square texels, centred on the horizon
                const double half = 0.5 * extent * h / w / kDegrees;
                phiMin = -std::min(90.0, half), phiMax = std::min(90.0, half);
            }
            if (!(phiMax > phiMin) || phiMax > 90 || phiMin < -90)
                throw UsageError("the latitude extent must lie within [-90, 90] degrees with --phi-max > --phi-min");
            mapping = InputMapping::Spherical(w, h, thetaMin * kDegrees, thetaMax * kDegrees, phiMax * kDegrees,
                                              phiMin * kDegrees);
        } else {
            if (m.phiMin || m.vfov) {
                const double lo = m.phiMin ? *m.phiMin : -0.5 * *m.vfov, hi = m.phiMin ? *m.phiMax : 0.5 * *m.vfov;
                if (!(hi > lo) || hi >= 90 || lo <= -90)
                    throw UsageError("cylinder elevations must lie within (-90, 90) degrees with --phi-max > --phi-min");
                mapping = InputMapping::Cylindrical(w, h, thetaMin * kDegrees, thetaMax * kDegrees, hi * kDegrees, lo * kDegrees);
            } else {  // square texels: the cylinder's radius is W / extent texels
                mapping = InputMapping::Cylindrical(w, h, thetaMin * kDegrees, thetaMax * kDegrees, 0, 0);
                const double half = 0.5 * h * extent / w;
                mapping.top = half;
                mapping.bottom = -half;
            }
        }
    }
    if (m.pose) mapping.pose = ParsePose(*m.pose);
    mapping.Validate();
    return mapping;
}

color::Chromaticities ResolveInputPrimaries(const ImageInfo& info, const InputMappingOptions& options,
                                            std::vector<std::string>* notes) {
    if (options.colorspace) {
        if (const auto c = tonemap::PrimariesForColorSpaceName(*options.colorspace)) return *c;
        if (!tonemap::UserOcioConfigPath().empty()) {
            // A colour space of the user's $OCIO config: OCIO converts from it (D16); the
            // statistics and the matrices then follow that config, not these primaries.
            notes->push_back("--input-colorspace " + *options.colorspace + ": a colour space of $OCIO's config");
            return color::Rec709();
        }
        throw UsageError("unknown colour space '" + *options.colorspace +
                         "' (known: srgb, rec709, prophoto, p3, rec2020, acescg and the built-in OCIO config's "
                         "lin_prophoto, lin_srgb, lin_p3, lin_rec2020)");
    }
    if (info.chromaticities) return *info.chromaticities;
    if (!info.iccProfile.empty()) {
        // D21: the embedded profile names the colour space.
        if (const std::optional<IccColorSpace> icc = ParseIccProfile(info.iccProfile)) {
            // Integer RGB data decodes through the profile's own tone curves (core/image_io.h);
            // only when those cannot be used (an unreadable curve tag, grey data) does the sRGB
            // curve stand in for a curve that is not sRGB.
            if (info.srgbEncoded && !icc->srgbCurve) {
                notes->push_back(info.path + ": the embedded ICC profile's tone curves cannot be used; "
                                 "its values are decoded with the sRGB curve");
            }
            return icc->primaries;
        }
        notes->push_back(info.path + ": the embedded ICC profile is not an RGB matrix profile; assuming sRGB "
                         "primaries (override with --colorspace)");
    }
    return color::Rec709();
}

namespace {

/// Bytes of a whole image's float RGBA mip chain: the level-0 image and 1/3 more for the rest.
uint64_t MipChainBytes(const ImageInfo& info) {
    const uint64_t level0 = uint64_t(std::max(info.width, 0)) * uint64_t(std::max(info.height, 0)) * 4 * sizeof(float);
    return level0 + level0 / 3;
}

/// A new private folder for D19's temporary pyramid: $TMPDIR (or /tmp) unless one is given.
std::shared_ptr<TemporaryPath> MakeTemporaryFolder(const std::string& parent) {
    return std::make_shared<TemporaryPath>(MakePrivateFolder("softcam-pyramid", "the temporary pyramid", parent));
}

}  // namespace

namespace {

/// The pyramid source for a path, or nullptr when it is not a pyramid.
std::unique_ptr<TileSource> OpenPyramid(const std::string& path, const DziRemoteOptions& remote = {}) {
    if (IsDzi(path)) return OpenDzi(path, remote);
    if (IsTiledMipmappedExr(path)) return OpenExrPyramid(path);
    return nullptr;
}

}  // namespace

InputDescription DescribeInput(const std::string& path) {
    InputDescription d;
    if (std::unique_ptr<TileSource> pyramid = OpenPyramid(path)) {
        d.pyramid = pyramid->Info();
        d.info = d.pyramid->metadata;
    } else {
        d.info = ProbeImage(path);
    }
    return d;
}

Scene LoadScene(const std::string& path, const InputMappingOptions& options, const SceneOptions& sceneOptions) {
    TileCache::Options cacheOptions;
    if (sceneOptions.cacheBytes > 0) cacheOptions.budgetBytes = sceneOptions.cacheBytes;
    cacheOptions.loaderThreads = sceneOptions.loaderThreads;

    Scene scene;
    if (const std::optional<patterns::ProceduralSize> size = patterns::ParseProceduralInput(path)) {
        // procedural:WxH, a spherical panorama of any size computed tile by tile (no file).
        const int64_t w = size->width, h = size->height;
        // The pattern at each level's own size: the procedural pyramid's floor chain.
        const int levels = PyramidInfo::FullChainLength(int(w), int(h));
        const std::vector<int> widths = PyramidInfo::FloorChain(int(w), levels);
        const std::vector<int> heights = PyramidInfo::FloorChain(int(h), levels);
        auto source = MakeProceduralPyramid(
            w, h, 256,
            [widths, heights](int level, int64_t tx, int64_t ty, float rgba[4]) {
                patterns::PanoramaTexel(widths[size_t(level)], heights[size_t(level)], tx, ty, rgba);
            },
            path);
        scene.info = source->Info().metadata;
        if (!options.projection) scene.info.attributes["softcam:projection"] = "spherical";
        scene.mapping = ResolveInputMapping(scene.info, options, &scene.notes);
        scene.primaries = ResolveInputPrimaries(scene.info, options, &scene.notes);
        scene.storage = "procedural pyramid";
        scene.cache = std::make_shared<TileCache>(std::move(source), cacheOptions);
        return scene;
    }
    if (std::unique_ptr<TileSource> pyramid = OpenPyramid(path, sceneOptions.remote)) {
        scene.info = pyramid->Info().metadata;
        scene.mapping = ResolveInputMapping(scene.info, options, &scene.notes);
        scene.primaries = ResolveInputPrimaries(scene.info, options, &scene.notes);
        scene.storage = pyramid->Info().format == "dzi" ? "Deep Zoom pyramid" : "tiled OpenEXR pyramid";
        scene.cache = std::make_shared<TileCache>(std::move(pyramid), cacheOptions);
        return scene;
    }
    scene.info = ProbeImage(path);
    scene.mapping = ResolveInputMapping(scene.info, options, &scene.notes);
    scene.primaries = ResolveInputPrimaries(scene.info, options, &scene.notes);
    if (MipChainBytes(scene.info) > cacheOptions.budgetBytes) {
        // D19: too big to hold whole; build a pyramid on disk (lossless float, so that it renders
        // exactly as the image held whole would) and read it through the cache.
        scene.temporary = MakeTemporaryFolder(sceneOptions.temporaryDir);
        const std::string pyramid = (std::filesystem::path(scene.temporary->Path()) / "pyramid.exr").string();
        BuildOptions build;
        build.compression = "zip";
        build.halfFloat = false;
        build.mapping = scene.mapping;
        build.chromaticities = scene.primaries;
        // Ctrl-C during a long build must not leave gigabytes in $TMPDIR.
        build.removeTemporaryOnSignal = true;
        const BuildResult built = BuildExrPyramid(path, pyramid, build, sceneOptions.buildProgress);
        if (built.sanitizedCount > 0) {
            scene.notes.push_back(std::to_string(built.sanitizedCount) +
                                  " non-finite or out-of-range values were replaced (NaN -> 0, beyond +-65504 -> +-65504)");
        }
        scene.notes.push_back(path + ": larger than the cache budget (" +
                              std::to_string(MipChainBytes(scene.info) >> 20) + " MiB decoded > " +
                              std::to_string(cacheOptions.budgetBytes >> 20) + " MiB); built a temporary pyramid (D19)");
        scene.storage = "temporary on-disk pyramid";
        scene.cache = std::make_shared<TileCache>(OpenExrPyramid(pyramid), cacheOptions);
        return scene;
    }
    ReadOptions read;
    read.maxDecodedBytes = std::max(read.maxDecodedBytes, MipChainBytes(scene.info));
    LoadedImage loaded = ReadImage(path, read);
    if (loaded.sanitizedCount > 0) {
        scene.notes.push_back(std::to_string(loaded.sanitizedCount) +
                              " non-finite or out-of-range values were replaced (NaN -> 0, beyond +-65504 -> +-65504)");
    }
    scene.storage = "image in memory";
    scene.mips = std::make_shared<const MipChain>(std::move(loaded.pixels));
    return scene;
}

ImageRGBA RenderScene(Scene& scene, const View& view, const raster::ExactOptions& options, size_t* fallbacks) {
    if (scene.mips) {
        if (fallbacks) *fallbacks = 0;
        return raster::RenderExact(*scene.mips, scene.mapping, view, options);
    }
    if (!scene.cache) throw std::logic_error("RenderScene: the scene holds no texels");
    return raster::RenderExactComplete(*scene.cache, scene.mapping, view, options, fallbacks);
}

ImageRGBA RenderScene(Scene& scene, const View& view, const raster::RasterRenderOptions& options, size_t* fallbacks,
                      raster::RasterFrameStats* stats) {
    if (scene.mips) {
        if (fallbacks) *fallbacks = 0;
        return raster::RenderRaster(*scene.mips, scene.mapping, view, options, stats);
    }
    if (!scene.cache) throw std::logic_error("RenderScene: the scene holds no texels");
    return raster::RenderRasterComplete(*scene.cache, scene.mapping, view, options, stats, fallbacks);
}

namespace {

// The context and gradient histograms of an image held in memory: every texel is there.
void CollectMipChainHistograms(const MipChain& mips, const InputMapping& mapping, const View& view,
                               const tonemap::LumaWeights& luma, const tonemap::StatisticsOptions& options,
                               tonemap::FrameHistograms* out) {
    const MipChainTexels texels(mips);
    tonemap::CollectTexelHistograms(texels, tonemap::PlanStatistics(mapping, view, texels, options), luma, out);
}

}  // namespace

tonemap::FrameHistograms MeterFrame(Scene& scene, const View& view, const ImageRGBA& frame,
                                    const tonemap::LumaWeights& luma, const tonemap::StatisticsOptions& options) {
    tonemap::FrameHistograms histograms;
    tonemap::CollectViewHistograms(frame, luma, options, &histograms);
    if (scene.mips) {
        CollectMipChainHistograms(*scene.mips, scene.mapping, view, luma, options, &histograms);
        return histograms;
    }
    if (!scene.cache) throw std::logic_error("MeterFrame: the scene holds no texels");
    // Complete mode through the renderers' own loader: a first pass over a TileRecorder learns the
    // tiles, the second reads them resident. The plan depends on the level sizes only.
    const TileRecorder sizes(scene.cache->Info());
    const tonemap::StatisticsPlan plan = tonemap::PlanStatistics(scene.mapping, view, sizes, options);
    raster::RenderCompleteFrame(*scene.cache, [&](const LevelTexels& texels, ImageRGBA&) {
        if (dynamic_cast<const TileRecorder*>(&texels) != nullptr) {
            tonemap::FrameHistograms recording;
            tonemap::CollectTexelHistograms(texels, plan, luma, &recording);
        } else {
            tonemap::CollectTexelHistograms(texels, plan, luma, &histograms);
        }
    });
    return histograms;
}

tonemap::FrameHistograms MeterFrameResident(Scene& scene, const View& view, const ImageRGBA& frame,
                                            const tonemap::LumaWeights& luma, const tonemap::StatisticsOptions& options,
                                            std::vector<TileKey>* missing) {
    tonemap::FrameHistograms histograms = MeterTexelsResident(scene, view, luma, options, missing);
    tonemap::CollectViewHistograms(frame, luma, options, &histograms);
    return histograms;
}

struct TexelMeterBeside::Task {
    tbb::task_group group;
    tonemap::FrameHistograms histograms;
    tonemap::LumaWeights luma;
    bool finished = false;
    std::unique_ptr<tonemap::ViewHistogramCollector> view;  ///< CountViewWhileRendering's
};

TexelMeterBeside::TexelMeterBeside(Scene& scene, const View& view, const tonemap::LumaWeights& luma,
                                   std::vector<TileKey>* missing)
    : task_(std::make_unique<Task>()) {
    task_->luma = luma;
    Task* task = task_.get();
    task->group.run([&scene, view, task, missing] {
        ScopedFpEnvironment fp;
        task->histograms = MeterTexelsResident(scene, view, task->luma, {}, missing);
    });
}

TexelMeterBeside::~TexelMeterBeside() {
    if (task_->finished) return;
    try {
        task_->group.wait();
    } catch (...) {  // the exception that unwinds this frame is the one to report
    }
}

tonemap::FrameHistograms TexelMeterBeside::Finish(const ImageRGBA& frame) {
    task_->finished = true;
    task_->group.wait();  // rethrows the metering's exception
    const tonemap::ViewHistogramCollector* view = task_->view.get();
    if (view && view->Complete()) {
        view->AddTo(&task_->histograms);
    } else {
        tonemap::CollectViewHistograms(frame, task_->luma, {}, &task_->histograms);
    }
    return std::move(task_->histograms);
}

void TexelMeterBeside::CountViewWhileRendering(raster::RasterRenderOptions& options, int width, int height) {
    task_->view = std::make_unique<tonemap::ViewHistogramCollector>(width, height, task_->luma);
    tonemap::ViewHistogramCollector* view = task_->view.get();
    options.tileDone = [view](const ImageRGBA& frame, int x0, int y0, int x1, int y1) {
        view->Add(frame, x0, y0, x1, y1);
    };
}

tonemap::FrameHistograms MeterTexelsResident(Scene& scene, const View& view, const tonemap::LumaWeights& luma,
                                             const tonemap::StatisticsOptions& options, std::vector<TileKey>* missing) {
    if (missing) missing->clear();
    tonemap::FrameHistograms histograms;
    if (scene.mips) {
        CollectMipChainHistograms(*scene.mips, scene.mapping, view, luma, options, &histograms);
        return histograms;
    }
    if (!scene.cache) throw std::logic_error("MeterTexelsResident: the scene holds no texels");
    // The tiles the metering reads, then what of them (or of their ancestors) is resident: the
    // progressive frames' own gatherer (residency.h), which never waits and requests nothing.
    const PyramidInfo& info = scene.cache->Info();
    TileRecorder recorder(info);
    const tonemap::StatisticsPlan plan = tonemap::PlanStatistics(scene.mapping, view, recorder, options);
    tonemap::FrameHistograms recording;
    tonemap::CollectTexelHistograms(recorder, plan, luma, &recording);
    raster::ResidentSet resident = raster::GatherResident(*scene.cache, recorder.Touched());
    if (missing) {
        *missing = std::move(resident.missingAncestors);
        missing->insert(missing->end(), resident.missing.begin(), resident.missing.end());
        std::stable_sort(missing->begin(), missing->end(),
                         [](const TileKey& a, const TileKey& b) { return a.level > b.level; });
    }
    const TileSetTexels texels(info, std::move(resident.tiles));
    tonemap::CollectTexelHistograms(texels, plan, luma, &histograms);
    return histograms;
}

}  // namespace softcam
