#include "gcslam/scancontext/database.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/fs.hpp"

namespace gcslam::scancontext {

namespace {

// scancontext.bin, little-endian:
//   char[8] "GCSLSCDB", uint32 version,
//   int32 rings, int32 sectors, float64 max_range_m, float64 sensor_height_m, uint64 count,
//   count x { int64 id, int64 utime [us], int32 session, float64 position[3] [m],
//             float64 q_wxyz[4], float32 cells[rings x sectors] [m], float32 ring_key[rings] }
// Versions: 1 (first).
constexpr char kMagic[8] = {'G', 'C', 'S', 'L', 'S', 'C', 'D', 'B'};
constexpr uint32_t kVersion = 1;
constexpr float kRingKeyTolerance = 1e-4f;  ///< [m] stored against recomputed ring key

size_t entryBytes(int rings, int sectors) {
  return 8 + 8 + 4 + 3 * 8 + 4 * 8 + 4 * static_cast<size_t>(rings) * static_cast<size_t>(sectors) + 4 * static_cast<size_t>(rings);
}

}  // namespace

/// nanoflann's view of the entries' ring keys.
struct Database::Tree {
  struct Adaptor {
    const std::vector<Entry>* entries = nullptr;
    size_t count = 0;
    size_t kdtree_get_point_count() const { return count; }
    float kdtree_get_pt(size_t i, size_t dim) const { return (*entries)[i].ring_key[static_cast<Eigen::Index>(dim)]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const { return false; }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor, float>, Adaptor, -1, size_t>;
  Adaptor adaptor;
  std::unique_ptr<Index> index;
};

Database::Database(const DescriptorParams& d, const SearchParams& s) : dp_(d), sp_(s), tree_(std::make_unique<Tree>()) {}
Database::~Database() = default;
Database::Database(Database&&) noexcept = default;
Database& Database::operator=(Database&&) noexcept = default;

void Database::add(Entry e) {
  if (e.descriptor.rings != dp_.rings || e.descriptor.sectors != dp_.sectors)
    throw std::invalid_argument("scancontext: descriptor of keyframe " + std::to_string(e.id) + " has another grid");
  if (e.ring_key.size() != dp_.rings) e.ring_key = e.descriptor.ringKey();
  e.session = 0;
  entries_.push_back(std::move(e));
}

bool Database::searchable(const Entry& e, int64_t utime) const {
  return e.session != 0 || static_cast<double>(utime - e.utime) >= sp_.exclude_recent_s * 1e6;
}

void Database::rebuild(size_t size) {
  // The adaptor reads the entries through a pointer to this database's vector (search() sets it
  // again: a moved database has another vector).
  tree_->adaptor.entries = &entries_;
  tree_->adaptor.count = size;
  tree_->index = std::make_unique<Tree::Index>(static_cast<size_t>(dp_.rings), tree_->adaptor,
                                               nanoflann::KDTreeSingleIndexAdaptorParams(10));
  tree_size_ = size;
}

std::vector<Candidate> Database::search(const Descriptor& query, int64_t utime) {
  // Entries become searchable in the order they were added (this run's age past the window);
  // the tree holds a prefix of them, rebuilt once enough have become searchable beyond it.
  size_t end = tree_size_;
  while (end < entries_.size() && searchable(entries_[end], utime)) ++end;
  if (end - tree_size_ >= static_cast<size_t>(std::max(1, sp_.rebuild_every))) rebuild(end);
  const Eigen::VectorXf key = query.ringKey();
  const size_t k = static_cast<size_t>(std::max(1, sp_.candidates));
  std::vector<std::pair<size_t, double>> nearest;  // (index, squared key distance)
  if (tree_size_ > 0) {
    tree_->adaptor.entries = &entries_;  // the vector may have moved since the build
    std::vector<size_t> idx(std::min(k, tree_size_));
    std::vector<float> d2(idx.size());
    const size_t found = tree_->index->knnSearch(key.data(), idx.size(), idx.data(), d2.data());
    for (size_t i = 0; i < found; ++i)
      if (searchable(entries_[idx[i]], utime)) nearest.emplace_back(idx[i], d2[i]);
  }
  for (size_t i = tree_size_; i < entries_.size(); ++i)
    if (searchable(entries_[i], utime)) nearest.emplace_back(i, (entries_[i].ring_key - key).squaredNorm());
  return finish(query, std::move(nearest));
}

std::vector<Candidate> Database::searchBruteForce(const Descriptor& query, int64_t utime) const {
  const Eigen::VectorXf key = query.ringKey();
  std::vector<std::pair<size_t, double>> nearest;
  for (size_t i = 0; i < entries_.size(); ++i)
    if (searchable(entries_[i], utime)) nearest.emplace_back(i, (entries_[i].ring_key - key).squaredNorm());
  return finish(query, std::move(nearest));
}

std::vector<Candidate> Database::finish(const Descriptor& query, std::vector<std::pair<size_t, double>> nearest) const {
  // The `candidates` nearest ring keys (ties by index, so both searches agree), aligned.
  std::sort(nearest.begin(), nearest.end(), [](const auto& a, const auto& b) {
    return a.second < b.second || (a.second == b.second && a.first < b.first);
  });
  const size_t k = static_cast<size_t>(std::max(1, sp_.candidates));
  if (nearest.size() > k) nearest.resize(k);
  std::vector<Candidate> out;
  out.reserve(nearest.size());
  for (const auto& [i, d2] : nearest)
    out.push_back({i, std::sqrt(d2), align(query, entries_[i].descriptor, sp_.shift_search_radius)});
  std::stable_sort(out.begin(), out.end(),
                   [](const Candidate& a, const Candidate& b) { return a.alignment.distance < b.alignment.distance; });
  return out;
}

void Database::save(const std::filesystem::path& path) const {
  ByteWriter w;
  w.bytes().append(kMagic, sizeof(kMagic));
  w.put(kVersion);
  w.put(static_cast<int32_t>(dp_.rings));
  w.put(static_cast<int32_t>(dp_.sectors));
  w.put(dp_.max_range_m);
  w.put(dp_.sensor_height_m);
  w.put(static_cast<uint64_t>(entries_.size()));
  for (const auto& e : entries_) {
    w.put(e.id);
    w.put(e.utime);
    w.put(e.session);
    const Eigen::Vector3d p = e.T_map_body.translation();
    const Eigen::Quaterniond q(e.T_map_body.linear());
    for (int i = 0; i < 3; ++i) w.put(p[i]);
    for (double v : {q.w(), q.x(), q.y(), q.z()}) w.put(v);
    for (float c : e.descriptor.cells) w.put(c);
    for (int r = 0; r < dp_.rings; ++r) w.put(e.ring_key[r]);
  }
  writeFileAtomic(path, w.bytes());
}

void Database::load(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path.string() + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string bytes = ss.str();
  ByteReader r(bytes, path.string());
  char magic[8];
  for (char& c : magic) c = r.get<char>("the magic");
  if (std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) r.fail("not a GC-SLAM Scan Context database (bad magic)");
  const auto version = r.get<uint32_t>("the version");
  if (version < 1 || version > kVersion)
    r.fail("version " + std::to_string(version) + " (this build reads 1 to " + std::to_string(kVersion) + ")");
  const auto rings = r.get<int32_t>("the rings"), sectors = r.get<int32_t>("the sectors");
  const auto max_range = r.get<double>("the max range"), height = r.get<double>("the sensor height");
  if (rings != dp_.rings || sectors != dp_.sectors || max_range != dp_.max_range_m || height != dp_.sensor_height_m) {
    std::ostringstream m;
    m << "made with " << rings << " rings x " << sectors << " sectors, " << max_range << " m, sensor height "
      << height << " m; this run uses " << dp_.rings << " x " << dp_.sectors << ", " << dp_.max_range_m << " m, "
      << dp_.sensor_height_m << " m: the descriptors are not comparable";
    r.fail(m.str());
  }
  const auto count = r.get<uint64_t>("the entry count");
  const size_t per = entryBytes(rings, sectors);
  if (count > r.remaining() / per)
    r.fail("says " + std::to_string(count) + " entries but holds " + std::to_string(r.remaining() / per));
  std::vector<Entry> loaded;
  loaded.reserve(static_cast<size_t>(count));
  int32_t max_session = 0;
  for (uint64_t n = 0; n < count; ++n) {
    Entry e;
    e.id = r.get<int64_t>("an entry id");
    e.utime = r.get<int64_t>("an entry time");
    const auto session = r.get<int32_t>("an entry session");
    if (session < 0) r.fail("entry " + std::to_string(n) + ": negative session");
    double p[3], q[4];
    for (double& v : p) v = r.get<double>("a position");
    for (double& v : q) v = r.get<double>("a quaternion");
    const Eigen::Quaterniond qq(q[0], q[1], q[2], q[3]);
    if (!std::isfinite(p[0] + p[1] + p[2]) || !(std::abs(qq.norm() - 1) < 1e-6))
      r.fail("entry " + std::to_string(n) + " (keyframe " + std::to_string(e.id) + "): not a pose");
    e.T_map_body.linear() = qq.toRotationMatrix();
    e.T_map_body.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
    e.descriptor.rings = rings;
    e.descriptor.sectors = sectors;
    e.descriptor.cells.resize(static_cast<size_t>(rings) * static_cast<size_t>(sectors));
    for (float& c : e.descriptor.cells) {
      c = r.get<float>("a cell");
      if (!(c >= 0) || !std::isfinite(c)) r.fail("entry " + std::to_string(n) + ": a cell is not a finite height");
    }
    e.ring_key.resize(rings);
    for (int i = 0; i < rings; ++i) e.ring_key[i] = r.get<float>("a ring key");
    if (!((e.ring_key - e.descriptor.ringKey()).cwiseAbs().maxCoeff() <= kRingKeyTolerance))
      r.fail("entry " + std::to_string(n) + ": ring key does not match its descriptor (corrupt)");
    e.session = session + sessions_ + 1;
    max_session = std::max(max_session, e.session);
    loaded.push_back(std::move(e));
  }
  if (r.remaining() != 0) r.fail(std::to_string(r.remaining()) + " bytes after the last entry");
  for (auto& e : loaded) entries_.push_back(std::move(e));
  sessions_ = std::max(sessions_, max_session);
  // Earlier sessions are always searchable: rebuild the tree over the searchable prefix.
  tree_size_ = 0;
  tree_->index.reset();
}

}  // namespace gcslam::scancontext
