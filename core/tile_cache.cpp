#include "core/tile_cache.h"

#include "core/error.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <list>
#include <mutex>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

namespace softcam {

namespace {
// A transiently failed tile is asked for again after 1 s, then 2, 4, ... up to 30 s.
constexpr double kFirstRetryWait = 1.0, kMaxRetryWait = 30.0;
}  // namespace

uint64_t TileCache::DefaultBudgetBytes() {
    const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGESIZE);
    const uint64_t physical = pages > 0 && pageSize > 0 ? uint64_t(pages) * uint64_t(pageSize) : uint64_t{4} << 30;
    return std::clamp<uint64_t>(physical / 4, uint64_t{256} << 20, uint64_t{4} << 30);
}

struct TileCache::State {
    struct Entry {
        std::shared_ptr<const ImageRGBA> tile;
        std::list<TileKey>::iterator lru;  // valid when !pinned
        bool pinned = false;
        size_t bytes = 0;
    };

    std::shared_ptr<const TileSource> source;
    Options options;
    int pinFromLevel = 0;

    mutable std::mutex mutex;
    std::condition_variable changed;  // a load finished, or the workers went idle
    std::unordered_map<TileKey, Entry, TileKeyHash> resident;
    std::list<TileKey> lru;  // most recently used first; unpinned tiles only
    std::unordered_set<TileKey, TileKeyHash> failed, inFlight, queuedSet;
    // Tiles whose source failed transiently (TransientIoError: a server down): not before
    // `retryAt`, then asked for again; the wait doubles with each failure up to kMaxRetryWait.
    struct Retry {
        std::chrono::steady_clock::time_point retryAt;
        double waitSeconds = 0;
    };
    std::unordered_map<TileKey, Retry, TileKeyHash> retries;
    std::deque<TileKey> queue;
    int activeWorkers = 0;
    bool stopping = false;
    TileCacheStats stats;
    std::unique_ptr<tbb::task_arena> arena;

    // Decodes one tile (the caller has put it in inFlight) and makes it resident.
    std::shared_ptr<const ImageRGBA> Load(const TileKey& key) {
        const auto start = std::chrono::steady_clock::now();
        std::shared_ptr<const ImageRGBA> tile;
        std::string error;
        bool transient = false;
        try {
            // An evicted tile's storage goes back to the pool the sources draw from.
            tile = std::shared_ptr<ImageRGBA>(new ImageRGBA(source->ReadTile(key)), [](ImageRGBA* t) {
                ImageStoragePool::ForTiles().Recycle(std::move(*t));
                delete t;
            });
        } catch (const TransientIoError& e) {
            error = e.what();
            transient = true;
        } catch (const std::exception& e) {
            error = e.what();
        }
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::lock_guard<std::mutex> lock(mutex);
        inFlight.erase(key);
        stats.loadSeconds += seconds;
        if (!tile && stopping) {
            // Closing: the source stopped its reads (TileSource::Close). Nothing to say.
        } else if (!tile && transient) {
            Retry& r = retries[key];
            const bool first = r.waitSeconds == 0;
            r.waitSeconds = first ? kFirstRetryWait : std::min(2 * r.waitSeconds, kMaxRetryWait);
            r.retryAt = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                              std::chrono::duration<double>(r.waitSeconds));
            ++stats.transientFailures;
            // Logged once per tile: the retries are quiet until the tile loads.
            if (first) {
                std::fprintf(stderr, "softcam: warning: %s; that region renders from coarser data until it loads\n",
                             error.c_str());
            }
        } else if (!tile) {
            failed.insert(key);
            ++stats.failures;
            // Logged once: a failed tile is never retried.
            std::fprintf(stderr, "softcam: warning: %s; that region renders from coarser data\n", error.c_str());
        } else {
            ++stats.loads;
            retries.erase(key);
            Insert(key, tile);
        }
        changed.notify_all();
        return tile;
    }

    void Insert(const TileKey& key, const std::shared_ptr<const ImageRGBA>& tile) {
        Entry entry;
        entry.tile = tile;
        entry.bytes = tile->PixelCount() * 4 * sizeof(float);
        entry.pinned = key.level >= pinFromLevel;
        if (!entry.pinned) {
            lru.push_front(key);
            entry.lru = lru.begin();
        } else {
            stats.bytesPinned += entry.bytes;
        }
        stats.bytesResident += entry.bytes;
        resident.emplace(key, std::move(entry));
        EvictToBudget();
        stats.peakBytesResident = std::max(stats.peakBytesResident, stats.bytesResident);
    }

    void EvictToBudget() {
        auto it = lru.end();
        while (stats.bytesResident > options.budgetBytes && it != lru.begin()) {
            --it;
            auto found = resident.find(*it);
            // A tile a frame still holds stays: freeing it would not free its memory.
            if (found->second.tile.use_count() > 1) continue;
            stats.bytesResident -= found->second.bytes;
            ++stats.evictions;
            resident.erase(found);
            it = lru.erase(it);
        }
    }

    // Whether the key waits for a retry (with the lock held).
    bool Waiting(const TileKey& key) const {
        const auto it = retries.find(key);
        return it != retries.end() && std::chrono::steady_clock::now() < it->second.retryAt;
    }

    void Pump() {  // with the lock held
        while (!stopping && activeWorkers < options.loaderThreads && !queue.empty()) {
            ++activeWorkers;
            arena->enqueue([this] { WorkerLoop(); });
        }
    }

    void WorkerLoop() {
        std::unique_lock<std::mutex> lock(mutex);
        while (!stopping && !queue.empty()) {
            const TileKey key = queue.front();
            queue.pop_front();
            queuedSet.erase(key);
            if (resident.count(key) || failed.count(key) || inFlight.count(key) || Waiting(key)) continue;
            inFlight.insert(key);
            lock.unlock();
            Load(key);
            lock.lock();
        }
        --activeWorkers;
        changed.notify_all();
    }
};

TileCache::TileCache(std::shared_ptr<const TileSource> source, Options options) : state_(std::make_unique<State>()) {
    State& s = *state_;
    s.source = std::move(source);
    s.options = options;
    s.options.loaderThreads = std::max(1, options.loaderThreads);
    s.stats.bytesBudget = options.budgetBytes;
    s.arena = std::make_unique<tbb::task_arena>(s.options.loaderThreads);
    // Pin the coarsest levels while their full size stays within an eighth of the budget.
    const PyramidInfo& info = s.source->Info();
    uint64_t pinned = 0;
    s.pinFromLevel = info.LevelCount();
    for (int l = info.LevelCount() - 1; l >= 0; --l) {
        pinned += uint64_t(info.Width(l)) * uint64_t(info.Height(l)) * 4 * sizeof(float);
        if (pinned > options.budgetBytes / 8) break;
        s.pinFromLevel = l;
    }
}

TileCache::~TileCache() {
    std::unique_lock<std::mutex> lock(state_->mutex);
    state_->stopping = true;
    state_->queue.clear();
    state_->queuedSet.clear();
    state_->source->Close();  // a loader waiting on the network returns now
    state_->changed.wait(lock, [&] { return state_->activeWorkers == 0; });
}

const PyramidInfo& TileCache::Info() const { return state_->source->Info(); }
const TileSource& TileCache::Source() const { return *state_->source; }

std::shared_ptr<const ImageRGBA> TileCache::Find(const TileKey& key) {
    std::lock_guard<std::mutex> lock(state_->mutex);
    auto it = state_->resident.find(key);
    if (it == state_->resident.end()) {
        ++state_->stats.misses;
        return nullptr;
    }
    ++state_->stats.hits;
    if (!it->second.pinned) state_->lru.splice(state_->lru.begin(), state_->lru, it->second.lru);
    return it->second.tile;
}

void TileCache::Request(const std::vector<TileKey>& wanted) {
    State& s = *state_;
    std::lock_guard<std::mutex> lock(s.mutex);
    s.queue.clear();
    s.queuedSet.clear();
    for (const TileKey& key : wanted) {
        if (!s.source->Info().Contains(key)) continue;
        if (s.resident.count(key) || s.failed.count(key) || s.inFlight.count(key) || s.queuedSet.count(key) ||
            s.Waiting(key)) {
            continue;
        }
        s.queue.push_back(key);
        s.queuedSet.insert(key);
    }
    // A remote source fetches ahead in this order: the tiles loaders hold first (so that their
    // transfers are not cancelled before the loader asks), then the queue.
    std::vector<TileKey> ahead(s.inFlight.begin(), s.inFlight.end());
    ahead.insert(ahead.end(), s.queue.begin(), s.queue.end());
    s.source->Prefetch(ahead);
    s.Pump();
}

std::vector<std::shared_ptr<const ImageRGBA>> TileCache::LoadNow(const std::vector<TileKey>& keys) {
    State& s = *state_;
    for (const TileKey& key : keys) {
        if (!s.source->Info().Contains(key)) throw std::out_of_range("TileCache::LoadNow: no " + key.ToString());
    }
    {
        // A remote source fetches them all in parallel, beyond the loader arena's concurrency.
        std::lock_guard<std::mutex> lock(s.mutex);
        // Ahead of what loaders hold and the queue, which stay listed (not cancelled).
        std::vector<TileKey> ahead;
        for (const TileKey& key : keys) {
            if (!s.resident.count(key) && !s.failed.count(key) && !s.Waiting(key)) ahead.push_back(key);
        }
        if (!ahead.empty()) {
            ahead.insert(ahead.end(), s.inFlight.begin(), s.inFlight.end());
            ahead.insert(ahead.end(), s.queue.begin(), s.queue.end());
            s.source->Prefetch(ahead);
        }
    }
    std::vector<std::shared_ptr<const ImageRGBA>> result(keys.size());
    s.arena->execute([&] {
        tbb::parallel_for(size_t{0}, keys.size(), [&](size_t i) {
            const TileKey& key = keys[i];
            std::unique_lock<std::mutex> lock(s.mutex);
            for (;;) {
                auto it = s.resident.find(key);
                if (it != s.resident.end()) {
                    if (!it->second.pinned) s.lru.splice(s.lru.begin(), s.lru, it->second.lru);
                    result[i] = it->second.tile;
                    return;
                }
                if (s.failed.count(key) || s.Waiting(key)) return;
                if (!s.inFlight.count(key)) break;
                s.changed.wait(lock);  // another thread is decoding it
            }
            s.inFlight.insert(key);
            lock.unlock();
            result[i] = s.Load(key);
        });
    });
    return result;
}

bool TileCache::HasFailed(const TileKey& key) const {
    std::lock_guard<std::mutex> lock(state_->mutex);
    return state_->failed.count(key) != 0 || state_->Waiting(key);
}

bool TileCache::IsRetrying(const TileKey& key) const {
    std::lock_guard<std::mutex> lock(state_->mutex);
    return state_->retries.count(key) != 0;
}

void TileCache::WaitIdle() {
    std::unique_lock<std::mutex> lock(state_->mutex);
    state_->changed.wait(lock, [&] { return state_->activeWorkers == 0 && state_->queue.empty(); });
}

TileCacheStats TileCache::Stats() const {
    std::lock_guard<std::mutex> lock(state_->mutex);
    TileCacheStats stats = state_->stats;
    stats.queued = state_->queue.size();
    stats.inFlight = state_->inFlight.size();
    return stats;
}

}  // namespace softcam
