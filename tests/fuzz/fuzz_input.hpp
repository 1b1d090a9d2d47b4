#pragma once
// Shared by the fuzz harnesses: parsers that read files get the input through one scratch file
// per process, on tmpfs when there is one.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

namespace gcslam::fuzz {

inline std::filesystem::path scratchPath(const char* suffix) {
  const std::filesystem::path dir =
      std::filesystem::is_directory("/dev/shm") ? std::filesystem::path("/dev/shm") : std::filesystem::temp_directory_path();
  return dir / ("gcslam_fuzz_" + std::to_string(::getpid()) + suffix);
}

/// Writes the input to the scratch file and returns its path.
inline std::filesystem::path writeScratch(const uint8_t* data, size_t size, const char* suffix) {
  const auto p = scratchPath(suffix);
  std::FILE* f = std::fopen(p.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return p;
}

}  // namespace gcslam::fuzz
