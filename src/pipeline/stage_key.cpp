#include "src/pipeline/stage_key.h"

#include <iomanip>
#include <sstream>

namespace colonray::stage_key_detail {

void write_number(std::string& out, double v) {
  // 17 significant digits tell every two doubles apart.
  std::ostringstream text;
  text << std::setprecision(17) << v;
  out += text.str();
}

void write_string(std::string& out, std::string_view s) {
  std::ostringstream text;
  text << std::quoted(s);
  out += text.str();
}

}  // namespace colonray::stage_key_detail
