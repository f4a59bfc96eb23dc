// The HU transfer function of the behind-the-wall transparency (thesis §5.3.2).
#pragma once

#include <span>
#include <vector>

#include <glm/glm.hpp>

namespace colonray {

// Transfer function (§5.3.2, figure 5.27).

// HU in [hu_lo, hu_hi) gets `color` (linear RGB) and `opacity`: the opacity of 1 mm of
// that tissue, in [0, 1]. A step of Δ mm at depth weight f takes the opacity
// 1 − (1 − opacity)^(f·Δ / 1 mm), so the composite converges as the step shrinks and
// does not depend on the step for a homogeneous slab.
struct TransferRange {
  double hu_lo = 0.0;
  double hu_hi = 0.0;
  glm::vec3 color{0.0f};
  double opacity = 0.0;
};

class TransferFunction {
 public:
  // Throws InvalidInput (naming the range by index) unless each range has finite
  // bounds with lo < hi, colours finite and >= 0, opacity in [0, 1], and the ranges are
  // sorted and do not overlap. HU outside every range is fully transparent.
  explicit TransferFunction(std::vector<TransferRange> ranges);
  // The range holding hu, or null.
  const TransferRange* find(double hu) const;
  std::span<const TransferRange> ranges() const { return ranges_; }

  // The scale of figure 5.27 as its text describes it: air transparent, fat faint
  // yellow, the colon wall partly transparent pink, muscle (from its 40 HU of §5.3.1) and
  // blood slightly opaque red, contrast (from the 100 HU of §6.5) and bone opaque white.
  // The table and each choice the text leaves open: docs/behind-the-wall.md.
  static TransferFunction default_scale();

 private:
  std::vector<TransferRange> ranges_;
  std::vector<float> lower_;  // ranges_[i].hu_lo, for the binary search
};

}  // namespace colonray
