#pragma once
// The place database: every keyframe's descriptor and ring key, searched by ring key in a
// nanoflann k-d tree. The tree is rebuilt in batches; the entries that became searchable since
// the last build are compared one by one, so every search is exact (the K nearest ring keys of
// all searchable entries) at a cost that stays small as the database grows.
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "gcslam/scancontext/descriptor.hpp"

namespace gcslam::scancontext {

struct SearchParams {
  double exclude_recent_s = 30.0;  ///< [s] keyframes this recent are not loop candidates
  int candidates = 10;             ///< ring-key nearest neighbours aligned by column shift
  int shift_search_radius = 3;     ///< [columns] around the sector keys' shift; < 0 tries all
  int rebuild_every = 50;          ///< searchable entries outside the tree before it is rebuilt
};

struct Entry {
  int64_t id = 0, utime = 0;  ///< keyframe id, [us] its time
  int32_t session = 0;        ///< 0 for this run; 1, 2, ... for the runs loaded before it
  Descriptor descriptor;
  Eigen::VectorXf ring_key;
  /// T_map_body of the keyframe when it was saved (this run: the odometry's until then).
  Eigen::Isometry3d T_map_body = Eigen::Isometry3d::Identity();
};

struct Candidate {
  size_t index = 0;          ///< into the database
  double key_distance = 0;   ///< [m] Euclidean distance of the ring keys
  Alignment alignment;
};

class Database {
 public:
  Database(const DescriptorParams& d, const SearchParams& s);
  ~Database();
  Database(Database&&) noexcept;
  Database& operator=(Database&&) noexcept;

  /// Adds an entry of this run (its descriptor made with this database's parameters).
  void add(Entry e);
  /// Candidates for a query of this run at `utime`: the `candidates` nearest ring keys among the
  /// entries at least `exclude_recent_s` older (and every entry of an earlier run), each aligned
  /// by column shift; sorted by descriptor distance, best first.
  std::vector<Candidate> search(const Descriptor& query, int64_t utime);
  /// The same by comparing every searchable entry (for tests and the benchmark).
  std::vector<Candidate> searchBruteForce(const Descriptor& query, int64_t utime) const;

  size_t size() const { return entries_.size(); }
  const Entry& entry(size_t i) const { return entries_[i]; }
  Entry& entry(size_t i) { return entries_[i]; }
  const DescriptorParams& descriptorParams() const { return dp_; }
  int sessions() const { return sessions_; }  ///< earlier runs loaded
  size_t treeSize() const { return tree_size_; }

  /// Writes every entry to `path` atomically (format in database.cpp: versioned, little-endian).
  void save(const std::filesystem::path& path) const;
  /// Appends the entries of a saved database as an earlier session (their session numbers
  /// shifted past those already loaded). Throws std::runtime_error naming the file, the byte
  /// offset and what is wrong; nothing is added then. The descriptor parameters must match.
  void load(const std::filesystem::path& path);

 private:
  bool searchable(const Entry& e, int64_t utime) const;
  void rebuild(size_t size);
  /// The nearest of (index, squared ring-key distance), aligned and sorted by descriptor distance.
  std::vector<Candidate> finish(const Descriptor& query, std::vector<std::pair<size_t, double>> nearest) const;

  struct Tree;
  DescriptorParams dp_;
  SearchParams sp_;
  std::vector<Entry> entries_;
  std::unique_ptr<Tree> tree_;
  size_t tree_size_ = 0;   ///< entries [0, tree_size_) are in the tree
  int sessions_ = 0;
};

}  // namespace gcslam::scancontext
