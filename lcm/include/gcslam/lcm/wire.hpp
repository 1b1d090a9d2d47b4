#pragma once
// Size validation of encoded LCM messages before decode().
//
// The C++ that lcm-gen 1.3.1 generates resizes every variable-length array to the count read
// from the message before checking that the buffer holds that many elements, so a forged or
// corrupted count makes decode() allocate gigabytes or throw length_error. wireCheck() walks
// the encoded bytes against the field layout of the type, reading each count and string length
// and checking it against the remaining bytes, and only then is decode() called.
#include <cstdint>
#include <string>

namespace gcslam::lcm::wire {

struct Result {
  bool ok = false;
  std::string error;  ///< what is wrong (empty if ok)
  int64_t size = 0;   ///< bytes the message occupies (hash included) if ok
};

/// Checks `data[0..len)` against `layout` (see wire.cpp) and the 8-byte type hash.
Result check(const void* data, int64_t len, const char* layout, int64_t hash);

/// Field layout of each message type, in the order of its .lcm file.
template <class Msg>
const char* layoutOf();

template <class Msg>
Result check(const void* data, int64_t len) {
  return check(data, len, layoutOf<Msg>(), Msg::getHash());
}

}  // namespace gcslam::lcm::wire
