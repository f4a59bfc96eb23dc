#include "src/study/task_id.h"

#include <algorithm>
#include <cctype>
#include <set>

#include "src/core/errors.h"

namespace colonray::study {

namespace {

bool id_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_';
}

std::string trim(std::string_view s) {
  std::size_t b = 0;
  std::size_t e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return std::string(s.substr(b, e - b));
}

}  // namespace

bool valid_id_part(std::string_view name) {
  return !name.empty() && name.front() != '.' && std::all_of(name.begin(), name.end(), id_char);
}

std::string sanitize_id_part(std::string_view name) {
  std::string out;
  for (char c : name) out += id_char(c) ? c : '-';
  while (!out.empty() && out.front() == '.') out.erase(out.begin());
  return out.empty() ? std::string("scan") : out;
}

Sweep parse_sweep(std::string_view text) {
  const std::size_t eq = text.find('=');
  Sweep sweep;
  sweep.key = trim(text.substr(0, eq == std::string_view::npos ? 0 : eq));
  if (eq == std::string_view::npos || sweep.key.empty()) {
    throw InvalidInput(concat("sweep \"", text, "\": expected key=v1,v2,..."));
  }
  std::string_view rest = text.substr(eq + 1);
  int depth = 0;
  char quote = 0;
  std::string current;
  auto push = [&]() {
    std::string v = trim(current);
    if (v.empty()) throw InvalidInput(concat("sweep \"", text, "\": empty value"));
    if (std::find(sweep.values.begin(), sweep.values.end(), v) != sweep.values.end()) {
      throw InvalidInput(concat("sweep \"", text, "\": value ", v, " is repeated"));
    }
    sweep.values.push_back(std::move(v));
    current.clear();
  };
  for (char c : rest) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '[' || c == '{') {
      ++depth;
    } else if (c == ']' || c == '}') {
      --depth;
    } else if (c == ',' && depth == 0) {
      push();
      continue;
    }
    current += c;
  }
  push();
  return sweep;
}

std::vector<std::vector<std::string>> sweep_grid(const std::vector<Sweep>& sweeps) {
  std::vector<std::vector<std::string>> grid{{}};
  for (const Sweep& s : sweeps) {
    std::vector<std::vector<std::string>> next;
    for (const auto& base : grid) {
      for (const std::string& v : s.values) {
        next.push_back(base);
        next.back().push_back(concat(s.key, "=", v));
      }
    }
    grid = std::move(next);
  }
  return grid;
}

std::string variant_id(const std::vector<std::string>& sets) {
  std::string out;
  for (const std::string& s : sets) {
    if (!out.empty()) out += '+';
    std::string part;
    for (char c : s) part += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_') ? c : '-';
    // Collapse runs of '-' so "[0, 0, 1]" gives "-0-0-1-" rather than dashes everywhere.
    std::string collapsed;
    for (char c : part) {
      if (c == '-' && !collapsed.empty() && collapsed.back() == '-') continue;
      collapsed += c;
    }
    while (!collapsed.empty() && collapsed.back() == '-') collapsed.pop_back();
    out += collapsed;
  }
  return out;
}

}  // namespace colonray::study
