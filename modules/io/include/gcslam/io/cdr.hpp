#pragma once
// OMG CDR (XCDR1) as ROS 2 serialises its messages (rmw's "cdr" serialization format): a
// 4-byte encapsulation header (0x00 0x00: big-endian, 0x00 0x01: little-endian, then two
// option bytes), then the fields in their definition's order, each primitive aligned to its own
// size (8 for float64, int64, uint64) counted from the end of the header. A string is a uint32
// length counting its terminating NUL, then the bytes; a sequence (T[]) a uint32 count, then
// the elements; a fixed array (T[N]) the elements only. Every length and count is checked
// against the bytes left before anything is allocated.
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace gcslam::io::cdr {

/// A message that does not decode: where (the byte offset in the message) and why.
struct Error : std::runtime_error {
  Error(size_t at, const std::string& what)
      : std::runtime_error("byte " + std::to_string(at) + ": " + what), offset(at) {}
  size_t offset;
};

class Reader {
 public:
  /// `bytes` (header included) must outlive the reader. Throws Error for a header that is not
  /// plain CDR (XCDR2 and parameter lists are refused by name).
  Reader(const void* bytes, size_t size);

  template <class T>
  T get(const char* what) {
    static_assert(std::is_arithmetic_v<T>, "primitives only");
    align(sizeof(T), what);
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, data_ + pos_, sizeof(T));
    if (swap_) v = swapped(v);
    pos_ += sizeof(T);
    return v;
  }
  bool getBool(const char* what) { return get<uint8_t>(what) != 0; }
  std::string getString(const char* what);
  /// A sequence's count, checked against the bytes left at `min_element_bytes` each.
  uint32_t getCount(size_t min_element_bytes, const char* what);
  /// `n` elements of T (a fixed array, or a sequence after its count).
  template <class T>
  void getArray(T* out, size_t n, const char* what) {
    if (n == 0) return;
    align(sizeof(T), what);
    if (n > remaining() / sizeof(T)) fail(std::string(what) + ": " + std::to_string(n) + " elements past the end");
    std::memcpy(out, data_ + pos_, n * sizeof(T));
    if (swap_)
      for (size_t i = 0; i < n; ++i) out[i] = swapped(out[i]);
    pos_ += n * sizeof(T);
  }
  template <class T>
  std::vector<T> getSequence(const char* what) {
    std::vector<T> v(getCount(sizeof(T), what));
    getArray(v.data(), v.size(), what);
    return v;
  }
  /// A uint8[] sequence without copying: its bytes inside the message.
  std::string_view getByteSequence(const char* what);

  bool bigEndian() const { return swap_ != hostIsBig(); }
  size_t position() const { return pos_; }  ///< from the start of the message (header included)
  size_t remaining() const { return size_ - pos_; }
  [[noreturn]] void fail(const std::string& what) const { throw Error(pos_, what); }

 private:
  static constexpr size_t kHeader = 4;
  static bool hostIsBig() {
    const uint16_t one = 1;
    uint8_t b;
    std::memcpy(&b, &one, 1);
    return b == 0;
  }
  template <class T>
  static T swapped(T v) {
    uint8_t b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  void align(size_t n, const char* what) {
    const size_t rel = (pos_ - kHeader) % n;
    if (rel == 0) return;
    need(n - rel, what);
    pos_ += n - rel;
  }
  void need(size_t n, const char* what) const {
    if (remaining() < n) fail(std::string("cut short in ") + what);
  }

  const uint8_t* data_;
  size_t size_;
  size_t pos_ = kHeader;
  bool swap_ = false;
};

/// Writes CDR as Reader reads it (little-endian unless asked): for tests and benchmarks that
/// make ROS 2 bags.
class Writer {
 public:
  explicit Writer(bool big_endian = false);
  template <class T>
  void put(T v) {
    static_assert(std::is_arithmetic_v<T>, "primitives only");
    align(sizeof(T));
    if (swap_) {
      uint8_t b[sizeof(T)];
      std::memcpy(b, &v, sizeof(T));
      for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
      bytes_.append(reinterpret_cast<const char*>(b), sizeof(T));
    } else {
      bytes_.append(reinterpret_cast<const char*>(&v), sizeof(T));
    }
  }
  void putString(std::string_view s);
  void putCount(uint32_t n) { put(n); }
  void putBytes(std::string_view b) { bytes_.append(b.data(), b.size()); }
  const std::string& bytes() const { return bytes_; }

 private:
  void align(size_t n) {
    while ((bytes_.size() - 4) % n) bytes_.push_back('\0');
  }
  std::string bytes_;
  bool swap_;
};

}  // namespace gcslam::io::cdr
