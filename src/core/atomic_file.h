// Output files appear whole or not at all.
//
// Every writer in colonray writes to a temporary file beside the target and renames
// it into place only after the write succeeded, so bad input or a crash never leaves
// a partial image, mesh or volume behind.
#pragma once

#include <filesystem>
#include <vector>

namespace colonray {

class AtomicOutput {
 public:
  // Creates the parent folder of `target` if needed (throws IoError if it cannot).
  explicit AtomicOutput(std::filesystem::path target);
  ~AtomicOutput();  // removes the temporary unless commit() succeeded
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  // Where to write: ".<stem>.partial-<pid>-<n><ext>" in the target's folder; it keeps
  // the extension so libraries that pick a format by extension still work.
  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& target() const { return target_; }
  // Renames the temporary onto the target; throws IoError if the temporary is missing
  // or the rename fails.
  void commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

// The outputs of one command, all or nothing: a command that writes an image, its AOVs
// and its legend (or a volume and its truth) leaves either all of them or none, also
// when the last one fails after the first ones were written.
//
//   OutputTransaction out;
//   write_color_image(out.add(image), film);     // every target added before any rename
//   write_aov_exr(out.add(exr), film);
//   out.commit();                               // all renamed into place, or none
//
// add() creates the missing folders of the target (and remembers which); a target that is
// an existing folder where a file goes (or a file where a folder goes) is an IoError at
// add(), before anything is written. commit() moves existing targets aside first and
// restores them if any rename fails, so an overwrite is all-or-nothing too. Without
// commit(), the destructor removes every temporary and every folder add() created.
class OutputTransaction {
 public:
  enum class Kind { kFile, kFolder };
  OutputTransaction() = default;
  ~OutputTransaction();
  OutputTransaction(const OutputTransaction&) = delete;
  OutputTransaction& operator=(const OutputTransaction&) = delete;

  // The path to write `target` to now (".<stem>.partial-<pid>-<n><ext>" beside it).
  // Throws IoError naming the target if its folder cannot be created or it is a folder
  // (kFile) or a file (kFolder) already.
  std::filesystem::path add(const std::filesystem::path& target, Kind kind = Kind::kFile);
  // Renames every temporary onto its target; throws IoError naming the target that failed,
  // with every target as it was before.
  void commit();

 private:
  struct Entry {
    std::filesystem::path target;
    std::filesystem::path temp;
    std::filesystem::path backup;  // where an existing target waits during commit()
  };
  std::vector<Entry> entries_;
  std::vector<std::filesystem::path> created_folders_;  // outermost first
  bool committed_ = false;
};

}  // namespace colonray
