// Runs the colonray executable (COLONRAY_BINARY, a compile definition of every test) in a
// folder through the shell, for the end-to-end tests of the command line.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace colonray {

struct CliResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// `colonray <args>` in `dir`; exit_code -1 if it did not exit normally.
inline CliResult run_colonray(const std::string& args, const std::filesystem::path& dir) {
  const std::string command = "cd '" + dir.string() + "' && '" + COLONRAY_BINARY + "' " + args + " 2>&1";
  CliResult r;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), static_cast<int>(buffer.size()), pipe)) r.output += buffer.data();
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace colonray
