// sweep.csv checks shared by the compare and experiment tests.
#pragma once

#include <algorithm>
#include <istream>
#include <string>

#include <gtest/gtest.h>

namespace colonray {

// Reads the header into `header` and returns the number of lines after it, expecting each
// to have the header's field count (values in these tests hold no quoted commas).
inline int csv_rows_like_header(std::istream& csv, std::string& header) {
  std::string line;
  std::getline(csv, header);
  const auto fields = std::count(header.begin(), header.end(), ',');
  int lines = 0;
  while (std::getline(csv, line)) {
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), fields) << line;
    ++lines;
  }
  return lines;
}

}  // namespace colonray
