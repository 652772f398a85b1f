#include "raster/mesh_renderer.h"

#include <algorithm>
#include <chrono>
#include <optional>
#include <cmath>
#include <cstring>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/error.h"
#include "core/fp_env.h"
#include "raster/arena.h"
#include "core/math.h"
#include "raster/interpolation.h"
#include "raster/scratch.h"
#include "raster/texture_sampler.h"

namespace softcam::raster {

namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

// D4: float offsets within +-2^12 texels (at the level they are sampled at; proxy_mesh.cpp
// refines cells until that holds).
constexpr double kMaxOffset = 4096;

// A vertex during clipping: homogeneous pixel coordinates and the texture-coordinate offsets
// from the triangle's origin, in level-0 texels. Clipping interpolates all of it linearly
// (exact in clip space, so perspective-correct interpolation is preserved, VK
// [primsrast-polygons-basic]).
struct ClipVertex {
    double x, y, w;
    double du, dv;
};

// One plane of the clipper: keeps points with a x + b y + c w + d >= 0.
struct ClipPlane {
    double a, b, c, d;
    double Distance(const ClipVertex& p) const { return a * p.x + b * p.y + c * p.w + d; }
};
// The near plane of pure perspective (R3): w = Z >= 1e-6.
constexpr ClipPlane kNearPlane{0, 0, 1, -1e-6};

// Sutherland-Hodgman against one plane, with the fixed formula t = d0 / (d0 - d1) (R3). The
// polygon keeps its vertex order, so fan triangulation preserves submission order.
int ClipPolygon(const ClipPlane& plane, const ClipVertex* in, int n, ClipVertex* out) {
    int m = 0;
    for (int k = 0; k < n; ++k) {
        const ClipVertex& p = in[k];
        const ClipVertex& q = in[(k + 1) % n];
        const double dp = plane.Distance(p), dq = plane.Distance(q);
        if (dp >= 0) out[m++] = p;
        if ((dp >= 0) != (dq >= 0)) {
            // Always from the inside vertex towards the outside one: the neighbour that shares
            // this edge walks it the other way round and must get the same bits (watertight).
            const ClipVertex& a = dp >= 0 ? p : q;
            const ClipVertex& b = dp >= 0 ? q : p;
            const double da = dp >= 0 ? dp : dq, db = dp >= 0 ? dq : dp;
            const double t = da / (da - db);
            out[m++] = {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.w + t * (b.w - a.w),
                        a.du + t * (b.du - a.du), a.dv + t * (b.dv - a.dv)};
        }
    }
    return m;
}

// Per set-up triangle: what the quad shader needs.
struct TriangleShading {
    AttributePlanes planes;
    int shift = 0;        // edge values are shifted right by this before the int32 kernel
    int offsetLevel = 0;  // offsets are in units of 2^offsetLevel level-0 texels (D4)
    int64_t originU = 0, originV = 0;  // 1/256 level-0 texels
};

class TriangleAssembler {
public:
    TriangleAssembler(const ProxyMesh& mesh, const View& view, const RasterRenderOptions& options,
                      RasterFrameStats& stats, bool keepCorners = false)
        : mesh_(mesh), view_(view), stats_(stats), keepCorners_(keepCorners) {
        const double g = options.guardBandPixels;
        // The guard band, kept inside the 16.8 range (R3, D10): |x|, |y| <= 2^15 after snapping
        // (a vertex on the plane 2^15 is exact in float and snaps to 2^23, which is allowed).
        const double lo = std::max(-g, -32768.0);
        const double hiX = std::min(view.width + g, 32768.0), hiY = std::min(view.height + g, 32768.0);
        planes_[planeCount_++] = {1, 0, -lo, 0};
        planes_[planeCount_++] = {-1, 0, hiX, 0};
        planes_[planeCount_++] = {0, 1, -lo, 0};
        planes_[planeCount_++] = {0, -1, hiY, 0};
    }

    /// Assembles mesh triangles [begin, end) in order.
    void Run(size_t begin, size_t end) {
        for (size_t k = begin; k < end; ++k) Assemble(mesh_.triangles[k]);
    }

    std::vector<TriangleSetup> setups;
    std::vector<TriangleShading> shading;
    /// With keepCorners: each set-up triangle's corners for BuildSnappedMesh.
    std::vector<std::array<SnappedVertex, 3>> keptCorners;

private:
    void Assemble(const std::array<uint32_t, 3>& tri) {
        const MeshVertex* v[3] = {&mesh_.vertices[tri[0]], &mesh_.vertices[tri[1]], &mesh_.vertices[tri[2]]};
        for (const MeshVertex* p : v) {
            // Behind the cull threshold (alpha < 1) or outside the lens's domain: the whole
            // triangle goes (D10). Pure perspective clips against the near plane instead.
            if (p->status == VertexStatus::Invalid || (!mesh_.perspective && p->status == VertexStatus::Behind)) {
                ++stats_.culledTriangles;
                return;
            }
        }
        if (mesh_.fisheyeRim && WrapsFisheyeAntipode(*v[0], *v[1], *v[2])) {
            ++stats_.culledTriangles;
            return;
        }
        // D4: an integer origin at vertex 0, offsets from it.
        const int64_t originU = std::llround(v[0]->u * 256.0), originV = std::llround(v[0]->v * 256.0);
        ClipVertex corners[3];
        for (int k = 0; k < 3; ++k) {
            corners[k] = {v[k]->x, v[k]->y, v[k]->w, v[k]->u - double(originU) / 256.0,
                          v[k]->v - double(originV) / 256.0};
        }
        if (mesh_.outputSeam) {
            double minX = corners[0].x, maxX = minX;
            for (const ClipVertex& c : corners) minX = std::min(minX, c.x), maxX = std::max(maxX, c.x);
            if (maxX - minX > 0.5 * mesh_.seamPeriodPixels) {
                // Crosses the output seam (ALGORITHMS §3.6 rule 2): once with the vertices left
                // of the centre moved right by 2 pi f, once with those right of it moved left.
                const double centre = 0.5 * view_.width, period = mesh_.seamPeriodPixels;
                ClipVertex shifted[3];
                for (int side = 0; side < 2; ++side) {
                    for (int k = 0; k < 3; ++k) {
                        shifted[k] = corners[k];
                        if (side == 0 && corners[k].x < centre) shifted[k].x += period;
                        if (side == 1 && corners[k].x >= centre) shifted[k].x -= period;
                    }
                    ClipAndSetUp(shifted, originU, originV);
                }
                ++stats_.seamCopies;
                return;
            }
        }
        ClipAndSetUp(corners, originU, originV);
    }

    void ClipAndSetUp(const ClipVertex corners[3], int64_t originU, int64_t originV) {
        ClipVertex bufferA[16], bufferB[16];
        ClipVertex* polygon = bufferA;
        ClipVertex* scratch = bufferB;
        int n = 3;
        std::copy(corners, corners + 3, polygon);
        bool clipped = false;
        const auto clipAgainst = [&](const ClipPlane& plane) {
            bool inside = true;
            for (int k = 0; k < n; ++k) inside = inside && plane.Distance(polygon[k]) >= 0;
            if (inside) return;
            clipped = true;
            n = ClipPolygon(plane, polygon, n, scratch);
            std::swap(polygon, scratch);
        };
        if (mesh_.perspective) clipAgainst(kNearPlane);
        for (int k = 0; k < planeCount_ && n >= 3; ++k) clipAgainst(planes_[k]);
        if (clipped) ++stats_.clippedTriangles;
        if (n < 3) return;

        // D4: offsets in units of 2^level texels so that they stay within +-2^12.
        double extent = 0;
        for (int k = 0; k < n; ++k) extent = std::max({extent, std::fabs(polygon[k].du), std::fabs(polygon[k].dv)});
        int level = 0;
        while (extent > kMaxOffset * double(int64_t(1) << level) && level < 40) ++level;
        const double toUnits = 1.0 / double(int64_t(1) << level);

        for (int k = 1; k + 1 < n; ++k) {
            const ClipVertex* fan[3] = {&polygon[0], &polygon[k], &polygon[k + 1]};
            std::array<ScreenPosition, 3> screen;
            for (int c = 0; c < 3; ++c) {
                screen[c] = {float(fan[c]->x / fan[c]->w), float(fan[c]->y / fan[c]->w)};
            }
            TriangleSetup setup;
            const uint32_t id = uint32_t(setups.size());
            if (SetupTriangle(screen, view_.width, view_.height, id, &setup) != SetupResult::Accepted) continue;
            TriangleShading s;
            s.offsetLevel = level;
            s.originU = originU;
            s.originV = originV;
            for (int i = 0; i < 3; ++i) {
                const ClipVertex& p = *fan[setup.sourceCorner[i]];
                const float r = mesh_.perspective ? float(1.0 / p.w) : 1.0f;
                s.planes.r[i] = r;
                s.planes.pu[i] = float(p.du * toUnits) * r;
                s.planes.pv[i] = float(p.dv * toUnits) * r;
            }
            s.shift = TriangleEdgeShift(setup);
            setups.push_back(setup);
            shading.push_back(s);
            if (keepCorners_) {
                std::array<SnappedVertex, 3>& out = keptCorners.emplace_back();
                for (int i = 0; i < 3; ++i) {
                    const ClipVertex& p = *fan[setup.sourceCorner[i]];
                    out[i] = {setup.vertex[i], double(originU) / 256.0 + p.du, double(originV) / 256.0 + p.dv,
                              mesh_.perspective ? p.w : 1.0};
                }
            }
        }
    }

    const ProxyMesh& mesh_;
    const View& view_;
    RasterFrameStats& stats_;
    bool keepCorners_;
    ClipPlane planes_[4];
    int planeCount_ = 0;
};

struct AssembledTriangles {
    std::vector<TriangleSetup> setups;
    std::vector<TriangleShading> shading;
    std::vector<std::array<SnappedVertex, 3>> corners;  // only with keepCorners
    bool perspective = false;                           // the mesh's: interpolation weighs by 1 / w
};

// Clipping and setup of the whole mesh, in parallel over chunks of triangles that are then
// joined in mesh order with their ids renumbered: the same triangles in the same order (R7) for
// any thread count.
AssembledTriangles AssembleTriangles(const ProxyMesh& mesh, const View& view, const RasterRenderOptions& options,
                                     RasterFrameStats& stats, bool keepCorners) {
    constexpr size_t kChunk = 1024;
    const size_t chunks = (mesh.triangles.size() + kChunk - 1) / kChunk;
    std::vector<RasterFrameStats> chunkStats(chunks);
    std::vector<std::optional<TriangleAssembler>> assemblers(chunks);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
        ScopedFpEnvironment fp;  // R23 on every worker
        for (size_t c = r.begin(); c < r.end(); ++c) {
            assemblers[c].emplace(mesh, view, options, chunkStats[c], keepCorners);
            assemblers[c]->Run(c * kChunk, std::min(mesh.triangles.size(), (c + 1) * kChunk));
        }
    });
    AssembledTriangles all;
    size_t total = 0;
    for (const std::optional<TriangleAssembler>& a : assemblers) total += a->setups.size();
    all.setups.reserve(total);
    all.shading.reserve(total);
    for (size_t c = 0; c < chunks; ++c) {
        TriangleAssembler& a = *assemblers[c];
        for (TriangleSetup& t : a.setups) {
            t.id = uint32_t(all.setups.size());
            all.setups.push_back(t);
        }
        all.shading.insert(all.shading.end(), a.shading.begin(), a.shading.end());
        all.corners.insert(all.corners.end(), a.keptCorners.begin(), a.keptCorners.end());
        stats.culledTriangles += chunkStats[c].culledTriangles;
        stats.clippedTriangles += chunkStats[c].clippedTriangles;
        stats.seamCopies += chunkStats[c].seamCopies;
    }
    return all;
}

void RenderFrame(const LevelTexels& source, const InputMapping& mapping, const View& view,
                 const RasterRenderOptions& options, ImageRGBA& out, RasterFrameStats& stats);

// The frame's geometry stages, timed: the proxy mesh, then clipping and setup (call under
// ScopedFpEnvironment, R23). RenderFrame rasterizes the result; BuildSnappedMesh hands it to GL.
AssembledTriangles MeshAndSetUp(const InputMapping& mapping, const View& view, const RasterRenderOptions& options,
                                RasterFrameStats& stats, bool keepCorners) {
    auto t0 = Clock::now();
    const ProxyMesh mesh = BuildProxyMesh(mapping, view, options.mesh);
    stats.mesh = mesh.stats;
    stats.meshTriangles = mesh.triangles.size();
    stats.meshMs = MsSince(t0);

    t0 = Clock::now();
    AssembledTriangles assembled = AssembleTriangles(mesh, view, options, stats, keepCorners);
    assembled.perspective = mesh.perspective;
    stats.setupTriangles = assembled.setups.size();
    stats.setupMs = MsSince(t0);
    return assembled;
}

void CheckFrameOptions(const View& view, const RasterRenderOptions& options) {
    if (view.width < 1 || view.height < 1 || view.width > kMaxFramebufferSide || view.height > kMaxFramebufferSide) {
        // 16.8 fixed point holds +-2^15 px (D3D11.3 §15.6.1, R3): a larger frame cannot be snapped.
        throw UsageError("the rasterizer draws frames of 1 to " + std::to_string(kMaxFramebufferSide) +
                         " pixels a side (16.8 fixed point), not " + std::to_string(view.width) + "x" +
                         std::to_string(view.height) + "; use --renderer exact for larger frames");
    }
    if (options.tileSize < 2 || options.tileSize % 2 != 0) {
        throw UsageError("the raster tile size must be even and at least 2 (2x2 quads, R8), not " +
                         std::to_string(options.tileSize));
    }
}

// Shades covered quads: interpolation (R6), one LOD per quad from coarse derivatives (R10-R12),
// trilinear sampling (R13-R16), and the pixel write. Only the quads' own pixels are written, so
// tiles need no locking (rasterizer.h).
class SamplingSink final : public QuadSink {
public:
    SamplingSink(const LevelTexels& texels, const std::vector<TriangleShading>& shading, bool wrapU, bool trilinear,
                 const std::array<float, 3>& background, ImageRGBA& out, RasterDebug* debug,
                 const std::function<void(const ImageRGBA&, int, int, int, int)>& tileDone)
        : sampler_(texels, wrapU, trilinear), shading_(shading), out_(out), debug_(debug), tileDone_(tileDone) {
        for (int c = 0; c < 3; ++c) backgroundPixel_[c] = background[size_t(c)];
        const float zero[4] = {};
        blackBackground_ = std::memcmp(backgroundPixel_, zero, sizeof zero) == 0;
    }

    // The background (alpha 0: nothing seen) under the tile's triangles, tile by tile: a pass of
    // its own over the frame wrote 15 MB at 1280x720 that shading then read back from memory.
    void BeginTile(const PixelRect& tile) override {
        const size_t width = size_t(tile.x1 - tile.x0);
        for (int y = tile.y0; y < tile.y1; ++y) {
            float* row = out_.Pixel(tile.x0, y);
            if (blackBackground_) {
                std::memset(row, 0, width * 4 * sizeof(float));  // +0.0f is all zero bits
                continue;
            }
            for (size_t x = 0; x < width; ++x) std::memcpy(row + 4 * x, backgroundPixel_, sizeof backgroundPixel_);
        }
    }

    void EndTile(const PixelRect& tile) override {
        if (tileDone_) tileDone_(out_, tile.x0, tile.y0, tile.x1, tile.y1);
    }

    void Shade(const TriangleSetup& triangle, const QuadList& quads, const PixelRect& /*tile*/) override {
        const TriangleShading& s = shading_[triangle.id];
        thread_local std::vector<int32_t> buffer;
        thread_local std::vector<FrameSampler::QuadLod> lods;
        const size_t n = 4 * quads.size();
        // qu and qv are followed by the kAddressBlock elements SampleQuads may read.
        const size_t stride = n + kAddressBlock;
        int32_t* const scratch = ScratchOf(buffer, 5 * stride);
        int32_t* e[3] = {scratch, scratch + stride, scratch + 2 * stride};
        int32_t* qu = scratch + 3 * stride;
        int32_t* qv = scratch + 4 * stride;
        std::fill(qu + n, qu + stride, 0);
        std::fill(qv + n, qv + stride, 0);
        const int shift = s.shift;
        if (shift == 0) {
            // Most triangles: every |E| over the triangle's widened bounds is below 2^30
            // (EdgeShiftFor), so each pixel's value is exact in int32, four pixels a quad at once.
            QuadPixelEdges(QuadEdgeEquationsOf(triangle), quads.x, quads.y, quads.size(), e[0], e[1], e[2]);
        } else {
            for (size_t q = 0; q < quads.size(); ++q) {
                const QuadFragment quad = quads[q];
                for (int i = 0; i < 3; ++i) {
                    int32_t* const quadEdges = e[i] + 4 * q;
                    for (int p = 0; p < 4; ++p) quadEdges[p] = int32_t(quad.Edge(triangle, i, p) >> shift);
                }
            }
        }
        InterpolateTexcoords(s.planes, e[0], e[1], e[2], n, qu, qv);

        FrameSampler::QuadBatch batch;
        batch.originU = s.originU;
        batch.originV = s.originV;
        batch.offsetLevel = s.offsetLevel;
        batch.qu = qu;
        batch.qv = qv;
        batch.masks = quads.mask;
        // Each quad's addresses are formed where it is written (QuadP0Address); `end` keeps the
        // quad filter's row stores inside the frame.
        batch.out = {out_.Pixel(0, 0), 4 * size_t(out_.Width()), quads.x, quads.y,
                     out_.Pixel(0, 0) + 4 * size_t(out_.Width()) * size_t(out_.Height())};
        batch.quads = quads.size();
        sampler_.SampleQuads(batch, debug_ ? ScratchOf(lods, quads.size()) : nullptr);
        if (!debug_) return;
        for (size_t q = 0; q < quads.size(); ++q) {
            const QuadFragment quad = quads[q];
            const FrameSampler::QuadLod& lod = lods[q];
            const int32_t* u = qu + 4 * q;
            const int32_t* v = qv + 4 * q;
            FixedTexcoord t[4];
            for (int p = 0; p < 4; ++p)
                t[p] = {s.originU + (int64_t(u[p]) << s.offsetLevel), s.originV + (int64_t(v[p]) << s.offsetLevel)};
            for (int p = 0; p < 4; ++p) {
                if (!(quad.mask & (1 << p))) continue;
                const int x = quad.x + (p & 1), y = quad.y + (p >> 1);
                debug_->coverage.Pixel(x, y)[0] += 1.0f;
                float* uv = debug_->uv.Pixel(x, y);
                uv[0] = float(double(t[p].u) / 256.0), uv[1] = float(double(t[p].v) / 256.0), uv[3] = 1.0f;
                float* lodPixel = debug_->lod.Pixel(x, y);
                lodPixel[0] = float(lod.lambda8) / 256.0f, lodPixel[1] = float(lod.levels.fine);
                lodPixel[2] = float(lod.levels.delta) / 256.0f, lodPixel[3] = 1.0f;
            }
        }
    }

private:
    const FrameSampler sampler_;
    const std::vector<TriangleShading>& shading_;
    float backgroundPixel_[4] = {0, 0, 0, 0};  ///< the background colour, alpha 0: nothing seen
    bool blackBackground_ = false;
    ImageRGBA& out_;
    RasterDebug* debug_;
    const std::function<void(const ImageRGBA&, int, int, int, int)>& tileDone_;
};

}  // namespace

ImageRGBA RenderRaster(const LevelTexels& source, const InputMapping& mapping, const View& view,
                       const RasterRenderOptions& options, RasterFrameStats* stats) {
    ImageRGBA out;
    RenderRasterInto(source, mapping, view, options, out, stats);
    return out;
}

void RenderRasterInto(const LevelTexels& source, const InputMapping& mapping, const View& view,
                      const RasterRenderOptions& options, ImageRGBA& out, RasterFrameStats* statsOut) {
    CheckFrameOptions(view, options);
    RasterFrameStats stats;
    // One arena for the whole frame: the mesh (its cells evaluated in parallel, pure functions:
    // the same mesh for any count) and the tiles (each writing its background first).
    RunWithThreads(options.threads, [&] { RenderFrame(source, mapping, view, options, out, stats); });
    if (statsOut) *statsOut = stats;
}

namespace {

void RenderFrame(const LevelTexels& source, const InputMapping& mapping, const View& view,
                 const RasterRenderOptions& options, ImageRGBA& out, RasterFrameStats& stats) {
    ScopedFpEnvironment fp;  // R23: on whichever thread the arena runs the frame's serial stages
    const AssembledTriangles assembled = MeshAndSetUp(mapping, view, options, stats, /*keepCorners=*/false);

    auto t0 = Clock::now();
    // Every pixel is written: the background tile by tile (SamplingSink::BeginTile), then the
    // triangles over it.
    if (out.Width() != view.width || out.Height() != view.height) out = ImageRGBA(view.width, view.height);
    if (options.debug) {
        options.debug->coverage = ImageRGBA(view.width, view.height);
        options.debug->uv = ImageRGBA(view.width, view.height);
        options.debug->lod = ImageRGBA(view.width, view.height);
    }
    SamplingSink sink(source, assembled.shading, mapping.WrapU(), options.trilinear, options.background, out,
                      options.debug, options.tileDone);
    RasterOptions raster;
    raster.tileSize = options.tileSize;
    raster.threads = 0;  // the frame's arena
    raster.forceInt64 = options.forceInt64;
    stats.raster = Rasterize(assembled.setups, view.width, view.height, raster, sink, &stats.binMs);
    stats.rasterMs = MsSince(t0) - stats.binMs;
}

}  // namespace

SnappedMesh BuildSnappedMesh(const InputMapping& mapping, const View& view, const RasterRenderOptions& options) {
    CheckFrameOptions(view, options);
    SnappedMesh out;
    RunWithThreads(options.threads, [&] {
        ScopedFpEnvironment fp;  // R23, as RenderFrame
        AssembledTriangles assembled = MeshAndSetUp(mapping, view, options, out.stats, /*keepCorners=*/true);
        out.perspective = assembled.perspective;
        out.triangles = std::move(assembled.corners);
    });
    return out;
}

ImageRGBA RenderRaster(const MipChain& source, const InputMapping& mapping, const View& view,
                       const RasterRenderOptions& options, RasterFrameStats* stats) {
    return RenderRaster(MipChainTexels(source), mapping, view, options, stats);
}

namespace {

// The frame renderer residency.h calls twice: its first pass, over a TileRecorder, only learns
// which tiles the frame samples, so it fills neither the debug buffers nor the stats.
TexelFrameRenderer TileFrameRenderer(const InputMapping& mapping, const View& view, const RasterRenderOptions& options,
                                     RasterFrameStats* stats) {
    return [&mapping, &view, options, stats](const LevelTexels& texels, ImageRGBA& out) {
        if (dynamic_cast<const TileRecorder*>(&texels) == nullptr) {
            return RenderRasterInto(texels, mapping, view, options, out, stats);
        }
        RasterRenderOptions recording = options;
        recording.debug = nullptr;
        recording.tileDone = nullptr;  // the recording pass's frame is discarded
        RenderRasterInto(texels, mapping, view, recording, out);
    };
}

}  // namespace

ImageRGBA RenderRasterComplete(TileCache& cache, const InputMapping& mapping, const View& view,
                               const RasterRenderOptions& options, RasterFrameStats* stats, size_t* fallbacks) {
    return RenderCompleteFrame(cache, TileFrameRenderer(mapping, view, options, stats), fallbacks);
}

ProgressiveFrame RenderRasterProgressive(TileCache& cache, const InputMapping& mapping, const View& view,
                                         const RasterRenderOptions& options) {
    return RenderProgressiveFrame(cache, mapping, TileFrameRenderer(mapping, view, options, nullptr));
}

void RenderRasterProgressiveInto(TileCache& cache, const InputMapping& mapping, const View& view,
                                 const RasterRenderOptions& options, ProgressiveFrame& frame, RasterFrameStats* stats) {
    RenderProgressiveFrameInto(cache, mapping, TileFrameRenderer(mapping, view, options, stats), frame);
}

}  // namespace softcam::raster
