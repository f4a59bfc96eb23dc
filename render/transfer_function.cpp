#include "render/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "render/behind_wall_internal.h"
#include "src/core/errors.h"

namespace colonray {
namespace {

using behind_wall_internal::check_color;

}  // namespace

TransferFunction::TransferFunction(std::vector<TransferRange> ranges) : ranges_(std::move(ranges)) {
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    const TransferRange& r = ranges_[i];
    const std::string what = concat("transfer function range ", i, " [", r.hu_lo, ", ", r.hu_hi, ") HU");
    if (!std::isfinite(r.hu_lo) || !std::isfinite(r.hu_hi) || !(r.hu_lo < r.hu_hi)) {
      throw InvalidInput(concat(what, ": expected finite bounds with low < high"));
    }
    check_color(r.color, (what + ": colour").c_str());
    if (!(r.opacity >= 0.0 && r.opacity <= 1.0)) {
      throw InvalidInput(concat(what, ": opacity ", r.opacity, "; expected 0 to 1 (per mm)"));
    }
    if (i > 0 && r.hu_lo < ranges_[i - 1].hu_hi) {
      throw InvalidInput(concat(what, ": ranges must be sorted by HU and must not overlap (the previous ends at ",
                                ranges_[i - 1].hu_hi, " HU)"));
    }
    lower_.push_back(static_cast<float>(r.hu_lo));
  }
}

const TransferRange* TransferFunction::find(double hu) const {
  if (!std::isfinite(hu)) return nullptr;
  // The last range starting at or below hu.
  auto it = std::upper_bound(ranges_.begin(), ranges_.end(), hu,
                             [](double value, const TransferRange& r) { return value < r.hu_lo; });
  if (it == ranges_.begin()) return nullptr;
  --it;
  return hu < it->hu_hi ? &*it : nullptr;
}

TransferFunction TransferFunction::default_scale() {
  // Figure 5.27 from the text around it (§5.3.2), the choices the text leaves open in
  // docs/behind-the-wall.md. Air (below the lumen threshold of −650 HU, §6.4.2) and the
  // partial-volume layer down to −150 HU lie outside every range: transparent.
  return TransferFunction({
      {-150.0, -30.0, {0.85f, 0.70f, 0.20f}, 0.05},  // fat: visualized ("all blood and fat"), faint yellow
      {-30.0, 40.0, {0.85f, 0.55f, 0.48f}, 0.12},    // colon wall: "partly transparent", pink
      {40.0, 100.0, {0.90f, 0.06f, 0.04f}, 0.30},    // muscle (40 HU, §5.3.1), blood: "slightly opaque", red
      {100.0, 4000.0, {1.00f, 1.00f, 1.00f}, 0.95},  // contrast (> 100 HU, §6.5), bone: white as on the scan
  });
}

}  // namespace colonray
