#include "core/mip.h"

#include "core/error.h"

#include <algorithm>
#include <cmath>
#include <half.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace softcam {

std::vector<AxisFootprint> AreaFootprints(int n, int m) {
    std::vector<AxisFootprint> result(static_cast<size_t>(m));
    for (int i = 0; i < m; ++i) {
        // Exact rational bounds [i n / m, (i + 1) n / m) in units of 1/m.
        const long long lo = static_cast<long long>(i) * n, hi = static_cast<long long>(i + 1) * n;
        AxisFootprint& f = result[static_cast<size_t>(i)];
        f.first = static_cast<int>(lo / m);
        const int last = static_cast<int>((hi - 1) / m);
        f.count = last - f.first + 1;
        for (int k = 0; k < f.count; ++k) {
            const long long cellLo = static_cast<long long>(f.first + k) * m;
            const long long cellHi = cellLo + m;
            const long long overlap = std::min(hi, cellHi) - std::max(lo, cellLo);
            f.weight[k] = static_cast<double>(overlap) / static_cast<double>(n);
        }
    }
    return result;
}

void FilterRow(const float* const rows[], const AxisFootprint& fy, const std::vector<AxisFootprint>& fx,
               float* out) {
    const size_t w = fx.size();
    for (size_t x = 0; x < w; ++x) {
        const AxisFootprint& vx = fx[x];
        double sum[4] = {0, 0, 0, 0};
        for (int j = 0; j < fy.count; ++j) {
            const float* src = rows[j];
            for (int i = 0; i < vx.count; ++i) {
                const double wgt = fy.weight[j] * vx.weight[i];
                const float* p = src + 4 * static_cast<size_t>(vx.first + i);
                for (int c = 0; c < 4; ++c) sum[c] += wgt * p[c];
            }
        }
        for (int c = 0; c < 4; ++c) out[4 * x + c] = static_cast<float>(sum[c]);
    }
}

MipChain MipChain::FromLevels(std::vector<ImageRGBA> levels) {
    if (levels.empty()) throw UsageError("a mip chain needs at least one level");
    const int w0 = levels[0].Width(), h0 = levels[0].Height();
    int expected = 1;
    while (LevelSize(w0, expected - 1) > 1 || LevelSize(h0, expected - 1) > 1) ++expected;
    bool ok = int(levels.size()) == expected;
    for (int l = 0; ok && l < expected; ++l) {
        ok = levels[size_t(l)].Width() == LevelSize(w0, l) && levels[size_t(l)].Height() == LevelSize(h0, l);
    }
    if (!ok) {
        throw UsageError("the levels are not the floor chain of a " + std::to_string(w0) + "x" + std::to_string(h0) +
                         " level 0 (" + std::to_string(expected) + " levels, D5)");
    }
    MipChain out;
    out.levels_ = std::move(levels);
    return out;
}

MipChain MipChain::RoundedToHalf() const {
    MipChain out;
    out.levels_.reserve(levels_.size());
    for (const ImageRGBA& level : levels_) {
        ImageRGBA rounded(level.Width(), level.Height());
        tbb::parallel_for(tbb::blocked_range<int>(0, level.Height(), 16), [&](const tbb::blocked_range<int>& rows) {
            for (int y = rows.begin(); y < rows.end(); ++y) {
                const float* in = level.Row(y);
                float* o = rounded.Row(y);
                for (size_t k = 0; k < size_t(level.Width()) * 4; ++k) {
                    o[k] = float(Imath::half(std::clamp(in[k], -65504.0f, 65504.0f)));
                }
            }
        });
        out.levels_.push_back(std::move(rounded));
    }
    return out;
}

int MipChain::LevelSize(int size0, int level) { return std::max(1, size0 >> level); }

ImageRGBA MipChain::Downsample(const ImageRGBA& in) {
    const int w = std::max(1, in.Width() / 2), h = std::max(1, in.Height() / 2);
    const std::vector<AxisFootprint> fx = AreaFootprints(in.Width(), w);
    const std::vector<AxisFootprint> fy = AreaFootprints(in.Height(), h);
    ImageRGBA out(w, h);
    tbb::parallel_for(0, h, [&](int y) {
        const AxisFootprint& vy = fy[static_cast<size_t>(y)];
        const float* rows[3] = {nullptr, nullptr, nullptr};
        for (int j = 0; j < vy.count; ++j) rows[j] = in.Row(vy.first + j);
        FilterRow(rows, vy, fx, out.Row(y));
    });
    return out;
}

MipChain::MipChain(ImageRGBA level0) {
    levels_.push_back(std::move(level0));
    while (levels_.back().Width() > 1 || levels_.back().Height() > 1) {
        levels_.push_back(Downsample(levels_.back()));
    }
}

}  // namespace softcam
