#pragma once
/// Internal helpers of cpp/urdf (not part of the public API): error construction and file reading.
#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <string>

#include "urdf/model.hpp"

namespace ea::urdf::detail {

/// Throws FileFormatError("<argument>: <file>: <problem>").
[[noreturn]] inline void fail(const std::string& argument, const std::string& file, const std::string& problem) {
  throw FileFormatError(argument + ": " + file + ": " + problem);
}

/// Reads a whole file (binary); false when it cannot be opened or read.
inline bool read_file(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  out = ss.str();
  return static_cast<bool>(in) || in.eof();
}

/// ASCII lower case.
inline std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace ea::urdf::detail
