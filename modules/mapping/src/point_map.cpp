#include "gcslam/mapping/point_map.hpp"

#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>
#include <tuple>

#include "gcslam/common/fs.hpp"
#include "gcslam/common/timer.hpp"

namespace gcslam::mapping {

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZI>;
using TileId = std::tuple<int, int, int>;

int floorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

}  // namespace

std::vector<Point> buildPointMap(const KeyframeStore& store, const PoseMap& poses, const PointMapParams& p,
                                 PointMapStats* stats) {
  if (!(p.voxel_m > 0)) throw std::invalid_argument("point map voxel must be positive");
  PointMapStats st;
  ScopedTimer timer(&st.ms);
  // Voxel index as PCL's VoxelGrid computes it (float), so tiles split between voxels.
  const float inv_leaf = 1.0f / static_cast<float>(p.voxel_m);
  // At most 1000 voxels a side: 1000^3 stays inside VoxelGrid's 32-bit index.
  const int n = std::max(1, std::min(1000, static_cast<int>(std::lround(100.0 / p.voxel_m))));
  const auto tileOf = [&](float x, float y, float z) {
    return TileId{floorDiv(static_cast<int>(std::floor(x * inv_leaf)), n),
                  floorDiv(static_cast<int>(std::floor(y * inv_leaf)), n),
                  floorDiv(static_cast<int>(std::floor(z * inv_leaf)), n)};
  };
  const Eigen::Vector3f o = p.sensor_origin_body.cast<float>();
  const float min2 = static_cast<float>(p.min_range_m * p.min_range_m);
  const float max2 = static_cast<float>(p.max_range_m * p.max_range_m);

  // Pass 1: which tiles each keyframe reaches (by its points), so pass 2 holds one tile at a time.
  std::map<TileId, std::vector<int64_t>> members;
  for (const auto& [id, T_map_body] : poses) {
    const auto kf = store.get(id);
    const Eigen::Isometry3f T = T_map_body.cast<float>();
    std::set<TileId> tiles;
    for (const Point& q : kf->points) {
      const Eigen::Vector3f b(q.x, q.y, q.z);
      const float r2 = (b - o).squaredNorm();
      if (r2 < min2 || r2 > max2) continue;
      const Eigen::Vector3f m = T * b;
      tiles.insert(tileOf(m.x(), m.y(), m.z()));
    }
    for (const auto& t : tiles) members[t].push_back(id);
    ++st.keyframes;
  }

  std::vector<Point> out;
  pcl::VoxelGrid<pcl::PointXYZI> grid;
  grid.setLeafSize(static_cast<float>(p.voxel_m), static_cast<float>(p.voxel_m), static_cast<float>(p.voxel_m));
  for (const auto& [tile, ids] : members) {
    Cloud::Ptr in(new Cloud);
    for (int64_t id : ids) {
      const auto kf = store.get(id);
      const Eigen::Isometry3f T = poses.at(id).cast<float>();
      for (const Point& q : kf->points) {
        const Eigen::Vector3f b(q.x, q.y, q.z);
        const float r2 = (b - o).squaredNorm();
        if (r2 < min2 || r2 > max2) continue;
        const Eigen::Vector3f m = T * b;
        if (tileOf(m.x(), m.y(), m.z()) != tile) continue;
        pcl::PointXYZI pt;
        pt.x = m.x();
        pt.y = m.y();
        pt.z = m.z();
        pt.intensity = q.intensity;
        in->push_back(pt);
      }
    }
    st.input_points += in->size();
    Cloud::Ptr filtered(new Cloud);
    grid.setInputCloud(in);
    grid.filter(*filtered);
    if (p.outlier_removal && filtered->size() > static_cast<size_t>(p.outlier_neighbours)) {
      pcl::StatisticalOutlierRemoval<pcl::PointXYZI> sor;
      sor.setMeanK(p.outlier_neighbours);
      sor.setStddevMulThresh(p.outlier_std_ratio);
      sor.setInputCloud(filtered);
      Cloud kept;
      sor.filter(kept);
      st.outliers_removed += filtered->size() - kept.size();
      filtered->swap(kept);
    }
    for (const auto& pt : *filtered) out.push_back({pt.x, pt.y, pt.z, pt.intensity});
    ++st.tiles;
  }
  // Room left by its doubling (the park's 4.8 M points sat in room for 8.4 M) goes before the writers copy it.
  out.shrink_to_fit();
  st.points = out.size();
  if (stats) *stats = st;
  if (stats) stats->ms = timer.elapsedMs();
  return out;
}

void writeCloud(const std::filesystem::path& path, const std::vector<Point>& points, CloudFormat format) {
  // The points as PCL's untyped cloud, four packed floats a point (16 bytes; a PointXYZI cloud
  // is 32 with its padding): the park's 4.8 M points held 77 MB more at the run's peak that
  // way. The writers take the same fields, so the files are the same bytes.
  static_assert(sizeof(Point) == 4 * sizeof(float), "Point is four packed floats");
  pcl::PCLPointCloud2 c;
  for (const char* name : {"x", "y", "z", "intensity"}) {
    pcl::PCLPointField f;
    f.name = name;
    f.offset = static_cast<uint32_t>(c.fields.size() * sizeof(float));
    f.datatype = pcl::PCLPointField::FLOAT32;
    f.count = 1;
    c.fields.push_back(f);
  }
  c.point_step = sizeof(Point);
  c.width = static_cast<uint32_t>(points.size());
  c.height = 1;
  c.row_step = c.point_step * c.width;
  c.is_dense = true;
  c.data.resize(points.size() * sizeof(Point));
  if (!points.empty()) std::memcpy(c.data.data(), points.data(), c.data.size());
  AtomicFile f(path);
  const std::string tmp = f.tempPath().string();
  errno = 0;
  int rc = 0;
  if (format == CloudFormat::Pcd) {
    // Through a stream: the file variant maps its file and leaves it padded to a whole page.
    std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
    rc = os ? pcl::PCDWriter().writeBinaryCompressed(os, c) : -1;
    os.close();
    if (!os) rc = -1;
  } else {
    rc = pcl::PLYWriter().writeBinary(tmp, c);
  }
  if (rc != 0) throw std::runtime_error(path.string() + ": PCL could not write the map: " + writeError(errno));
  f.commit();
}

std::vector<Point> readCloud(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path.string() + ": no such file");
  Cloud c;
  const std::string ext = path.extension().string();
  int rc;
  if (ext == ".pcd") rc = pcl::io::loadPCDFile(path.string(), c);
  else if (ext == ".ply") rc = pcl::io::loadPLYFile(path.string(), c);
  else throw std::runtime_error(path.string() + ": not a .pcd or .ply file");
  if (rc != 0) throw std::runtime_error(path.string() + ": PCL could not read it as a point cloud");
  std::vector<Point> out;
  out.reserve(c.size());
  for (const auto& pt : c) {
    if (!std::isfinite(pt.x) || !std::isfinite(pt.y) || !std::isfinite(pt.z)) continue;
    out.push_back({pt.x, pt.y, pt.z, std::isfinite(pt.intensity) ? pt.intensity : 0.0f});
  }
  return out;
}

}  // namespace gcslam::mapping
