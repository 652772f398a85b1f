// A small open-addressing hash map from uint64 keys, for the proxy mesh's per-frame indices
// (lattice points, cells): one allocation per table instead of one per node, linear probing over
// power-of-two capacities. Lookups only; it is never iterated, so its layout cannot leak into
// any output (D1). Private to raster/.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/check.h"

namespace softcam::raster {

template <class Value>
class FlatHashMap {
public:
    /// No key may equal this.
    static constexpr uint64_t kEmpty = ~uint64_t{0};

    explicit FlatHashMap(size_t expected = 1024) { Rehash(CapacityFor(expected)); }

    /// Inserts (key, value) unless the key is present; returns the stored value and whether it
    /// was inserted.
    std::pair<Value*, bool> TryEmplace(uint64_t key, const Value& value) {
        SOFTCAM_CHECK(key != kEmpty);
        if (2 * (size_ + 1) > keys_.size()) Rehash(2 * keys_.size());
        size_t slot = Slot(key);
        while (keys_[slot] != kEmpty) {
            if (keys_[slot] == key) return {&values_[slot], false};
            slot = (slot + 1) & mask_;
        }
        keys_[slot] = key;
        values_[slot] = value;
        ++size_;
        return {&values_[slot], true};
    }
    const Value* Find(uint64_t key) const {
        for (size_t slot = Slot(key); keys_[slot] != kEmpty; slot = (slot + 1) & mask_)
            if (keys_[slot] == key) return &values_[slot];
        return nullptr;
    }
    bool Contains(uint64_t key) const { return Find(key) != nullptr; }
    size_t Size() const { return size_; }

private:
    static size_t CapacityFor(size_t n) {
        size_t c = 16;
        while (c < 2 * n) c *= 2;
        return c;
    }
    // Fibonacci hashing: the top bits of key * 2^64 / phi.
    size_t Slot(uint64_t key) const { return size_t((key * 0x9E3779B97F4A7C15ull) >> shift_); }

    void Rehash(size_t capacity) {
        std::vector<uint64_t> keys(capacity, kEmpty);
        std::vector<Value> values(capacity);
        keys.swap(keys_);
        values.swap(values_);
        mask_ = capacity - 1;
        shift_ = 64;
        for (size_t c = capacity; c > 1; c /= 2) --shift_;
        size_ = 0;
        for (size_t k = 0; k < keys.size(); ++k)
            if (keys[k] != kEmpty) TryEmplace(keys[k], values[k]);
    }

    std::vector<uint64_t> keys_;
    std::vector<Value> values_;
    size_t size_ = 0, mask_ = 0;
    int shift_ = 64;
};

/// A set of uint64 keys (kEmpty excluded).
class FlatHashSet {
public:
    explicit FlatHashSet(size_t expected = 1024) : map_(expected) {}
    void Insert(uint64_t key) { map_.TryEmplace(key, 1); }
    bool Contains(uint64_t key) const { return map_.Contains(key); }

private:
    FlatHashMap<uint8_t> map_;
};

}  // namespace softcam::raster
