#pragma once
// Writing a module's state into a checkpoint and reading it back (common/checkpoint.hpp): Eigen
// values coefficient by coefficient, so that a restored state equals the saved one bit for bit,
// and the sensor samples modules buffer. Every read names the file, the byte and the field on
// failure, and no count is believed beyond the bytes that follow it.
#include <Eigen/Geometry>

#include <deque>
#include <string>
#include <vector>

#include "gcslam/common/binary.hpp"
#include "gcslam/common/types.hpp"

namespace gcslam::state {

template <class Derived>
void put(ByteWriter& w, const Eigen::MatrixBase<Derived>& m) {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) w.put(m(i, j));
}
/// A fixed-size matrix or vector, as put() wrote it.
template <class M>
M get(ByteReader& r, const char* what) {
  M m;
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) m(i, j) = r.get<typename M::Scalar>(what);
  return m;
}

void put(ByteWriter& w, const Eigen::Isometry3d& T);
Eigen::Isometry3d getIsometry(ByteReader& r, const char* what);

void put(ByteWriter& w, const std::string& s);
std::string getString(ByteReader& r, const char* what);

/// A count of items of at least `item_bytes` each, checked against the bytes that follow.
uint64_t getCount(ByteReader& r, size_t item_bytes, const char* what);

void put(ByteWriter& w, const std::vector<Eigen::Vector3f>& pts);
std::vector<Eigen::Vector3f> getPoints(ByteReader& r, const char* what);

void put(ByteWriter& w, const ImuSample& s);
ImuSample getImu(ByteReader& r);
void put(ByteWriter& w, const WheelOdom& s);
WheelOdom getWheel(ByteReader& r);
void put(ByteWriter& w, const LidarScan& s);
LidarScan getScan(ByteReader& r);

template <class T, class Put>
void putAll(ByteWriter& w, const T& items, Put&& put_one) {
  w.put(static_cast<uint64_t>(items.size()));
  for (const auto& x : items) put_one(w, x);
}
/// Reads what putAll wrote; `min_item_bytes` bounds the count by the bytes left.
template <class T, class Get>
void getAll(ByteReader& r, size_t min_item_bytes, const char* what, T& out, Get&& get_one) {
  const uint64_t n = getCount(r, min_item_bytes, what);
  out.clear();
  for (uint64_t i = 0; i < n; ++i) out.push_back(get_one(r));
}

}  // namespace gcslam::state
