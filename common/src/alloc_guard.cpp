#include "gcslam/common/alloc_guard.hpp"

#include <cstdint>
#include <cstdlib>
#include <new>

namespace gcslam {
namespace {
thread_local size_t t_ceiling = SIZE_MAX;
thread_local bool t_refused = false;

void* allocate(size_t n) {
  if (n > t_ceiling) {
    t_refused = true;
    throw std::bad_alloc();
  }
  if (n == 0) n = 1;
  while (true) {
    if (void* p = std::malloc(n)) return p;
    std::new_handler h = std::get_new_handler();
    if (!h) throw std::bad_alloc();
    h();
  }
}
}  // namespace

AllocationCeiling::AllocationCeiling(size_t max_bytes) : previous_(t_ceiling) {
  t_ceiling = max_bytes;
  t_refused = false;
}
AllocationCeiling::~AllocationCeiling() { t_ceiling = previous_; }
bool AllocationCeiling::refused() const { return t_refused; }

}  // namespace gcslam

// The replaced allocation functions, with the matching deallocation functions (malloc and free
// on both sides, so AddressSanitizer's allocation and deallocation pairs match in fuzz builds).
void* operator new(size_t n) { return gcslam::allocate(n); }
void* operator new[](size_t n) { return gcslam::allocate(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  try {
    return gcslam::allocate(n);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](size_t n, const std::nothrow_t&) noexcept {
  try {
    return gcslam::allocate(n);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
