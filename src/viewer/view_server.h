// The viewer's HTTP server (cpp-httplib): the page, its API and the frame stream, behind
// a random access token (docs/viewer.md lists every route).
//
// Security: binds the loopback address unless told otherwise; every request needs the
// token (query `token`, header X-Colonray-Token or the cookie the page gets), else 403;
// files are served only from the scene's folder and the bookmark folder (after resolving
// symbolic links and `..`), else 404; request bodies are bounded (413); bad view values
// are 400 with the scene reader's message.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>

#include "src/viewer/view_session.h"

namespace colonray::viewer {

inline constexpr std::size_t kMaxRequestBytes = 256 * 1024;
inline constexpr std::uintmax_t kMaxServedFileBytes = 64ull << 20;

class ViewServer {
 public:
  // Binds `address`:`port` (0: any free port). Throws IoError if it cannot.
  ViewServer(ViewSession& session, const std::string& address, int port);
  ~ViewServer();
  int port() const { return port_; }
  const std::string& token() const { return token_; }
  // http://ADDRESS:PORT/?token=TOKEN
  std::string url() const;
  // Serves until stop(); returns false if the server failed.
  bool run();
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string address_;
  int port_ = 0;
  std::string token_;
};

// Whether `relative` (as the URL gives it) names a file inside `root` once `..` and
// symbolic links are resolved; the resolved path goes to `resolved`. Exposed for tests.
bool resolve_inside(const std::filesystem::path& root, const std::string& relative, std::filesystem::path& resolved);

}  // namespace colonray::viewer
