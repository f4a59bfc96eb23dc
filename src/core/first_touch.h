// Large buffers on machines where first-touch page faults are slow (LIBS.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace colonray {

// Resizes an emptied vector for buffers that are written right away. New memory is
// first touched here (vector::resize zero-fills it), and on these machines first-touch
// page faults cost more than the work that fills them (LIBS.md: about 1.2 GB/s cold; 170 ms
// for the marching-cubes output of a 512 x 512 x 450 scan). Asking the kernel for transparent huge
// pages on a fresh allocation (an advice; it may decline) makes the faults 512 times
// fewer. Reused capacity is already touched and kept.
template <typename T>
inline void resize_for_first_touch(std::vector<T>& v, std::size_t n) {
  v.clear();
  if (v.capacity() < n) {
    std::vector<T>().swap(v);  // release the old buffer first: no double peak memory
    v.reserve(n);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
    const auto first = reinterpret_cast<std::uintptr_t>(v.data());
    const std::uintptr_t begin = (first + kHugePage - 1) & ~(kHugePage - 1);
    const std::uintptr_t end = (first + n * sizeof(T)) & ~(kHugePage - 1);
    if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#endif
  }
  v.resize(n);
}

}  // namespace colonray
