#include "planner_client.hpp"

#include <sstream>
#include <stdexcept>

#include "gcslam/lcm/convert.hpp"
#include "gcslam/lcm/wire.hpp"

namespace gcslam::planner {

const char* name(Cell c) {
  switch (c) {
    case Cell::Free: return "free";
    case Cell::Occupied: return "occupied";
    case Cell::Unknown: return "unknown";
  }
  return "?";
}

MapView MapView::fromLcm(const void* data, int64_t size) {
  const auto ok = gcslam::lcm::wire::check<gcslam::octomap_t>(data, size);
  if (!ok.ok) throw std::runtime_error("GCSLAM_OCTOMAP message rejected: " + ok.error);
  gcslam::octomap_t m;
  if (m.decode(data, 0, static_cast<int>(size)) < 0) throw std::runtime_error("GCSLAM_OCTOMAP message does not decode");
  try {
    return fromMessage(gcslam::lcm::fromLcm(m));
  } catch (const gcslam::lcm::InvalidMessage& e) {
    throw std::runtime_error(std::string("GCSLAM_OCTOMAP message rejected: ") + e.what());
  }
}

MapView MapView::fromMessage(const OctomapBinary& m) {
  if (m.data.empty()) throw std::runtime_error("GCSLAM_OCTOMAP at " + std::to_string(m.utime) + ": no map bytes");
  std::istringstream is(m.data, std::ios::binary);
  auto tree = std::make_shared<octomap::OcTree>(m.resolution_m);
  if (!tree->readBinary(is))
    throw std::runtime_error("GCSLAM_OCTOMAP at " + std::to_string(m.utime) + ": OctoMap cannot read its bytes");
  MapView v;
  v.tree_ = std::move(tree);
  v.utime_ = m.utime;
  return v;
}

Cell MapView::at(const Eigen::Vector3d& p_map) const {
  const octomap::OcTreeNode* n = tree_->search(p_map.x(), p_map.y(), p_map.z());
  if (!n) return Cell::Unknown;
  return tree_->isNodeOccupied(n) ? Cell::Occupied : Cell::Free;
}

PathAnswer MapView::path(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  PathAnswer r;
  octomap::KeyRay ray;
  const octomap::point3d pa(a.x(), a.y(), a.z()), pb(b.x(), b.y(), b.z());
  octomap::OcTreeKey end;
  if (!tree_->computeRayKeys(pa, pb, ray) || !tree_->coordToKeyChecked(pb, end)) {
    r.blocked_by = Cell::Unknown;
    r.where = a;
    return r;
  }
  ray.addKey(end);
  for (const auto& k : ray) {
    const octomap::OcTreeNode* n = tree_->search(k);
    const Cell c = !n ? Cell::Unknown : tree_->isNodeOccupied(n) ? Cell::Occupied : Cell::Free;
    if (c == Cell::Free) continue;
    const octomap::point3d w = tree_->keyToCoord(k);
    r.blocked_by = c;
    r.where = Eigen::Vector3d(w.x(), w.y(), w.z());
    return r;
  }
  r.free = true;
  return r;
}

}  // namespace gcslam::planner
