// KeyFlags: the voxel-key table of the OctoMap's casting and the elevation estimator's ground,
// against std::unordered_map, through growth and clears.
#include <gtest/gtest.h>

#include <random>
#include <unordered_map>

#include "gcslam/common/key_flags.hpp"

using gcslam::KeyFlags;

TEST(KeyFlags, HoldsWhatAMapHoldsThroughGrowthAndClears) {
  std::mt19937_64 rng(3);
  KeyFlags table;
  for (int round = 0; round < 4; ++round) {
    // Rounds of different sizes: the table grows, then is cleared with its arrays kept.
    table.clear(round == 2 ? 50000 : 0);
    std::unordered_map<uint64_t, uint8_t> truth;
    const size_t n = round == 1 ? 100 : 40000;
    for (size_t i = 0; i < 4 * n; ++i) {
      // Keys from a small range, so that many repeat, and a few at the ends of the range.
      uint64_t key = rng() % (2 * n);
      if (i % 1000 == 0) key = ~uint64_t(0) - 1 - (i / 1000);
      const uint8_t flags = static_cast<uint8_t>(1u << (rng() % 3));
      const auto it = truth.find(key);
      const uint8_t before = it == truth.end() ? 0 : it->second;
      ASSERT_EQ(table.set(key, flags), before) << "round " << round << ", key " << key;
      truth[key] = static_cast<uint8_t>(before | flags);
    }
    ASSERT_EQ(table.size(), truth.size());
    size_t seen = 0;
    table.forEach([&](uint64_t key, uint8_t flags) {
      ++seen;
      ASSERT_EQ(truth.count(key), 1u);
      EXPECT_EQ(truth.at(key), flags);
    });
    EXPECT_EQ(seen, truth.size());
    for (const auto& [key, flags] : truth) EXPECT_EQ(table.get(key), flags);
    EXPECT_EQ(table.get(2 * n + 1), 0);  // never set
  }
  table.clear();
  EXPECT_EQ(table.size(), 0u);
  EXPECT_EQ(table.get(5), 0);
}
