#include "raster/residency.h"

#include <algorithm>
#include <optional>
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
    ImageRGBA frame;
    render(recorder, frame);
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
    render(texels, frame);  // the recording's frame memory, reused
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
        if (cache.IsRetrying(key)) ++set.retrying;
    }
    // What stands in for absent tiles (failed ones too): their resident ancestors. Missing
    // ancestors are wanted coarsest first, so that something close arrives soonest.
    for (const TileKey& a : AncestorsOf(info, absent)) {
        if (set.tiles.count(a)) continue;
        if (std::shared_ptr<const ImageRGBA> tile = cache.Find(a)) {
            set.tiles.emplace(a, std::move(tile));
        } else if (!cache.HasFailed(a)) {
            set.missingAncestors.push_back(a);
        } else if (cache.IsRetrying(a)) {
            ++set.retrying;
        }
    }
    std::stable_sort(set.missingAncestors.begin(), set.missingAncestors.end(),
                     [](const TileKey& x, const TileKey& y) { return x.level > y.level; });
    return set;
}

ProgressiveFrame RenderProgressiveFrame(TileCache& cache, const InputMapping& mapping,
                                        const TexelFrameRenderer& render) {
    ProgressiveFrame frame;
    RenderProgressiveFrameInto(cache, mapping, render, frame);
    frame.recording = ImageRGBA();
    return frame;
}

namespace {

/// The tile and its eight neighbours at its level, the ring wrapping across the 360-degree seam
/// of full panoramas (keys outside the level are passed too: `f` checks).
template <class F>
void ForEachInRing(const PyramidInfo& info, const InputMapping& mapping, const TileKey& key, const F& f) {
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            TileKey n{key.level, key.x + dx, key.y + dy};
            if (mapping.WrapU()) n.x = (n.x + info.TilesX(n.level)) % info.TilesX(n.level);
            f(n);
        }
    }
}

/// Where the next frame's tiles probably are, from this frame's: the tiles themselves, the ring
/// around them (a pan), their children one level finer (a zoom in) and their parents (a zoom
/// out). Deduplicated, in no particular order; `seen` receives them too.
std::vector<TileKey> PredictTiles(const PyramidInfo& info, const InputMapping& mapping,
                                  const std::vector<TileKey>& touched, std::unordered_set<TileKey, TileKeyHash>& seen) {
    std::vector<TileKey> predicted;
    auto add = [&](const TileKey& k) {
        if (info.Contains(k) && seen.insert(k).second) predicted.push_back(k);
    };
    for (const TileKey& key : touched) {
        ForEachInRing(info, mapping, key, add);
        if (key.level > 0) {
            for (const TileKey& c : info.CoveringTiles(key, key.level - 1)) add(c);
        }
        if (key.level + 1 < info.LevelCount()) {
            for (const TileKey& p : info.CoveringTiles(key, key.level + 1)) add(p);
        }
    }
    return predicted;
}

}  // namespace

void RenderProgressiveFrameInto(TileCache& cache, const InputMapping& mapping, const TexelFrameRenderer& render,
                                ProgressiveFrame& result) {
    const PyramidInfo& info = cache.Info();
    TileRecorder recorder(info);
    std::vector<TileKey> touched;
    std::optional<ResidentSet> needed;
    bool drawn = false;
    bool behind = false;  // drawn, but tiles arrived during the pass that it could not use
    if (!result.touched.empty()) {
        // One pass, where the last frame's tiles predict this one's: draw from what of the
        // prediction is resident (and its ancestors) while recording what the frame touches.
        std::unordered_set<TileKey, TileKeyHash> predictedKeys;
        ResidentSet predicted = GatherResident(cache, PredictTiles(info, mapping, result.touched, predictedKeys));
        const TileSetTexels texels(info, predicted.tiles);
        render(RecordingTileTexels(texels, recorder), result.image);
        touched = recorder.Touched();
        needed = GatherResident(cache, touched);
        // The frame is the one a recording pass would have drawn when the prediction held every
        // tile that is resident and needed (touched tiles, and ancestors standing in for absent
        // ones). It is also the one a recording pass would have drawn from the tiles resident
        // when the prediction was gathered when it predicted every tile the frame touched (each
        // was looked up then, and an absent one's resident ancestors came with it): tiles that
        // arrived during the pass (the loaders decode beside the rendering) are then needed and
        // resident but were not used. Such a frame stands, one frame behind them, and is not
        // complete, so that the next one draws them: drawing it again at once doubled the frame's
        // time exactly while the most tiles stream in (a zoom). Otherwise (a jump, a zoom beyond
        // the prediction) it is drawn again from exactly the needed set.
        const bool current = std::all_of(needed->tiles.begin(), needed->tiles.end(),
                                         [&](const auto& entry) { return predicted.tiles.count(entry.first) != 0; });
        behind = !current && std::all_of(touched.begin(), touched.end(),
                                          [&](const TileKey& key) { return predictedKeys.count(key) != 0; });
        drawn = current || behind;
        if (drawn) result.fallbacks = texels.FallbackCount();
        ++(drawn ? result.predictedFrames : result.redrawnFrames);
    } else {
        // No earlier frame: a recording pass (cheap: no texel is read) learns the tiles first.
        render(recorder, result.recording);
        touched = recorder.Touched();
        needed = GatherResident(cache, touched);
    }
    ResidentSet& set = *needed;
    const std::vector<TileKey>& missing = set.missing;

    // Priority (issue 3): missing ancestors, then the visible tiles, then what the caller also
    // wants (the metering's), then a ring of prefetch around the visible ones at the same levels
    // (where a pan goes next).
    std::vector<TileKey> wanted = set.missingAncestors;
    wanted.insert(wanted.end(), missing.begin(), missing.end());
    std::unordered_set<TileKey, TileKeyHash> visible(touched.begin(), touched.end());
    for (const TileKey& key : result.alsoWanted) {
        if (info.Contains(key) && visible.insert(key).second) wanted.push_back(key);
    }
    for (const TileKey& key : touched) {
        ForEachInRing(info, mapping, key, [&](const TileKey& n) {
            if (info.Contains(n) && visible.insert(n).second) wanted.push_back(n);
        });
    }
    cache.Request(wanted);

    result.tilesTouched = touched.size();
    result.tilesMissing = missing.size();
    result.tilesRetrying = set.retrying;
    // Done when nothing is missing: neither a touched tile nor an ancestor standing in for a
    // failed one.
    result.complete = missing.empty() && set.missingAncestors.empty() && !behind;
    if (!drawn) {
        const TileSetTexels texels(info, std::move(set.tiles));
        render(texels, result.image);
        result.fallbacks = texels.FallbackCount();
    }
    result.touched = std::move(touched);
}

}  // namespace softcam::raster
