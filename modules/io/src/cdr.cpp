#include "gcslam/io/cdr.hpp"

namespace gcslam::io::cdr {

Reader::Reader(const void* bytes, size_t size) : data_(static_cast<const uint8_t*>(bytes)), size_(size) {
  if (size < kHeader) throw Error(0, "shorter than the 4-byte CDR encapsulation header");
  if (data_[0] != 0) {
    throw Error(0, "encapsulation " + std::to_string(data_[0]) + "." + std::to_string(data_[1]) +
                       " is not plain CDR (0.0 or 0.1)");
  }
  switch (data_[1]) {
    case 0: swap_ = !hostIsBig(); break;  // CDR_BE
    case 1: swap_ = hostIsBig(); break;   // CDR_LE
    case 2: case 3: throw Error(0, "a parameter list (PL_CDR), which ROS 2 messages never are");
    default:
      throw Error(0, "encapsulation 0." + std::to_string(data_[1]) + " (XCDR2 or unknown): this reader reads XCDR1");
  }
}

std::string Reader::getString(const char* what) {
  const uint32_t n = get<uint32_t>(what);
  if (n > remaining()) fail(std::string(what) + ": a string of " + std::to_string(n) + " bytes past the end");
  // The length counts the NUL; a writer that leaves it out (0 for an empty string) is read too.
  size_t len = n;
  if (len > 0 && data_[pos_ + len - 1] == '\0') --len;
  std::string s(reinterpret_cast<const char*>(data_ + pos_), len);
  pos_ += n;
  return s;
}

uint32_t Reader::getCount(size_t min_element_bytes, const char* what) {
  const uint32_t n = get<uint32_t>(what);
  if (min_element_bytes > 0 && n > remaining() / min_element_bytes)
    fail(std::string(what) + ": a count of " + std::to_string(n) + " needs at least " +
         std::to_string(static_cast<uint64_t>(n) * min_element_bytes) + " bytes, " + std::to_string(remaining()) +
         " are left");
  return n;
}

std::string_view Reader::getByteSequence(const char* what) {
  const uint32_t n = getCount(1, what);
  std::string_view v(reinterpret_cast<const char*>(data_ + pos_), n);
  pos_ += n;
  return v;
}

Writer::Writer(bool big_endian) {
  const uint16_t one = 1;
  uint8_t b;
  std::memcpy(&b, &one, 1);
  swap_ = big_endian != (b == 0);
  bytes_ = std::string("\0", 1) + (big_endian ? std::string("\0", 1) : std::string("\1", 1)) + std::string(2, '\0');
}

void Writer::putString(std::string_view s) {
  put(static_cast<uint32_t>(s.size() + 1));
  bytes_.append(s.data(), s.size());
  bytes_.push_back('\0');
}

}  // namespace gcslam::io::cdr
