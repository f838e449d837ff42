#pragma once
/// \file input_file.hpp
/// What is wrong with a path given as an input file, in the words of the error messages: a
/// folder where a file is expected says so instead of "not found"; the readers' one way to read
/// an input file whole and to find the folder its relative paths are read against.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>

#include "common/input_error.hpp"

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

/// The whole text of the input file `path`. When input_file_problem finds it unreadable, throws
/// InputError("FAILURE: WHY"), e.g. FAILURE = "t.toml: cannot open targets file".
inline std::string read_input_file(const std::string& path, const std::string& failure) {
  if (const std::string why = input_file_problem(path); !why.empty()) throw InputError(failure + ": " + why);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The folder that relative paths inside the input file `path` are read against: its parent
/// folder, "." for a bare file name.
inline std::string input_base_dir(const std::string& path) {
  const std::filesystem::path base = std::filesystem::path(path).parent_path();
  return base.empty() ? "." : base.string();
}

}  // namespace drumcal
