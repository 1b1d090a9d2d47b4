#pragma once
// A set of 64-bit voxel keys with a byte of flags each, open addressing with linear probing.
// A scan touches tens of thousands of voxels (its returns, and every voxel its rays cross), which
// std::unordered_set allocates one node each for, and hashes into a table of pointers: on KITTI
// the OctoMap's casting spent a quarter of its time there. Here a key and its flags are two
// array slots, the table doubles at half full, and clear() keeps the arrays, so that a table kept
// from one scan to the next allocates nothing.
//
//   KeyFlags keys;
//   if (!(keys.set(key, kHit) & kHit)) ...;   // first hit of that voxel
//   keys.forEach([](uint64_t key, uint8_t flags) { ... });
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace gcslam {

class KeyFlags {
 public:
  /// The one key the table cannot hold (it marks an empty slot).
  static constexpr uint64_t kEmpty = ~uint64_t(0);

  /// Empties the table, keeping its arrays; ready for `n` keys without growing.
  void clear(size_t n = 0) {
    size_t want = keys_.empty() ? 16 : keys_.size();
    while (want < 2 * n) want *= 2;
    if (want != keys_.size()) {
      keys_.assign(want, kEmpty);
      flags_.assign(want, 0);
      setShift(want);
    } else if (size_ > 0) {
      std::fill(keys_.begin(), keys_.end(), kEmpty);
    }
    size_ = 0;
  }

  /// ORs `flags` into `key`'s (a new key starts at 0) and returns the flags it had before:
  /// 0 for a key not in the table until now. `key` must not be kEmpty.
  uint8_t set(uint64_t key, uint8_t flags) {
    if (2 * (size_ + 1) > keys_.size()) grow();
    for (size_t at = slot(key);; at = (at + 1) & (keys_.size() - 1)) {
      if (keys_[at] == key) {
        const uint8_t before = flags_[at];
        flags_[at] = static_cast<uint8_t>(before | flags);
        return before;
      }
      if (keys_[at] == kEmpty) {
        keys_[at] = key;
        flags_[at] = flags;
        ++size_;
        return 0;
      }
    }
  }

  /// The flags of `key`; 0 if it is not in the table.
  uint8_t get(uint64_t key) const {
    if (keys_.empty()) return 0;
    for (size_t at = slot(key);; at = (at + 1) & (keys_.size() - 1)) {
      if (keys_[at] == key) return flags_[at];
      if (keys_[at] == kEmpty) return 0;
    }
  }

  size_t size() const { return size_; }

  /// f(key, flags) for every key, in the table's order (not the order of insertion).
  template <class F>
  void forEach(F&& f) const {
    for (size_t i = 0; i < keys_.size(); ++i)
      if (keys_[i] != kEmpty) f(keys_[i], flags_[i]);
  }

 private:
  size_t slot(uint64_t key) const { return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_); }

  void setShift(size_t slots) {
    shift_ = 64;
    for (size_t s = slots; s > 1; s >>= 1) --shift_;
  }

  void grow() {
    std::vector<uint64_t> keys(keys_.empty() ? 16 : 2 * keys_.size(), kEmpty);
    std::vector<uint8_t> flags(keys.size(), 0);
    keys.swap(keys_), flags.swap(flags_);
    setShift(keys_.size());
    for (size_t i = 0; i < keys.size(); ++i) {
      if (keys[i] == kEmpty) continue;
      size_t at = slot(keys[i]);
      while (keys_[at] != kEmpty) at = (at + 1) & (keys_.size() - 1);
      keys_[at] = keys[i], flags_[at] = flags[i];
    }
  }

  std::vector<uint64_t> keys_;
  std::vector<uint8_t> flags_;
  size_t size_ = 0;
  unsigned shift_ = 64;
};

}  // namespace gcslam
