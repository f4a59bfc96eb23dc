#include "src/study/figures.h"

#include <fstream>
#include <map>

#include "src/core/errors.h"

namespace colonray::study {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json read_json(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(concat(path.string(), ": cannot open"));
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw IoError(concat(path.string(), ": not JSON: ", e.what()));
  }
}

// JSON null (a metric without value) stays null; numbers are copied.
json number_at(const json& j, std::initializer_list<const char*> keys) {
  const json* node = &j;
  for (const char* k : keys) {
    if (!node->is_object() || !node->contains(k)) return nullptr;
    node = &(*node)[k];
  }
  return node->is_number() ? *node : json(nullptr);
}

// Width and height from a PNG's IHDR chunk.
void png_size(const fs::path& path, json& out) {
  std::ifstream in(path, std::ios::binary);
  unsigned char header[24] = {};
  if (!in.read(reinterpret_cast<char*>(header), sizeof header)) return;
  auto be32 = [&](int at) {
    return (std::uint32_t(header[at]) << 24) | (std::uint32_t(header[at + 1]) << 16) |
           (std::uint32_t(header[at + 2]) << 8) | std::uint32_t(header[at + 3]);
  };
  out["width"] = be32(16);
  out["height"] = be32(20);
}

std::string snake_kind(const std::string& kind) {
  std::string s = kind;
  for (char& c : s) {
    if (c == '-') c = '_';
  }
  return s;
}

}  // namespace

const std::vector<std::string>& figure_names(const std::string& run) {
  static const std::map<std::string, std::vector<std::string>> names = {
      {"render", {"width", "height"}},
      {"compare",
       {"image_rmse", "image_psnr_db", "image_ssim", "depth_rms_mm", "depth_p99_mm", "normal_rms_deg",
        "hit_mismatch_fraction", "mesh_render_s", "mesh_total_s", "implicit_total_s"}},
      {"candidates",
       {"candidates", "lesions", "contrast_cluster_candidates", "contrast_cluster_found", "contrast_cluster_fp",
        "contrast_cluster_sensitivity", "contrast_cluster_flat_sensitivity", "contrast_elevated_candidates",
        "contrast_elevated_found", "contrast_elevated_fp", "contrast_elevated_sensitivity",
        "contrast_elevated_flat_sensitivity"}},
      {"flythrough", {"frames"}},
      {"mesh", {"mesh_bytes"}},
  };
  static const std::vector<std::string> none;
  const auto it = names.find(run);
  return it == names.end() ? none : it->second;
}

json read_figures(const std::string& run, const fs::path& out) {
  json f = json::object();
  std::error_code ec;
  if (run == "render") {
    if (fs::exists(out / "image.png", ec)) png_size(out / "image.png", f);
  } else if (run == "compare") {
    const json m = read_json(out / "compare" / "metrics.json");
    f["image_rmse"] = number_at(m, {"image", "rmse"});
    f["image_psnr_db"] = number_at(m, {"image", "psnr_db"});
    f["image_ssim"] = number_at(m, {"image", "ssim"});
    f["depth_rms_mm"] = number_at(m, {"depth_error_mm", "rms"});
    f["depth_p99_mm"] = number_at(m, {"depth_error_mm", "p99"});
    f["normal_rms_deg"] = number_at(m, {"normal_error_deg", "rms"});
    f["hit_mismatch_fraction"] = number_at(m, {"hits", "mismatch_fraction"});
    f["mesh_render_s"] = number_at(m, {"paths", "mesh", "render_s"});
    f["mesh_total_s"] = number_at(m, {"paths", "mesh", "total_s"});
    f["implicit_total_s"] = number_at(m, {"paths", "implicit", "total_s"});
  } else if (run == "candidates") {
    const json c = read_json(out / "candidates.json");
    const json& list = c.is_object() && c.contains("candidates") ? c["candidates"] : c;
    std::map<std::string, int> by_kind = {{"contrast_cluster", 0}, {"contrast_elevated", 0}};
    int count = 0;
    if (list.is_array()) {
      for (const json& cand : list) {
        ++count;
        if (cand.is_object() && cand.contains("kind") && cand["kind"].is_string()) {
          ++by_kind[snake_kind(cand["kind"].get<std::string>())];
        }
      }
    }
    f["candidates"] = count;
    for (const auto& [k, n] : by_kind) f[k + "_candidates"] = n;
    if (fs::exists(out / "evaluation.json", ec)) {
      const json e = read_json(out / "evaluation.json");
      for (const json& d : e.value("detectors", json::array())) {
        const std::string k = snake_kind(d.value("kind", std::string("unknown")));
        f["lesions"] = number_at(d, {"sensitivity", "all", "lesions"});
        f[k + "_found"] = number_at(d, {"sensitivity", "all", "found"});
        f[k + "_fp"] = number_at(d, {"false_positives"});
        f[k + "_sensitivity"] = number_at(d, {"sensitivity", "all", "sensitivity"});
        f[k + "_flat_sensitivity"] = number_at(d, {"sensitivity", "contrast_flat", "sensitivity"});
      }
    }
  } else if (run == "flythrough") {
    int frames = 0;
    for (const auto& entry : fs::directory_iterator(out / "flythrough", ec)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("frame_", 0) == 0 && entry.path().extension() == ".png") ++frames;
    }
    f["frames"] = frames;
  } else if (run == "mesh") {
    for (const auto& entry : fs::directory_iterator(out, ec)) {
      if (entry.path().stem() == "mesh") f["mesh_bytes"] = fs::file_size(entry.path(), ec);
    }
  }
  return f;
}

}  // namespace colonray::study
