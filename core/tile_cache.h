// A thread-safe, memory-budgeted tile cache with asynchronous loading (issue 3; D1, D23).
//
//  - Budget: decoded tiles are counted in bytes against `budgetBytes`; least recently used tiles
//    are evicted when a load would exceed it. The coarsest levels (at most 1/8 of the budget) are
//    pinned: once loaded they are never evicted, so there is always something to draw.
//  - Tiles in use (a frame holds their shared_ptr) are never freed under it; the budget may be
//    exceeded by exactly the tiles that frames hold.
//  - Asynchronous loading runs in the cache's own oneTBB task_arena with bounded concurrency
//    (D23), ordered by need: Request() replaces the queue of wanted tiles, first = most needed;
//    tiles no longer wanted are dropped from the queue (those already decoding finish). The
//    source sees the same order (TileSource::Prefetch), so a remote one fetches ahead in
//    parallel and cancels what fell out of the queue; LoadNow hands it its whole list.
//  - Complete mode (D1): LoadNow() loads a frame's working set before it renders, so output does
//    not depend on timing.
//  - A tile that fails to decode is logged once, remembered as failed, and never retried; its
//    region renders from coarser data. A transient failure (TransientIoError: a web server down)
//    is logged once too, but the tile is asked for again when a frame wants it after a wait of
//    1 s, doubling to 30 s; meanwhile HasFailed is true for it and frames draw coarser data.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/image.h"
#include "core/tile_source.h"

namespace softcam {

struct TileCacheStats {
    uint64_t hits = 0;           ///< Find() calls that found the tile resident
    uint64_t misses = 0;         ///< Find() calls that did not
    uint64_t loads = 0;          ///< tiles decoded
    uint64_t failures = 0;       ///< tiles that failed to decode (for good)
    uint64_t transientFailures = 0;  ///< failed attempts that will be retried (TransientIoError)
    uint64_t evictions = 0;      ///< tiles evicted to stay within the budget
    uint64_t bytesResident = 0;  ///< decoded bytes held by the cache now
    uint64_t bytesPinned = 0;    ///< of which pinned (coarsest levels)
    uint64_t bytesBudget = 0;
    uint64_t peakBytesResident = 0;
    double loadSeconds = 0;      ///< total decode time, summed over loader threads
    size_t queued = 0;           ///< wanted tiles waiting for a loader
    size_t inFlight = 0;         ///< tiles being decoded now
};

class TileCache {
public:
    struct Options {
        uint64_t budgetBytes = DefaultBudgetBytes();
        int loaderThreads = 2;  ///< concurrency of the loader arena
    };
    /// A quarter of physical memory, between 256 MiB and 4 GiB.
    static uint64_t DefaultBudgetBytes();

    TileCache(std::shared_ptr<const TileSource> source, Options options);
    explicit TileCache(std::shared_ptr<const TileSource> source) : TileCache(std::move(source), Options{}) {}
    /// Drops the queue and waits for tiles being decoded.
    ~TileCache();
    TileCache(const TileCache&) = delete;
    TileCache& operator=(const TileCache&) = delete;

    const PyramidInfo& Info() const;
    const TileSource& Source() const;

    /// The tile if resident (refreshing its LRU position), else nullptr. Never waits for I/O.
    std::shared_ptr<const ImageRGBA> Find(const TileKey& key);
    /// Asynchronous: replaces the queue of wanted tiles (priority order, first = most needed).
    void Request(const std::vector<TileKey>& wanted);
    /// Complete mode: loads every key now, in parallel on the loader arena, and returns their
    /// tiles in the same order (nullptr where the tile failed). Keys outside the pyramid throw
    /// std::out_of_range (a bug in the caller).
    std::vector<std::shared_ptr<const ImageRGBA>> LoadNow(const std::vector<TileKey>& keys);
    bool HasFailed(const TileKey& key) const;
    /// The tile failed transiently and will be asked for again (HasFailed only while its wait
    /// runs): a frame drawn without it is complete for now, not for good.
    bool IsRetrying(const TileKey& key) const;
    /// Blocks until the queue is empty and nothing is in flight (tests, benchmarks).
    void WaitIdle();

    TileCacheStats Stats() const;

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace softcam
