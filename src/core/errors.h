// Typed exceptions for colonray.
//
// Two kinds of failure (STYLE.md): bad input at a boundary throws one of the
// exceptions below, whose message names the file, key or line and says what was
// expected; broken internal invariants throw InternalError through CHECK (check.h).
// Nothing fails quietly.
#pragma once

#include <exception>
#include <new>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace colonray {

// Base of every exception colonray throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A value given by the user (argument, option, scene value, data) is not acceptable.
class InvalidInput : public Error {
 public:
  using Error::Error;
};

// A scene file or a --set override is wrong; the message starts with "file:line:column".
class SceneError : public InvalidInput {
 public:
  using InvalidInput::InvalidInput;
};

// Reading or writing a file failed, or a file is malformed; the message names the file.
class IoError : public Error {
 public:
  using Error::Error;
};

// An internal invariant does not hold: a bug in colonray, never the user's fault.
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

// The command line's exit codes (docs/cli.md) and the one line it prints for an exception
// that ends a command: InvalidInput (SceneError too) is bad input, InternalError a bug,
// everything else (IoError, std::bad_alloc, ...) a runtime or I/O failure.
inline constexpr int kExitSuccess = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitInternal = 3;
struct ExitReport {
  int code = kExitFailure;
  std::string message;  // "colonray: error: ..." or "colonray: internal error (please report): ..."
};
ExitReport exit_report(const std::exception& e);

// Concatenates any streamable values into a string: concat("got ", n, " voxels").
template <typename... Args>
std::string concat(Args&&... args) {
  std::ostringstream out;
  (out << ... << std::forward<Args>(args));
  return out.str();
}

}  // namespace colonray
