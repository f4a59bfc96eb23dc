// Output files appear whole or not at all.
//
// Every writer in colonray writes to a temporary file beside the target and renames
// it into place only after the write succeeded, so bad input or a crash never leaves
// a partial image, mesh or volume behind.
#pragma once

#include <filesystem>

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

}  // namespace colonray
