#pragma once
// Little-endian binary files of our own (scancontext.bin, the mapping's keyframe files): a
// writer appending plain values to a byte string, and a reader that names the file and the byte
// offset of whatever is wrong.
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace gcslam {

class ByteWriter {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>, "plain values only");
    bytes_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void putBytes(const void* data, size_t n) { bytes_.append(static_cast<const char*>(data), n); }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

class ByteReader {
 public:
  /// `bytes` must outlive the reader; `file` names it in errors.
  ByteReader(const std::string& bytes, std::string file) : bytes_(bytes), file_(std::move(file)) {}
  template <class T>
  T get(const char* what) {
    static_assert(std::is_trivially_copyable_v<T>, "plain values only");
    if (bytes_.size() - pos_ < sizeof(T)) fail(std::string("truncated in ") + what);
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  /// Copies n bytes into `out`.
  void getBytes(void* out, size_t n, const char* what) {
    if (bytes_.size() - pos_ < n) fail(std::string("truncated in ") + what);
    if (n == 0) return;  // `out` may be null (an empty vector's data()): memcpy must not see it
    std::memcpy(out, bytes_.data() + pos_, n);
    pos_ += n;
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(file_ + ": byte " + std::to_string(pos_) + ": " + what);
  }
  size_t remaining() const { return bytes_.size() - pos_; }
  size_t position() const { return pos_; }
  const std::string& name() const { return file_; }

 private:
  const std::string& bytes_;
  std::string file_;
  size_t pos_ = 0;
};

}  // namespace gcslam
