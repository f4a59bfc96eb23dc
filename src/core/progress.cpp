#include "src/core/progress.h"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iomanip>
#include <sstream>

#include "src/core/errors.h"

namespace colonray {

bool stderr_is_terminal() { return ::isatty(STDERR_FILENO) == 1; }

double process_cpu_seconds() {
  timespec t{};
  if (::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t) != 0) return 0.0;
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

Progress::Progress(std::string label, std::size_t total)
    : Progress(std::move(label), total, stderr_is_terminal()) {}

Progress::Progress(std::string label, std::size_t total, bool enabled)
    : label_(std::move(label)),
      total_(total == 0 ? 1 : total),
      enabled_(enabled),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { finish(); }

void Progress::advance(std::size_t n) {
  const std::size_t done = done_.fetch_add(n, std::memory_order_relaxed) + n;
  if (!enabled_) return;
  const long long now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::steady_clock::now() - start_)
                            .count();
  long long next = next_draw_ns_.load(std::memory_order_relaxed);
  if (now < next) return;
  if (!next_draw_ns_.compare_exchange_strong(next, now + 100'000'000LL)) return;
  draw(done, false);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) draw(total_, true);
}

void Progress::draw(std::size_t done, bool final_line) {
  std::lock_guard lock(draw_mutex_);
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fraction = std::min(1.0, static_cast<double>(done) / static_cast<double>(total_));
  std::ostringstream line;
  line << '\r' << label_ << "  " << std::setw(3) << static_cast<int>(fraction * 100.0) << "%  "
       << std::fixed << std::setprecision(1) << elapsed << " s";
  if (!final_line && fraction > 0.02) {
    line << ", about " << elapsed * (1.0 - fraction) / fraction << " s left";
  }
  line << "\x1b[K";  // clear to the end of the line
  if (final_line) line << '\n';
  std::fputs(line.str().c_str(), stderr);
  std::fflush(stderr);
}

void Timings::add(std::string stage, double seconds, std::string note) {
  std::lock_guard lock(mutex_);
  entries_.push_back({std::move(stage), seconds, std::move(note)});
}

std::vector<Timings::Entry> Timings::entries() const {
  std::lock_guard lock(mutex_);
  return entries_;
}

double Timings::total_seconds() const {
  std::lock_guard lock(mutex_);
  double total = 0.0;
  for (const Entry& e : entries_) total += e.seconds;
  return total;
}

std::vector<Timings::Entry> Timings::merged() const {
  const std::vector<Entry> all = entries();
  std::vector<Entry> out;
  std::vector<int> computed;  // entries not noted "reused"
  std::vector<int> reused;
  for (const Entry& e : all) {
    auto it = std::find_if(out.begin(), out.end(), [&](const Entry& o) { return o.stage == e.stage; });
    std::size_t i = static_cast<std::size_t>(it - out.begin());
    if (it == out.end()) {
      out.push_back(e);
      computed.push_back(0);
      reused.push_back(0);
    } else {
      it->seconds += e.seconds;
    }
    ++(e.note == "reused" ? reused : computed)[i];
  }
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (computed[i] + reused[i] <= 1) continue;
    out[i].note = reused[i] == 0 ? concat(computed[i], " runs")
                                 : concat(computed[i], computed[i] == 1 ? " run, " : " runs, ", reused[i], " reused");
  }
  return out;
}

void Timings::print(std::ostream& out, const std::string& title, bool merge, const std::string& total_note) const {
  const std::vector<Entry> all = merge ? merged() : entries();
  std::size_t width = 5;
  for (const Entry& e : all) width = std::max(width, e.stage.size());
  out << title << ":\n";
  double total = 0.0;
  for (const Entry& e : all) {
    out << "  " << std::left << std::setw(static_cast<int>(width)) << e.stage << std::right
        << std::fixed << std::setprecision(3) << std::setw(9) << e.seconds << " s";
    if (!e.note.empty()) out << "  (" << e.note << ")";
    out << '\n';
    total += e.seconds;
  }
  out << "  " << std::left << std::setw(static_cast<int>(width)) << "total" << std::right
      << std::fixed << std::setprecision(3) << std::setw(9) << total << " s";
  if (!total_note.empty()) out << "  (" << total_note << ")";
  out << '\n';
}

}  // namespace colonray
