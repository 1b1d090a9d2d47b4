#pragma once
// A per-thread ceiling on single allocations, for parsers we do not own. MRPT's deserialiser
// and rosbag's reader resize their vectors to counts read from the file before reading the
// elements, so one forged count allocates gigabytes. Inside an AllocationCeiling scope every
// `operator new` asking for more than the ceiling throws std::bad_alloc instead (this library
// replaces the global operator new, a replaceable function of the standard library), which the
// reader reports as a damaged record. Outside a scope nothing changes.
#include <cstddef>

namespace gcslam {

class AllocationCeiling {
 public:
  explicit AllocationCeiling(size_t max_bytes);
  ~AllocationCeiling();
  AllocationCeiling(const AllocationCeiling&) = delete;
  AllocationCeiling& operator=(const AllocationCeiling&) = delete;
  /// Whether an allocation was refused in this scope.
  bool refused() const;

 private:
  size_t previous_;
};

}  // namespace gcslam
