#include "src/core/errors.h"

namespace colonray {

ExitReport exit_report(const std::exception& e) {
  if (dynamic_cast<const InvalidInput*>(&e)) return {kExitBadInput, concat("colonray: error: ", e.what())};
  if (dynamic_cast<const InternalError*>(&e)) {
    return {kExitInternal, concat("colonray: internal error (please report): ", e.what())};
  }
  if (dynamic_cast<const std::bad_alloc*>(&e)) return {kExitFailure, "colonray: error: out of memory"};
  return {kExitFailure, concat("colonray: error: ", e.what())};
}

}  // namespace colonray
