#include "src/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <system_error>

#include "src/core/errors.h"

namespace colonray {

namespace fs = std::filesystem;

namespace {

std::atomic<unsigned> g_counter{0};

// ".<stem>.<what>-<pid>-<n><extensions>" beside `target`. Every extension is kept
// (".nii.gz", not ".gz") so that writers choosing the format by extension still work.
fs::path sibling(const fs::path& target, const char* what) {
  const std::string name = target.filename().string();
  const std::size_t dot = name.find('.', 1);
  const std::string stem = dot == std::string::npos ? name : name.substr(0, dot);
  const std::string extensions = dot == std::string::npos ? "" : name.substr(dot);
  return target.parent_path() /
         concat(".", stem, ".", what, "-", ::getpid(), "-", g_counter.fetch_add(1), extensions);
}

}  // namespace

AtomicOutput::AtomicOutput(fs::path target) : target_(std::move(target)) {
  const fs::path parent = target_.parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) {
      throw IoError(concat(target_.string(), ": cannot create folder ", parent.string(), ": ",
                           ec.message()));
    }
  }
  temp_ = sibling(target_, "partial");
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);  // best effort: nothing to report from a destructor
  }
}

void AtomicOutput::commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) {
    throw IoError(concat(target_.string(), ": nothing was written"));
  }
  fs::rename(temp_, target_, ec);
  if (ec) {
    throw IoError(concat(target_.string(), ": cannot move the finished file into place: ",
                         ec.message()));
  }
  committed_ = true;
}

fs::path OutputTransaction::add(const fs::path& target, Kind kind) {
  std::error_code ec;
  const fs::file_status status = fs::status(target, ec);
  if (kind == Kind::kFile && fs::is_directory(status)) {
    throw IoError(concat(target.string(), ": is a folder; cannot write the file there"));
  }
  if (kind == Kind::kFolder && fs::exists(status) && !fs::is_directory(status)) {
    throw IoError(concat(target.string(), ": is a file; cannot write the folder there"));
  }
  // The folders to create, outermost first, so that a rollback removes exactly them.
  std::vector<fs::path> missing;
  for (fs::path p = target.parent_path(); !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    missing.insert(missing.begin(), p);
    if (p == p.parent_path()) break;
  }
  for (const fs::path& folder : missing) {
    if (!fs::create_directory(folder, ec) && ec) {
      throw IoError(concat(target.string(), ": cannot create folder ", folder.string(), ": ", ec.message()));
    }
    created_folders_.push_back(folder);
  }
  if (!target.parent_path().empty() && !fs::is_directory(target.parent_path(), ec)) {
    throw IoError(concat(target.string(), ": ", target.parent_path().string(), " is not a folder"));
  }
  entries_.push_back({target, sibling(target, "partial"), {}});
  return entries_.back().temp;
}

void OutputTransaction::commit() {
  std::error_code ec;
  for (const Entry& e : entries_) {
    if (!fs::exists(e.temp, ec)) throw IoError(concat(e.target.string(), ": nothing was written"));
    // The target may have changed since add(): never replace a folder by a file or back.
    if (fs::exists(e.target, ec) && fs::is_directory(e.target, ec) != fs::is_directory(e.temp, ec)) {
      throw IoError(concat(e.target.string(), fs::is_directory(e.target, ec) ? ": is a folder" : ": is a file",
                           "; cannot put the output there"));
    }
  }
  // Phase 1: move existing targets aside. Phase 2: move the temporaries in. A failure
  // in either undoes what was done, in reverse.
  std::size_t aside = 0;
  std::size_t placed = 0;
  const auto undo = [&] {
    for (std::size_t i = placed; i-- > 0;) fs::rename(entries_[i].target, entries_[i].temp, ec);
    for (std::size_t i = aside; i-- > 0;) {
      if (!entries_[i].backup.empty()) fs::rename(entries_[i].backup, entries_[i].target, ec);
    }
  };
  for (; aside < entries_.size(); ++aside) {
    Entry& e = entries_[aside];
    if (!fs::exists(e.target, ec)) continue;
    e.backup = sibling(e.target, "previous");
    fs::rename(e.target, e.backup, ec);
    if (ec) {
      const std::string why = ec.message();
      e.backup.clear();
      undo();
      throw IoError(concat(e.target.string(), ": cannot replace the existing file: ", why));
    }
  }
  for (; placed < entries_.size(); ++placed) {
    const Entry& e = entries_[placed];
    fs::rename(e.temp, e.target, ec);
    if (ec) {
      const std::string why = ec.message();
      undo();
      throw IoError(concat(e.target.string(), ": cannot move the finished file into place: ", why));
    }
  }
  for (const Entry& e : entries_) {
    if (!e.backup.empty()) fs::remove_all(e.backup, ec);  // best effort: the new outputs are in place
  }
  committed_ = true;
}

OutputTransaction::~OutputTransaction() {
  if (committed_) return;
  std::error_code ec;
  for (const Entry& e : entries_) fs::remove_all(e.temp, ec);  // best effort, as ~AtomicOutput
  for (auto it = created_folders_.rbegin(); it != created_folders_.rend(); ++it) fs::remove(*it, ec);
}

}  // namespace colonray
