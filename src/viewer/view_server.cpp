#include "src/viewer/view_server.h"

#include <fstream>
#include <random>
#include <sstream>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "src/core/errors.h"
#include "src/viewer/embedded_files.h"

namespace colonray::viewer {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string random_token() {
  std::random_device rd;
  std::string t;
  static const char* hex = "0123456789abcdef";
  for (int i = 0; i < 32; ++i) t += hex[rd() % 16];
  return t;
}

bool same_token(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned>(a[i] ^ b[i]);
  return diff == 0;
}

std::string cookie_token(const httplib::Request& req) {
  const std::string cookies = req.get_header_value("Cookie");
  const std::string name = "colonray_token=";
  for (std::size_t p = cookies.find(name); p != std::string::npos; p = cookies.find(name, p + 1)) {
    if (p == 0 || cookies[p - 1] == ' ' || cookies[p - 1] == ';') {
      const std::size_t b = p + name.size();
      return cookies.substr(b, cookies.find(';', b) - b);
    }
  }
  return {};
}

void send_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void send_error(httplib::Response& res, int status, const std::string& message) {
  send_json(res, status, json{{"error", message}});
}

// Runs `work`, turning colonray's exceptions into HTTP errors.
template <typename F>
void guarded(httplib::Response& res, F&& work) {
  try {
    work();
  } catch (const json::exception& e) {
    send_error(res, 400, concat("request: not valid JSON (", e.what(), ")"));
  } catch (const InvalidInput& e) {  // SceneError too
    send_error(res, 400, e.what());
  } catch (const IoError& e) {
    send_error(res, 404, e.what());
  } catch (const std::exception& e) {
    send_error(res, 500, e.what());
  }
}

// [4-byte big-endian header length][header JSON][images, in header order]
std::string encode_message(const FrameMessage& m) {
  json header{{"level", m.level},
              {"samples", m.samples},
              {"target_samples", m.target_samples},
              {"final", m.final},
              {"render_ms", m.render_ms},
              {"cpu_ms", m.cpu_ms},
              {"encode_ms", m.encode_ms},
              {"position", {m.position.x, m.position.y, m.position.z}},
              {"look_at", {m.look_at.x, m.look_at.y, m.look_at.z}},
              {"up", {m.up.x, m.up.y, m.up.z}}};
  json images = json::array();
  for (const FrameImage& i : m.images) {
    images.push_back({{"label", i.label}, {"bytes", i.png.size()}, {"type", i.jpeg ? "image/jpeg" : "image/png"}});
  }
  header["images"] = images;
  if (m.metrics) header["metrics"] = *m.metrics;
  const std::string h = header.dump();
  std::string out;
  const auto n = static_cast<std::uint32_t>(h.size());
  out += static_cast<char>((n >> 24) & 0xff);
  out += static_cast<char>((n >> 16) & 0xff);
  out += static_cast<char>((n >> 8) & 0xff);
  out += static_cast<char>(n & 0xff);
  out += h;
  for (const FrameImage& i : m.images) out += i.png;
  return out;
}

}  // namespace

bool resolve_inside(const fs::path& root, const std::string& relative, fs::path& resolved) {
  if (relative.empty() || relative.find('\0') != std::string::npos) return false;
  const fs::path rel(relative);
  if (rel.is_absolute()) return false;
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(root, ec);
  if (ec) return false;
  const fs::path p = fs::weakly_canonical(base / rel, ec);
  if (ec) return false;
  const fs::path inside = p.lexically_relative(base);
  if (inside.empty() || *inside.begin() == ".." || inside == ".") return false;
  resolved = p;
  return true;
}

struct ViewServer::Impl {
  httplib::Server server;
  std::mutex current_mutex;
  std::shared_ptr<std::atomic<bool>> current;  // the cancel flag of the newest frame stream
};

ViewServer::ViewServer(ViewSession& session, const std::string& address, int port)
    : impl_(std::make_unique<Impl>()), address_(address), token_(random_token()) {
  httplib::Server& svr = impl_->server;
  svr.set_payload_max_length(kMaxRequestBytes);
  svr.set_read_timeout(10, 0);
  svr.set_keep_alive_max_count(1000);

  svr.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Referrer-Policy", "no-referrer");
    const std::string query = req.has_param("token") ? req.get_param_value("token") : std::string();
    const std::string header = req.get_header_value("X-Colonray-Token");
    if (same_token(query, token_) || same_token(header, token_) || same_token(cookie_token(req), token_)) {
      if (!query.empty()) {
        res.set_header("Set-Cookie", concat("colonray_token=", token_, "; Path=/; HttpOnly; SameSite=Strict"));
      }
      return httplib::Server::HandlerResponse::Unhandled;
    }
    send_error(res, 403, "forbidden: the access token is missing or wrong (use the URL colonray view printed)");
    return httplib::Server::HandlerResponse::Handled;
  });

  const auto serve_embedded = [](const std::string& name, httplib::Response& res) {
    const EmbeddedFile* f = find_embedded_file(name);
    if (!f) return send_error(res, 404, concat("no such page file: ", name));
    res.set_header("Content-Security-Policy",
                   "default-src 'self'; img-src 'self' blob: data:; style-src 'self'; script-src 'self'; "
                   "connect-src 'self'; frame-ancestors 'none'");
    res.set_content(std::string(f->content), std::string(f->content_type).c_str());
  };
  svr.Get("/", [serve_embedded](const httplib::Request&, httplib::Response& res) { serve_embedded("index.html", res); });
  svr.Get(R"(/(index\.html|viewer\.js|viewer\.css))", [serve_embedded](const httplib::Request& req, httplib::Response& res) {
    serve_embedded(req.matches[1], res);
  });

  svr.Get("/api/session", [&session](const httplib::Request&, httplib::Response& res) {
    guarded(res, [&] { send_json(res, 200, session.session_json()); });
  });

  svr.Post("/api/frame", [this, &session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      const ViewRequest request = parse_view_request(json::parse(req.body));
      (void)session.view_text(request);  // a bad value is a 400 before the stream starts
      auto flag = std::make_shared<std::atomic<bool>>(false);
      {
        std::lock_guard<std::mutex> lock(impl_->current_mutex);
        if (impl_->current) impl_->current->store(true);  // a new input cancels the old view
        impl_->current = flag;
      }
      res.set_chunked_content_provider("application/octet-stream",
                                       [&session, request, flag](std::size_t, httplib::DataSink& sink) {
        try {
          session.render(request, *flag, [&](const FrameMessage& m) {
            const std::string bytes = encode_message(m);
            if (!sink.is_writable() || !sink.write(bytes.data(), bytes.size())) {
              flag->store(true);
              return false;
            }
            return true;
          });
        } catch (const std::exception& e) {
          FrameMessage error;  // reported in-band: the status line is already sent
          const std::string h = json{{"error", e.what()}}.dump();
          std::string out(4, '\0');
          const auto n = static_cast<std::uint32_t>(h.size());
          for (int i = 0; i < 4; ++i) out[static_cast<std::size_t>(i)] = static_cast<char>((n >> (24 - 8 * i)) & 0xff);
          out += h;
          sink.write(out.data(), out.size());
        }
        sink.done();
        return true;
      });
    });
  });

  svr.Get("/api/bookmarks", [&session](const httplib::Request&, httplib::Response& res) {
    guarded(res, [&] { send_json(res, 200, session.list_bookmarks()); });
  });
  svr.Post("/api/bookmarks", [&session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      const json body = json::parse(req.body);
      if (!body.is_object() || !body.contains("name") || !body["name"].is_string() || !body.contains("view")) {
        throw InvalidInput("bookmark: expected {\"name\": \"...\", \"view\": {...}}");
      }
      const fs::path file = session.save_bookmark(body["name"].get<std::string>(), parse_view_request(body["view"]));
      send_json(res, 200, json{{"file", file.string()}, {"bookmarks", session.list_bookmarks()}});
    });
  });
  svr.Get("/api/bookmark", [&session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] { send_json(res, 200, session.load_bookmark(req.get_param_value("name"))); });
  });

  // Files of the scene's folder and of the bookmark folder, nothing else.
  svr.Get(R"(/files/(scene|bookmarks)/(.+))", [&session](const httplib::Request& req, httplib::Response& res) {
    guarded(res, [&] {
      const fs::path root = req.matches[1] == "scene" ? session.scene_folder() : session.bookmark_folder();
      fs::path file;
      std::error_code ec;
      if (!resolve_inside(root, req.matches[2], file) || !fs::is_regular_file(file, ec)) {
        return send_error(res, 404, concat("not served: ", std::string(req.matches[2]).substr(0, 200),
                                           " is not a file inside ", root.string()));
      }
      if (fs::file_size(file, ec) > kMaxServedFileBytes) return send_error(res, 413, "file too large to serve");
      std::ifstream in(file, std::ios::binary);
      std::ostringstream s;
      s << in.rdbuf();
      const std::string ext = file.extension().string();
      const char* type = ext == ".png" ? "image/png" : ext == ".toml" || ext == ".json" ? "text/plain; charset=utf-8"
                                                                                        : "application/octet-stream";
      res.set_content(s.str(), type);
    });
  });

  if (port == 0) {
    port_ = svr.bind_to_any_port(address);
    if (port_ <= 0) throw IoError(concat("colonray view: cannot bind ", address, " (any port)"));
  } else {
    if (!svr.bind_to_port(address, port)) throw IoError(concat("colonray view: cannot bind ", address, ":", port));
    port_ = port;
  }
}

ViewServer::~ViewServer() = default;

std::string ViewServer::url() const {
  const std::string host = address_.find(':') != std::string::npos ? concat("[", address_, "]") : address_;
  return concat("http://", host, ":", port_, "/?token=", token_);
}

bool ViewServer::run() { return impl_->server.listen_after_bind(); }
void ViewServer::stop() { impl_->server.stop(); }

}  // namespace colonray::viewer
