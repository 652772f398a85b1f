#include "raster/exact_renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <climits>
#include <cmath>

#include "core/fp_env.h"
#include "raster/arena.h"
#include "core/math.h"

namespace softcam::raster {

std::string ToString(FootprintPolicy p) { return p == FootprintPolicy::Ideal ? "ideal" : "gpu"; }

std::optional<FootprintPolicy> ParseFootprintPolicy(const std::string& name) {
    if (name == "ideal") return FootprintPolicy::Ideal;
    if (name == "gpu") return FootprintPolicy::Gpu;
    return std::nullopt;
}

namespace {

int WrapIndex(int i, int n) {
    const int r = i % n;
    return r < 0 ? r + n : r;
}

// Where a pixel position looks in the input: texel coordinates at level 0 (the mapping's
// continuation outside the extent, for footprints), and whether a sample is taken there.
struct PixelTexel {
    bool valid = false;   // the lens shows a ray and the mapping gives it texel coordinates
    bool inside = false;  // and it lies inside the extent: a sample is taken
    double u = 0, v = 0;
};

PixelTexel LookUp(const View& view, const InputMapping& mapping, double x, double y) {
    PixelTexel result;
    Vec3 world;
    if (!view.PixelToDirection(x, y, &world)) return result;
    const TexelHit hit = mapping.DirectionToTexel(world);
    result.valid = hit.valid;
    result.inside = hit.valid && hit.inside;
    result.u = hit.u;
    result.v = hit.v;
    return result;
}

// u2 - u1 taken the short way round for 360-degree inputs.
double DeltaU(double u2, double u1, const InputMapping& mapping) {
    double d = u2 - u1;
    if (mapping.WrapU()) {
        if (d > 0.5 * mapping.width) d -= mapping.width;
        if (d < -0.5 * mapping.width) d += mapping.width;
    }
    return d;
}

// Ideal policy: log2 of the larger of the two Jacobian column lengths, by central differences.
double IdealLod(const View& view, const InputMapping& mapping, double x, double y, const PixelTexel& centre) {
    constexpr double h = 1.0 / 64.0;
    double length[2] = {0, 0};
    for (int axis = 0; axis < 2; ++axis) {
        const double dx = axis == 0 ? h : 0, dy = axis == 0 ? 0 : h;
        const PixelTexel plus = LookUp(view, mapping, x + dx, y + dy);
        const PixelTexel minus = LookUp(view, mapping, x - dx, y - dy);
        double du, dv;
        if (plus.valid && minus.valid) {
            du = DeltaU(plus.u, minus.u, mapping) / (2 * h);
            dv = (plus.v - minus.v) / (2 * h);
        } else if (plus.valid) {  // the lens rim: one-sided
            du = DeltaU(plus.u, centre.u, mapping) / h;
            dv = (plus.v - centre.v) / h;
        } else if (minus.valid) {
            du = DeltaU(centre.u, minus.u, mapping) / h;
            dv = (centre.v - minus.v) / h;
        } else {
            continue;
        }
        length[axis] = std::sqrt(du * du + dv * dv);
    }
    const double rho = std::max(length[0], length[1]);
    return rho > 0 ? dmath::Log2(rho) : -1e300;
}

}  // namespace

int QuantizedLod(double dudx, double dvdx, double dudy, double dvdy) {
    const double rhoX2 = dudx * dudx + dvdx * dvdx;
    const double rhoY2 = dudy * dudy + dvdy * dvdy;
    const double rho2 = std::max(rhoX2, rhoY2);
    if (!(rho2 > 0)) return INT_MIN / 2;
    const double lambda = 0.5 * dmath::Log2(rho2);
    const double scaled = std::floor(lambda * 256.0 + 0.5);
    return static_cast<int>(std::clamp(scaled, double(INT_MIN / 2), double(INT_MAX / 2)));
}

std::array<double, 4> SampleBilinear(const LevelTexels& source, int level, double u0, double v0, bool wrapU) {
    const int w = source.Width(level), h = source.Height(level);
    const double ul = u0 * (double(w) / double(source.Width(0)));
    const double vl = v0 * (double(h) / double(source.Height(0)));
    const double x = ul - 0.5, y = vl - 0.5;
    const double fx = std::floor(x), fy = std::floor(y);
    const double ax = x - fx, ay = y - fy;
    // Clamp the float index before converting: a wild coordinate must not overflow int.
    const int i0 = static_cast<int>(std::clamp(fx, -2.0, double(w) + 1.0));
    const int j0 = static_cast<int>(std::clamp(fy, -2.0, double(h) + 1.0));
    int xs[2], ys[2];
    for (int k = 0; k < 2; ++k) {
        xs[k] = wrapU ? WrapIndex(i0 + k, w) : std::clamp(i0 + k, 0, w - 1);
        ys[k] = std::clamp(j0 + k, 0, h - 1);
    }
    const float* texels[4];
    source.Footprint(level, xs[0], xs[1], ys[0], ys[1], texels);
    const double wx[2] = {1.0 - ax, ax}, wy[2] = {1.0 - ay, ay};
    std::array<double, 4> result = {0, 0, 0, 0};
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            const float* p = texels[2 * j + i];
            const double wgt = wy[j] * wx[i];
            for (int c = 0; c < 4; ++c) result[c] += wgt * p[c];
        }
    }
    return result;
}

std::array<double, 4> SampleBilinear(const MipChain& source, int level, double u0, double v0, bool wrapU) {
    return SampleBilinear(MipChainTexels(source), level, u0, v0, wrapU);
}

std::array<double, 4> SampleTrilinear(const LevelTexels& source, double lod, double u0, double v0, bool wrapU) {
    const int q = source.LevelCount() - 1;
    const double d = std::clamp(lod, 0.0, double(q));
    const int hi = static_cast<int>(std::floor(d));
    const double delta = d - hi;
    std::array<double, 4> result = SampleBilinear(source, hi, u0, v0, wrapU);
    if (delta > 0 && hi < q) {
        const std::array<double, 4> coarse = SampleBilinear(source, hi + 1, u0, v0, wrapU);
        for (int c = 0; c < 4; ++c) result[c] = (1.0 - delta) * result[c] + delta * coarse[c];
    }
    return result;
}

std::array<double, 4> SampleTrilinear(const MipChain& source, double lod, double u0, double v0, bool wrapU) {
    return SampleTrilinear(MipChainTexels(source), lod, u0, v0, wrapU);
}

ImageRGBA RenderExact(const MipChain& source, const InputMapping& mapping, const View& view,
                      const ExactOptions& options) {
    return RenderExact(MipChainTexels(source), mapping, view, options);
}

ImageRGBA RenderExact(const LevelTexels& source, const InputMapping& mapping, const View& view,
                      const ExactOptions& options) {
    ImageRGBA out(view.width, view.height);
    const bool wrapU = mapping.WrapU();
    const int q = source.LevelCount() - 1;

    auto shade = [&](int x, int y, const PixelTexel& t, double lod) {
        float* p = out.Pixel(x, y);
        if (!t.inside) {
            p[0] = options.background[0];
            p[1] = options.background[1];
            p[2] = options.background[2];
            p[3] = 0.0f;
            return;
        }
        std::array<double, 4> c;
        if (options.trilinear) {
            c = SampleTrilinear(source, lod, t.u, t.v, wrapU);
        } else {
            // Nearest level: floor(d + 0.5), the Vulkan "alternative" rounding (RASTER_RULES R12).
            const int level = static_cast<int>(std::floor(std::clamp(lod, 0.0, double(q)) + 0.5));
            c = SampleBilinear(source, level, t.u, t.v, wrapU);
        }
        for (int k = 0; k < 4; ++k) p[k] = static_cast<float>(c[k]);
    };

    // One task per pair of rows (a row of 2x2 quads), so the Gpu policy sees whole quads.
    auto renderQuadRow = [&](int qy) {
        const int y0 = 2 * qy;
        const int rows = std::min(2, view.height - y0);
        for (int x0 = 0; x0 < view.width; x0 += 2) {
            const int cols = std::min(2, view.width - x0);
            PixelTexel t[4];  // P0 P1 / P2 P3; helper pixels beyond the frame are evaluated too
            for (int k = 0; k < 4; ++k) {
                t[k] = LookUp(view, mapping, x0 + (k & 1) + 0.5, y0 + (k >> 1) + 0.5);
            }
            if (options.footprint == FootprintPolicy::Gpu) {
                // Coarse derivatives from P0 (R10), falling back to the other row or column of
                // the quad where the lens shows no ray at P0's neighbours.
                double dudx = 0, dvdx = 0, dudy = 0, dvdy = 0;
                bool haveX = false, haveY = false;
                if (t[0].valid && t[1].valid) {
                    dudx = DeltaU(t[1].u, t[0].u, mapping), dvdx = t[1].v - t[0].v, haveX = true;
                } else if (t[2].valid && t[3].valid) {
                    dudx = DeltaU(t[3].u, t[2].u, mapping), dvdx = t[3].v - t[2].v, haveX = true;
                }
                if (t[0].valid && t[2].valid) {
                    dudy = DeltaU(t[2].u, t[0].u, mapping), dvdy = t[2].v - t[0].v, haveY = true;
                } else if (t[1].valid && t[3].valid) {
                    dudy = DeltaU(t[3].u, t[1].u, mapping), dvdy = t[3].v - t[1].v, haveY = true;
                }
                for (int k = 0; k < 4; ++k) {
                    const int x = x0 + (k & 1), y = y0 + (k >> 1);
                    if ((k & 1) >= cols || (k >> 1) >= rows) continue;
                    double lod;
                    if (haveX || haveY) {
                        lod = QuantizedLod(dudx, dvdx, dudy, dvdy) / 256.0;
                    } else {
                        lod = t[k].inside ? IdealLod(view, mapping, x + 0.5, y + 0.5, t[k]) : 0.0;
                    }
                    shade(x, y, t[k], lod);
                }
            } else {
                for (int k = 0; k < 4; ++k) {
                    const int x = x0 + (k & 1), y = y0 + (k >> 1);
                    if ((k & 1) >= cols || (k >> 1) >= rows) continue;
                    const double lod = t[k].inside ? IdealLod(view, mapping, x + 0.5, y + 0.5, t[k]) : 0.0;
                    shade(x, y, t[k], lod);
                }
            }
        }
    };

    const int quadRows = (view.height + 1) / 2;
    auto run = [&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, quadRows, 4), [&](const tbb::blocked_range<int>& r) {
            ScopedFpEnvironment fp;
            for (int qy = r.begin(); qy < r.end(); ++qy) renderQuadRow(qy);
        });
    };
    ScopedFpEnvironment fp;
    RunWithThreads(options.threads, run);
    return out;
}

ImageRGBA RenderExactComplete(TileCache& cache, const InputMapping& mapping, const View& view,
                              const ExactOptions& options, size_t* fallbacks) {
    return RenderCompleteFrame(
        cache, [&](const LevelTexels& texels, ImageRGBA& out) { out = RenderExact(texels, mapping, view, options); },
        fallbacks);
}

ProgressiveFrame RenderExactProgressive(TileCache& cache, const InputMapping& mapping, const View& view,
                                        const ExactOptions& options) {
    return RenderProgressiveFrame(
        cache, mapping,
        [&](const LevelTexels& texels, ImageRGBA& out) { out = RenderExact(texels, mapping, view, options); });
}

}  // namespace softcam::raster
