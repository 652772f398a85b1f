// In-memory mip chains for plain images (DECISIONS D5): the floor chain of GPU mip semantics,
// W_{l+1} = max(1, floor(W_l / 2)), down to 1x1.
//
// Filter: each texel of level l+1 is the area average of the part of level l it covers. Level
// l+1 texel i covers level-l coordinates [i W_l / W_{l+1}, (i+1) W_l / W_{l+1}), which is two
// texels exactly when W_l is even and a little under three (with fractional end weights) when it
// is odd, so no texel of an odd-sized level is dropped. The filter is separable, in double, on
// premultiplied linear values (D7), rows in a fixed order: bit-identical for any thread count.
// Coordinates scale as u_l = u_0 W_l / W_0 in every path (D5).
#pragma once

#include <vector>

#include "core/image.h"

namespace softcam {

/// Where one output texel of the area filter reads on an input axis: `count` (1 to 3) input
/// texels from `first`, with weights summing to 1.
struct AxisFootprint {
    int first = 0;
    int count = 0;
    double weight[3] = {0, 0, 0};
};
/// The footprints of an output axis of `outputSize` texels over an input axis of `inputSize`
/// (outputSize <= inputSize < 3 outputSize): output texel i covers [i n / m, (i + 1) n / m).
std::vector<AxisFootprint> AreaFootprints(int inputSize, int outputSize);
/// Filters one output row of `fx.size()` texels from the input rows under the row footprint `fy`
/// (rows[k] is input row fy.first + k, float RGBA). The one implementation of the filter: the
/// in-memory chain and the out-of-core pyramid builder both call it, so their levels are
/// bit-identical.
void FilterRow(const float* const rows[], const AxisFootprint& fy, const std::vector<AxisFootprint>& fx,
               float* out);

class MipChain {
public:
    MipChain() = default;
    /// Builds every level from level 0 (taken over). Multithreaded (oneTBB), deterministic.
    explicit MipChain(ImageRGBA level0);

    /// A chain from given levels (tests and probes: e.g. levels of constant value l, so that a
    /// trilinear sample reads back its LOD). Throws UsageError unless the sizes are exactly the
    /// floor chain of level 0 down to 1x1.
    static MipChain FromLevels(std::vector<ImageRGBA> levels);

    int LevelCount() const { return static_cast<int>(levels_.size()); }
    const ImageRGBA& Level(int l) const { return levels_[static_cast<size_t>(l)]; }
    int Width(int l = 0) const { return levels_[static_cast<size_t>(l)].Width(); }
    int Height(int l = 0) const { return levels_[static_cast<size_t>(l)].Height(); }

    /// The same chain with every texel rounded to half float (IEEE binary16, nearest even; beyond
    /// +-65504 to +-65504 as D6 clamps at load), each level on its own: the levels a GPU samples
    /// from an RGBA16F texture (issue 7's GL path uploads exactly these).
    MipChain RoundedToHalf() const;

    /// The floor-chain size of level l for a level-0 size.
    static int LevelSize(int size0, int level);
    /// Downsamples one level to the next with the area filter above.
    static ImageRGBA Downsample(const ImageRGBA& level);

private:
    std::vector<ImageRGBA> levels_;
};

}  // namespace softcam
