// Task ids and sweep values: the small text rules the manifest, the plan and the merge share.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace colonray::study {

// True for a non-empty name of letters, digits, '.', '-' and '_' that does not start with
// '.' (a task id is a folder name; folders starting with '.' are the runner's temporaries).
bool valid_id_part(std::string_view name);
// Every other character replaced by '-', a leading '.' dropped: "case 1.nii" -> "case-1.nii".
std::string sanitize_id_part(std::string_view name);

struct Sweep {
  std::string key;                  // scene key, "surface.step"
  std::vector<std::string> values;  // as written, each a TOML value or a bare word
};
// "surface.step=1,2,4" -> {"surface.step", {"1", "2", "4"}}; commas inside [...], {...} or
// quotes do not split ("camera.position=[0,0,1],[0,0,2]"). Throws InvalidInput naming the
// text when there is no key, no value, an empty value or a repeated value.
Sweep parse_sweep(std::string_view text);

// The variants of a grid of sweeps: every combination, the first sweep varying slowest; each
// variant is its list of "key=value" overrides. One empty variant when there is no sweep.
std::vector<std::vector<std::string>> sweep_grid(const std::vector<Sweep>& sweeps);

// "surface.step=2" -> "surface.step-2": the variant's part of a task id (several joined by '+').
std::string variant_id(const std::vector<std::string>& sets);

}  // namespace colonray::study
