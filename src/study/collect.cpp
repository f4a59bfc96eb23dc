#include "src/study/collect.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>

#include "features/evaluation.h"
#include "src/io/candidates_json.h"
#include "src/io/evaluation_json.h"
#include "src/core/atomic_file.h"
#include "src/core/errors.h"
#include "src/study/figures.h"
#include "src/study/svg_plot.h"
#include "src/study/task_runner.h"

namespace colonray::study {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const char* const kBaseColumns[] = {"id",        "scan",   "command", "run",    "variant",     "status",
                                    "exit_code", "failed_step", "wall_s", "cpu_s", "peak_rss_mib"};

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string html(std::string_view text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string number_text(const json& v, int digits = 9) {
  if (v.is_number_integer() || v.is_number_unsigned()) return v.dump();
  if (!v.is_number()) return "";
  std::ostringstream out;
  out << std::setprecision(digits) << v.get<double>();
  return out.str();
}

std::string fixed(double v, int digits) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(digits) << v;
  return out.str();
}

std::string percent(const Sensitivity& s) {
  const std::optional<double> v = s.value();
  if (!v) return "–";
  return concat(s.found, "/", s.lesions, " (", fixed(100.0 * *v, 0), " %)");
}

std::string tail_of(const fs::path& file, std::size_t lines) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return {};
  std::vector<std::string> all;
  std::string line;
  while (std::getline(in, line)) all.push_back(line);
  std::string out;
  for (std::size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i) out += all[i] + "\n";
  return out;
}

fs::path substitute_out(const fs::path& p, const fs::path& out) {
  std::string s = p.string();
  const std::string key = "{out}";
  if (s.rfind(key, 0) == 0) s = out.string() + s.substr(key.size());
  return s;
}

double match_radius_of(const Task& t) {
  for (const TaskStep& s : t.steps) {
    for (std::size_t i = 0; i + 1 < s.args.size(); ++i) {
      if (s.args[i] == "--match-radius") return std::stod(s.args[i + 1]);
    }
  }
  return 10.0;
}

// The Slurm output of the last submission that held `id`, if any (a killed array task
// leaves its reason there: "CANCELLED", "DUE TO TIME LIMIT", an out-of-memory kill).
fs::path slurm_output_of(const fs::path& dir, const std::string& id) {
  std::error_code ec;
  fs::path found;
  int best = -1;
  for (const auto& entry : fs::directory_iterator(dir / "slurm", ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() != ".tasks" || name.rfind("submit-", 0) != 0) continue;
    const int n = std::atoi(name.c_str() + 7);
    std::ifstream in(entry.path());
    std::string line;
    for (int index = 0; std::getline(in, line); ++index) {
      if (line != id || n < best) continue;
      // submit-<n>.job holds the job id; outputs are <job>_<index>.out.
      std::ifstream job(dir / "slurm" / concat("submit-", n, ".job"));
      std::string job_id;
      if (job >> job_id) {
        const fs::path out = dir / "slurm" / concat(job_id, "_", index, ".out");
        if (fs::exists(out, ec)) {
          found = out;
          best = n;
        }
      }
    }
  }
  return found;
}

struct Row {
  const Task* task = nullptr;
  std::string status;  // ok | failed | missing | stale
  json st;             // status.json (empty when missing)
};

void write_csv(std::ostream& out, const std::vector<Row>& rows, const std::vector<std::string>& figure_columns) {
  bool first = true;
  for (const char* c : kBaseColumns) {
    out << (first ? "" : ",") << c;
    first = false;
  }
  for (const std::string& c : figure_columns) out << "," << c;
  out << "\n";
  for (const Row& r : rows) {
    const Task& t = *r.task;
    const bool has = r.status == "ok" || r.status == "failed";
    out << csv_field(t.id) << "," << csv_field(t.scan) << "," << csv_field(t.command) << "," << t.run << ","
        << csv_field(t.variant) << "," << r.status << ",";
    if (has) {
      out << number_text(r.st.value("exit_code", json(nullptr))) << "," << csv_field(r.st.value("failed_step", ""))
          << "," << fixed(r.st.value("wall_s", 0.0), 3) << "," << fixed(r.st.value("cpu_s", 0.0), 3) << ","
          << fixed(r.st.value("peak_rss_mib", 0.0), 1);
    } else {
      out << ",,,,";
    }
    const json figures = r.status == "ok" ? r.st.value("figures", json::object()) : json::object();
    for (const std::string& c : figure_columns) {
      out << ",";
      if (figures.contains(c)) out << number_text(figures[c]);
    }
    out << "\n";
  }
}

const char* const kPalette[] = {"#1f5fb3", "#c0392b", "#27ae60", "#8e44ad", "#d35400", "#16a085", "#7f8c8d"};

}  // namespace

bool is_timing_column(const std::string& name) {
  return name == "peak_rss_mib" || (name.size() > 2 && name.compare(name.size() - 2, 2, "_s") == 0);
}

CollectSummary collect(const fs::path& dir, const Plan& plan) {
  CollectSummary summary;
  std::vector<Row> rows;
  for (const Task& t : plan.tasks) {
    TaskStatus s = task_status(dir, t);
    Row r;
    r.task = &t;
    r.st = s.status;
    switch (s.state) {
      case TaskState::kFinished: r.status = "ok"; ++summary.finished; break;
      case TaskState::kFailed: r.status = "failed"; summary.failed.push_back(t.id); break;
      case TaskState::kStale: r.status = "stale"; summary.missing.push_back(t.id); break;
      case TaskState::kMissing: r.status = "missing"; summary.missing.push_back(t.id); break;
    }
    rows.push_back(std::move(r));
  }
  summary.tasks = rows.size();
  // Figure columns: those of the commands in the plan, in the fixed command order.
  std::vector<std::string> figure_columns;
  for (const char* run : kStudyCommands) {
    const bool used = std::any_of(plan.tasks.begin(), plan.tasks.end(), [&](const Task& t) { return t.run == run; });
    if (!used) continue;
    for (const std::string& f : figure_names(run)) {
      if (std::find(figure_columns.begin(), figure_columns.end(), f) == figure_columns.end()) figure_columns.push_back(f);
    }
  }
  std::ostringstream csv;
  write_csv(csv, rows, figure_columns);

  // ---- report.html ----
  std::ostringstream page;
  page << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>colonray study " << html(plan.name)
       << "</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:1100px}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}"
          "th{background:#eee}td.l,th.l{text-align:left}pre{background:#f6f6f6;padding:8px;overflow-x:auto;"
          "font-size:12px}.bad{color:#b00}</style></head><body>\n";
  page << "<h1>Study " << html(plan.name) << "</h1>\n<p>Manifest <code>" << html(plan.manifest.string())
       << "</code>: " << summary.tasks << " tasks, " << plan.scans.size() << " scans; " << summary.finished
       << " finished, " << summary.failed.size() << " failed, " << summary.missing.size()
       << " not finished (missing or stale). Every number below is over the finished tasks only; "
          "<code>results.csv</code> has one row per task.</p>\n";

  // Lesion detection: per candidates command and variant, across the scans with truth.
  std::map<std::pair<std::string, std::string>, std::vector<const Row*>> detection;
  for (const Row& r : rows) {
    if (r.task->run == "candidates" && r.status == "ok" && !r.task->truth.empty()) {
      detection[{r.task->command, r.task->variant}].push_back(&r);
    }
  }
  if (!detection.empty()) page << "<h2>Lesion detection across scans</h2>\n";
  for (const auto& [key, group] : detection) {
    std::vector<EvaluationScan> scans;
    std::vector<EvaluationResult> results;
    double radius = 10.0;
    try {
      for (const Row* r : group) {
        const fs::path out = task_dir(dir, r->task->id);
        radius = match_radius_of(*r->task);
        EvaluationScan scan{read_candidates_json(out / "candidates.json"),
                            read_evaluation_truth_json(substitute_out(r->task->truth, out))};
        results.push_back(evaluate(scan.candidates, scan.truth, radius));
        scans.push_back(std::move(scan));
      }
    } catch (const Error& e) {
      page << "<p class=\"bad\">" << html(key.first) << ": cannot read a finished task: " << html(e.what()) << "</p>\n";
      continue;
    }
    const EvaluationResult merged = merge_evaluations(results);
    page << "<h3>" << html(key.first) << (key.second.empty() ? "" : " — " + html(key.second)) << "</h3>\n<p>"
         << scans.size() << " scans, match radius " << radius << " mm.</p>\n<table><tr><th class=\"l\">detector</th>"
         << "<th>candidates</th><th>true positives</th><th>FP per scan</th><th>contrast-covered flat</th>"
            "<th>all lesions</th>";
    std::vector<std::string> kinds;
    if (!merged.detectors.empty()) {
      for (const auto& [k, s] : merged.detectors.front().per_lesion_kind) kinds.push_back(k);
    }
    for (const std::string& k : kinds) page << "<th>" << html(k) << "</th>";
    page << "</tr>\n";
    for (const DetectorEvaluation& d : merged.detectors) {
      page << "<tr><td class=\"l\">" << candidate_kind_name(d.kind) << "</td><td>" << d.candidates << "</td><td>"
           << d.true_positives << "</td><td>" << fixed(merged.false_positives_per_scan(d.kind), 2) << "</td><td>"
           << percent(d.contrast_flat) << "</td><td>" << percent(d.all_lesions) << "</td>";
      for (const std::string& k : kinds) {
        const auto it = d.per_lesion_kind.find(k);
        page << "<td>" << (it == d.per_lesion_kind.end() ? std::string("–") : percent(it->second)) << "</td>";
      }
      page << "</tr>\n";
    }
    page << "</table>\n";
    const std::vector<FrocPoint> froc = froc_curve(scans, radius);
    SvgPlot plot{"FROC across scans", "false positives per scan", "sensitivity (all lesions)", {}};
    int color = 0;
    for (CandidateKind kind : kCandidateKinds) {
      SvgSeries s{std::string(candidate_kind_name(kind)), kPalette[color++ % 7], true, {}};
      s.points.push_back({0.0, 0.0});
      for (const FrocPoint& p : froc) {
        if (p.kind != kind) continue;
        if (const std::optional<double> v = p.all_lesions.value()) s.points.push_back({p.false_positives_per_scan, *v});
      }
      if (s.points.size() > 1) plot.series.push_back(std::move(s));
    }
    if (!plot.series.empty()) page << svg_plot(plot) << "\n";
  }

  // Sweeps: error against run time across scans, one series per variant.
  std::map<std::string, std::vector<const Row*>> sweeps;
  for (const Row& r : rows) {
    if (r.task->run == "compare" && r.status == "ok" && !r.task->variant.empty()) sweeps[r.task->command].push_back(&r);
  }
  if (!sweeps.empty()) page << "<h2>Sweeps: error against run time across scans</h2>\n";
  for (const auto& [command, group] : sweeps) {
    std::map<std::string, std::vector<const Row*>> by_variant;
    std::vector<std::string> order;
    for (const Row* r : group) {
      if (!by_variant.count(r->task->variant)) order.push_back(r->task->variant);
      by_variant[r->task->variant].push_back(r);
    }
    SvgPlot plot{concat(command, ": image RMSE against mesh-path time"), "mesh path total, s",
                 "image RMSE (mesh against implicit)", {}};
    page << "<h3>" << html(command) << "</h3>\n<table><tr><th class=\"l\">variant</th><th>scans</th>"
         << "<th>image RMSE (mean)</th><th>depth RMS mm (mean)</th><th>hit mismatch (mean)</th>"
            "<th>mesh total s (mean)</th><th>implicit total s (mean)</th></tr>\n";
    int color = 0;
    for (const std::string& v : order) {
      SvgSeries s{v, kPalette[color++ % 7], false, {}};
      double sums[5] = {0, 0, 0, 0, 0};
      int counts[5] = {0, 0, 0, 0, 0};
      const char* keys[5] = {"image_rmse", "depth_rms_mm", "hit_mismatch_fraction", "mesh_total_s", "implicit_total_s"};
      for (const Row* r : by_variant[v]) {
        const json f = r->st.value("figures", json::object());
        for (int k = 0; k < 5; ++k) {
          if (f.contains(keys[k]) && f[keys[k]].is_number()) {
            sums[k] += f[keys[k]].get<double>();
            ++counts[k];
          }
        }
        if (f.contains("mesh_total_s") && f["mesh_total_s"].is_number() && f.contains("image_rmse") &&
            f["image_rmse"].is_number()) {
          s.points.push_back({f["mesh_total_s"].get<double>(), f["image_rmse"].get<double>()});
        }
      }
      page << "<tr><td class=\"l\">" << html(v) << "</td><td>" << by_variant[v].size() << "</td>";
      for (int k = 0; k < 5; ++k) {
        page << "<td>" << (counts[k] ? number_text(json(sums[k] / counts[k]), 4) : std::string("–")) << "</td>";
      }
      page << "</tr>\n";
      if (!s.points.empty()) plot.series.push_back(std::move(s));
    }
    page << "</table>\n";
    if (!plot.series.empty()) page << svg_plot(plot) << "\n";
  }

  // Timing and memory per command.
  page << "<h2>Timing and memory per command</h2>\n<table><tr><th class=\"l\">command</th><th>finished</th>"
          "<th>wall s (mean)</th><th>wall s (max)</th><th>CPU s (mean)</th><th>CPU s (total)</th>"
          "<th>peak RSS MiB (max)</th></tr>\n";
  for (const CommandSpec& c : plan.commands) {
    int n = 0;
    double wall = 0, wall_max = 0, cpu = 0, rss = 0;
    for (const Row& r : rows) {
      if (r.task->command != c.name || r.status != "ok") continue;
      ++n;
      const double w = r.st.value("wall_s", 0.0);
      wall += w;
      wall_max = std::max(wall_max, w);
      cpu += r.st.value("cpu_s", 0.0);
      rss = std::max(rss, r.st.value("peak_rss_mib", 0.0));
    }
    page << "<tr><td class=\"l\">" << html(c.name) << " (" << c.run << ")</td><td>" << n << "</td>";
    if (n) {
      page << "<td>" << fixed(wall / n, 2) << "</td><td>" << fixed(wall_max, 2) << "</td><td>" << fixed(cpu / n, 2)
           << "</td><td>" << fixed(cpu, 2) << "</td><td>" << fixed(rss, 1) << "</td>";
    } else {
      page << "<td>–</td><td>–</td><td>–</td><td>–</td><td>–</td>";
    }
    page << "</tr>\n";
  }
  page << "</table>\n";

  // Failed and unfinished tasks.
  if (!summary.failed.empty() || !summary.missing.empty()) {
    page << "<h2 class=\"bad\">Failed and unfinished tasks</h2>\n";
    for (const Row& r : rows) {
      if (r.status == "ok") continue;
      page << "<h3>" << html(r.task->id) << " — " << r.status << "</h3>\n";
      if (r.status == "failed") {
        page << "<p>" << html(r.st.value("error", "")) << "; <code>" << html(task_dir(dir, r.task->id).string())
             << "/log.txt</code></p>\n<details open><summary>end of log.txt</summary><pre>"
             << html(tail_of(task_dir(dir, r.task->id) / "log.txt", 40)) << "</pre></details>\n";
      } else {
        page << "<p>"
             << (r.status == "stale" ? "finished for an earlier version of the manifest or scene; a re-run redoes it."
                                     : "no result: not run yet, still running, or killed before it finished.")
             << "</p>\n";
        const fs::path slurm_out = slurm_output_of(dir, r.task->id);
        if (!slurm_out.empty()) {
          page << "<details open><summary>" << html(slurm_out.filename().string()) << "</summary><pre>"
               << html(tail_of(slurm_out, 20)) << "</pre></details>\n";
        }
      }
    }
  }
  page << "</body></html>\n";

  OutputTransaction out;
  const fs::path csv_path = out.add(dir / "results.csv");
  const fs::path html_path = out.add(dir / "report.html");
  for (const auto& [path, text] : {std::pair{csv_path, csv.str()}, std::pair{html_path, page.str()}}) {
    std::ofstream file(path, std::ios::binary);
    file << text;
    file.close();
    if (!file) throw IoError(concat(path.string(), ": write failed"));
  }
  out.commit();
  return summary;
}

}  // namespace colonray::study
