#pragma once
// The one place where LCM messages and the plain types meet (gcslam/common/types.hpp for the
// sensor inputs, gcslam/common/messages.hpp for what the modules publish): one toLcm and one
// fromLcm per message type. fromLcm checks the content, so a handler only ever sees a value it
// can use: it throws InvalidMessage naming the message (its time or id) and what is wrong, which
// the node base counts as a drop (Node::subscribe converts every message with these).
#include <cstddef>
#include <stdexcept>

#include "gcslam/common/messages.hpp"
#include "gcslam/common/types.hpp"
#include "gcslam/gps_fix_t.hpp"
#include "gcslam/gravity_t.hpp"
#include "gcslam/imu_t.hpp"
#include "gcslam/keyframe_t.hpp"
#include "gcslam/lidar_scan_t.hpp"
#include "gcslam/loop_t.hpp"
#include "gcslam/map_match_t.hpp"
#include "gcslam/octomap_t.hpp"
#include "gcslam/odometry_t.hpp"
#include "gcslam/path_t.hpp"
#include "gcslam/pose_t.hpp"
#include "gcslam/status2_t.hpp"
#include "gcslam/status_t.hpp"
#include "gcslam/wheel_odom_t.hpp"

namespace gcslam::lcm {

/// A message whose content cannot be used (sizes that disagree, a non-finite pose, a value out of
/// range); what() names the message and the problem.
struct InvalidMessage : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// The sensor inputs get the checks every input gets (common/validate.hpp): a time that cannot be
// a sensor's, non-finite or out-of-range values. A scan loses its non-finite points.
gcslam::lidar_scan_t toLcm(const LidarScan& s);
/// With `max_points` > 0 only every k-th point is copied out of the message, k the smallest
/// stride that keeps at most `max_points` (a viewer that draws a thinned scan).
LidarScan fromLcm(const gcslam::lidar_scan_t& m, size_t max_points = 0);
gcslam::imu_t toLcm(const ImuSample& s);
ImuSample fromLcm(const gcslam::imu_t& m);
gcslam::wheel_odom_t toLcm(const WheelOdom& w);
WheelOdom fromLcm(const gcslam::wheel_odom_t& m);
gcslam::gps_fix_t toLcm(const GpsFix& f);
GpsFix fromLcm(const gcslam::gps_fix_t& m);
/// The sensor conversions with only the checks without which there is no value (array sizes, an
/// enum's range): for an input reader that validates every event itself and counts what it
/// refuses by reason (runtime's ValidatingInput, which applies the same common/validate.hpp).
LidarScan fromLcmUnchecked(const gcslam::lidar_scan_t& m, size_t max_points = 0);
ImuSample fromLcmUnchecked(const gcslam::imu_t& m);
WheelOdom fromLcmUnchecked(const gcslam::wheel_odom_t& m);
GpsFix fromLcmUnchecked(const gcslam::gps_fix_t& m);

// What the modules publish. Every pose must be finite (its quaternion is normalised on the way
// in); covariances are passed on as they are.
gcslam::odometry_t toLcm(const OdometryEstimate& e);
OdometryEstimate fromLcm(const gcslam::odometry_t& m);
gcslam::keyframe_t toLcm(const Keyframe& k);
/// Whether a keyframe's cloud is copied out of its message (a module that uses only the pose,
/// the graph and the gravity extractor, skips it: tens of thousands of points per keyframe).
enum class KeyframeCloud { Copy, Skip };
/// Points with a non-finite coordinate are left out; a non-finite intensity reads 0.
Keyframe fromLcm(const gcslam::keyframe_t& m, KeyframeCloud cloud = KeyframeCloud::Copy);
gcslam::gravity_t toLcm(const GravityMeasurement& g);
/// `up_body` must be a unit vector (within 1e-3) and `sigma_rad` finite and positive.
GravityMeasurement fromLcm(const gcslam::gravity_t& m);
gcslam::loop_t toLcm(const LoopClosure& l);
/// The transform and the covariance must be finite.
LoopClosure fromLcm(const gcslam::loop_t& m);
gcslam::map_match_t toLcm(const MapMatch& m);
/// The transforms and the covariance must be finite.
MapMatch fromLcm(const gcslam::map_match_t& m);
gcslam::path_t toLcm(const KeyframePath& p);
KeyframePath fromLcm(const gcslam::path_t& m);
gcslam::pose_t toLcm(const CorrectedPose& p);
CorrectedPose fromLcm(const gcslam::pose_t& m);
gcslam::octomap_t toLcm(const OctomapBinary& o);
/// The resolution must be finite and positive.
OctomapBinary fromLcm(const gcslam::octomap_t& m);
gcslam::status2_t toLcm(const ModuleStatus& s);
ModuleStatus fromLcm(const gcslam::status2_t& m);
/// status_t is frozen (status2_t replaced it, decision 40): it is read from older logs and never
/// published, so it has no toLcm. Its status has no figures.
ModuleStatus fromLcm(const gcslam::status_t& m);

}  // namespace gcslam::lcm
