// Process CPU time (user + system, all threads) for the side-by-side bench programs:
// steadier than wall time on a shared machine, and reported beside it.
#pragma once

#include <sys/resource.h>

namespace colonray {

inline double process_cpu_seconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

}  // namespace colonray
