// Internal invariant checks. CHECK is always on; DCHECK only in debug builds.
// A failed check throws colonray::InternalError naming the source line, so a bug
// never turns into silent garbage (and never aborts a long batch run halfway
// without a message).
#pragma once

#include "src/core/errors.h"

#define COLONRAY_CHECK_IMPL(cond, ...)                                                 \
  do {                                                                                 \
    if (!(cond)) [[unlikely]] {                                                        \
      throw ::colonray::InternalError(::colonray::concat(                              \
          __FILE__, ":", __LINE__, ": check failed: " #cond " " __VA_OPT__(, ) __VA_ARGS__)); \
    }                                                                                  \
  } while (false)

// CHECK(cond) or CHECK(cond, "context ", value, ...)
#define CHECK(cond, ...) COLONRAY_CHECK_IMPL(cond __VA_OPT__(, ) __VA_ARGS__)

#ifdef NDEBUG
#define DCHECK(cond, ...) \
  do {                    \
  } while (false)
#else
#define DCHECK(cond, ...) CHECK(cond __VA_OPT__(, ) __VA_ARGS__)
#endif
