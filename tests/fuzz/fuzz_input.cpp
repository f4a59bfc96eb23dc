#include "tests/fuzz/fuzz_input.h"

#include <stdlib.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace colonray::fuzz {

namespace fs = std::filesystem;

InputFile::InputFile(const std::string& name) {
  std::error_code ec;
  const fs::path base = fs::is_directory("/dev/shm", ec) ? fs::path("/dev/shm") : fs::temp_directory_path();
  std::string pattern = (base / "colonray-fuzz-XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("cannot create a folder for the fuzz input");
  folder_ = pattern;
  path_ = folder_ / name;
}

InputFile::~InputFile() {
  std::error_code ec;
  fs::remove_all(folder_, ec);
}

const fs::path& InputFile::write(const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path_.c_str(), "wb");
  if (f == nullptr) throw std::runtime_error("cannot write the fuzz input " + path_.string());
  if (size > 0 && std::fwrite(data, 1, size, f) != size) {
    std::fclose(f);
    throw std::runtime_error("cannot write the fuzz input " + path_.string());
  }
  std::fclose(f);
  return path_;
}

void InputFile::write_beside(const InputFile& file, const std::string& name, const std::string& bytes) {
  std::ofstream out(file.folder() / name, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + (file.folder() / name).string());
}

}  // namespace colonray::fuzz
