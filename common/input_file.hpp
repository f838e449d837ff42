#pragma once
/// \file input_file.hpp
/// What is wrong with a path given as an input file, in the words of the error messages: a
/// folder where a file is expected says so instead of "not found".
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

namespace drumcal {

/// "" when `path` is a regular file that can be opened for reading; else "not found",
/// "is a folder, not a file", "is not a regular file" or "cannot be opened for reading".
inline std::string input_file_problem(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return "not found";
  if (fs::is_directory(st)) return "is a folder, not a file";
  if (!fs::is_regular_file(st)) return "is not a regular file";
  std::ifstream in(path, std::ios::binary);
  if (!in) return "cannot be opened for reading";
  return "";
}

}  // namespace drumcal
