#pragma once
// MRPT observations to the stack's sensor types, for the live drivers: the same conversions the
// rawlog reader uses (modules/io/README.md has the mapping), without MRPT in this header.
#include <optional>

#include "gcslam/common/types.hpp"

namespace mrpt::obs {
class CObservationVelodyneScan;
class CObservationGPS;
class CObservationIMU;
}  // namespace mrpt::obs

namespace gcslam::io {

/// Generates the point cloud from the raw packets if the observation holds only packets. Point
/// times are seconds from the earliest return; ring = MRPT's laser_id.
LidarScan scanFromVelodyne(mrpt::obs::CObservationVelodyneScan& o);
/// A fix from a Novatel BESTPOS or an NMEA GGA message; nullopt if it holds neither.
std::optional<GpsFix> fixFromGps(mrpt::obs::CObservationGPS& o);
/// A 6-axis sample; nullopt if the observation lacks one of the six rates.
std::optional<ImuSample> sampleFromImu(const mrpt::obs::CObservationIMU& o);

}  // namespace gcslam::io
