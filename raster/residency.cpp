#include "raster/residency.h"

#include <algorithm>
#include <unordered_set>
#include <vector>

namespace softcam::raster {

namespace {

/// The tiles of every coarser level that cover `keys`, finest level first, without repeats.
std::vector<TileKey> AncestorsOf(const PyramidInfo& info, const std::vector<TileKey>& keys) {
    std::vector<TileKey> ancestors;
    std::unordered_set<TileKey, TileKeyHash> seen(keys.begin(), keys.end());
    for (const TileKey& key : keys) {
        for (int l = key.level + 1; l < info.LevelCount(); ++l) {
            for (const TileKey& a : info.CoveringTiles(key, l)) {
                if (seen.insert(a).second) ancestors.push_back(a);
            }
        }
    }
    return ancestors;
}

}  // namespace

ImageRGBA RenderCompleteFrame(TileCache& cache, const TexelFrameRenderer& render, size_t* fallbacks) {
    const PyramidInfo& info = cache.Info();
    TileRecorder recorder(info);
    render(recorder);
    const std::vector<TileKey> keys = recorder.Touched();
    const std::vector<std::shared_ptr<const ImageRGBA>> tiles = cache.LoadNow(keys);
    TileSetTexels::TileMap map;
    std::vector<TileKey> failed;
    for (size_t i = 0; i < keys.size(); ++i) {
        map.emplace(keys[i], tiles[i]);
        if (!tiles[i]) failed.push_back(keys[i]);
    }
    // Failed tiles fall back to coarser levels: make their ancestors part of the set too.
    const std::vector<TileKey> ancestors = AncestorsOf(info, failed);
    if (!ancestors.empty()) {
        const auto loaded = cache.LoadNow(ancestors);
        for (size_t i = 0; i < ancestors.size(); ++i) map.emplace(ancestors[i], loaded[i]);
    }
    const TileSetTexels texels(info, std::move(map));
    ImageRGBA frame = render(texels);
    if (fallbacks) *fallbacks = texels.FallbackCount();
    return frame;
}

ResidentSet GatherResident(TileCache& cache, const std::vector<TileKey>& touched) {
    const PyramidInfo& info = cache.Info();
    ResidentSet set;
    std::vector<TileKey> absent;
    for (const TileKey& key : touched) {
        if (std::shared_ptr<const ImageRGBA> tile = cache.Find(key)) {
            set.tiles.emplace(key, std::move(tile));
            continue;
        }
        absent.push_back(key);
        if (!cache.HasFailed(key)) set.missing.push_back(key);
    }
    // What stands in for absent tiles (failed ones too): their resident ancestors. Missing
    // ancestors are wanted coarsest first, so that something close arrives soonest.
    for (const TileKey& a : AncestorsOf(info, absent)) {
        if (set.tiles.count(a)) continue;
        if (std::shared_ptr<const ImageRGBA> tile = cache.Find(a)) {
            set.tiles.emplace(a, std::move(tile));
        } else if (!cache.HasFailed(a)) {
            set.missingAncestors.push_back(a);
        }
    }
    std::stable_sort(set.missingAncestors.begin(), set.missingAncestors.end(),
                     [](const TileKey& x, const TileKey& y) { return x.level > y.level; });
    return set;
}

ProgressiveFrame RenderProgressiveFrame(TileCache& cache, const InputMapping& mapping,
                                        const TexelFrameRenderer& render) {
    const PyramidInfo& info = cache.Info();
    TileRecorder recorder(info);
    render(recorder);
    const std::vector<TileKey> touched = recorder.Touched();

    ProgressiveFrame result;
    result.tilesTouched = touched.size();
    ResidentSet set = GatherResident(cache, touched);
    const std::vector<TileKey>& missing = set.missing;

    // Priority (issue 3): missing ancestors, then the visible tiles, then a ring of prefetch
    // around the visible ones at the same levels (where a pan goes next).
    std::vector<TileKey> wanted = set.missingAncestors;
    wanted.insert(wanted.end(), missing.begin(), missing.end());
    std::unordered_set<TileKey, TileKeyHash> visible(touched.begin(), touched.end());
    for (const TileKey& key : touched) {
        for (int dy = -1; dy <= 1; ++dy) {
            for (int dx = -1; dx <= 1; ++dx) {
                TileKey n{key.level, key.x + dx, key.y + dy};
                // The ring wraps across the 360-degree seam of full panoramas.
                if (mapping.WrapU()) n.x = (n.x + info.TilesX(n.level)) % info.TilesX(n.level);
                if (info.Contains(n) && visible.insert(n).second) wanted.push_back(n);
            }
        }
    }
    cache.Request(wanted);

    result.tilesMissing = missing.size();
    // Done when nothing is missing: neither a touched tile nor an ancestor standing in for a
    // failed one.
    result.complete = missing.empty() && set.missingAncestors.empty();
    const TileSetTexels texels(info, std::move(set.tiles));
    result.image = render(texels);
    result.fallbacks = texels.FallbackCount();
    return result;
}

}  // namespace softcam::raster
