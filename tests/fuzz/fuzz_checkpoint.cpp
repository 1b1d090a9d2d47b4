// The checkpoint readers (common/checkpoint.hpp, docs/DECISIONS.md 78 and 79): a snapshot file, a
// journal file, a keyframe store file, the module states inside them (the odometry's, the
// gravity extractor's, a Scan Context place) and gcslam run's cut. The first byte picks the reader.
#include <stdexcept>

#include "fuzz_input.hpp"
#include "gcslam/common/checkpoint.hpp"
#include "gcslam/gravity/gravity.hpp"
#include "gcslam/mapping/keyframe_store.hpp"
#include "gcslam/odometry/odometry.hpp"
#include "gcslam/runtime/run_cut.hpp"
#include "gcslam/scancontext/detector.hpp"

namespace {

const gcslam::checkpoint::Identity kIdentity{"fuzz", std::string(32, 'a'), 7};

void state(uint8_t which, const std::string& payload) {
  gcslam::ByteReader r(payload, "fuzz state");
  if (which == 3) {
    gcslam::odometry::Odometry odo{gcslam::odometry::Params{}};
    odo.restore(r, [](int64_t id) {
      gcslam::odometry::LocalMapFrame f;
      f.id = id;
      return f;
    });
  } else if (which == 4) {
    gcslam::gravity::Extractor ex{gcslam::gravity::Params{}};
    ex.restore(r);
  } else if (which == 5) {
    gcslam::scancontext::Detector det{gcslam::scancontext::Params{}};
    while (r.remaining() > 0) det.readPlace(r);
  } else {
    (void)gcslam::runtime::decodeRunCut(payload, "fuzz run.cut");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t which = data[0] % 7;
  try {
    if (which <= 2) {
      const auto p = gcslam::fuzz::writeScratch(data + 1, size - 1, which == 2 ? "keyframe_000000.bin" : ".ckpt");
      if (which == 0) (void)gcslam::checkpoint::readSnapshot(p, kIdentity, 3);
      if (which == 1) (void)gcslam::checkpoint::readJournal(p, kIdentity, UINT64_MAX);
      if (which == 2) (void)gcslam::mapping::KeyframeStore::readFile(p);
    } else {
      state(which, std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
    }
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  } catch (const std::out_of_range&) {
  }
  return 0;
}
