#pragma once
/// \file cli_run.hpp
/// Running the drumcal executable from a test: the command from the source root with stdout and
/// stderr captured in files of a scratch folder, and that scratch folder.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace test_support {

struct CliRun {
  int status;  ///< exit status, -1 when the process did not exit normally
  std::string out, err;
};

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// `drumcal ARGS` run in DRUMCAL_SOURCE_ROOT; its output goes to dir/stdout.txt and dir/stderr.txt.
inline CliRun run_cli(const std::string& args, const std::filesystem::path& dir) {
  const std::string cmd = "cd \"" + std::string(DRUMCAL_SOURCE_ROOT) + "\" && \"" + std::string(DRUMCAL_BINARY) +
                          "\" " + args + " >\"" + (dir / "stdout.txt").string() + "\" 2>\"" +
                          (dir / "stderr.txt").string() + "\"";
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(dir / "stdout.txt"), slurp(dir / "stderr.txt")};
}

/// The exit status and the output (stdout and stderr together) of a run in a folder.
struct DirRun {
  int status = -1;  ///< exit status, -1 when the process did not exit normally
  std::string out;
};

/// `drumcal ARGS` run in `dir`, so that relative paths in ARGS resolve there.
inline DirRun run_in(const std::filesystem::path& dir, const std::string& args) {
  const std::string cmd = "cd \"" + dir.string() + "\" && " + DRUMCAL_BINARY + " " + args + " 2>&1";
  DirRun o;
  FILE* p = ::popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) o.out.append(buf, n);
  const int rc = ::pclose(p);
  o.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  return o;
}

/// The exit status and the standard error of a run whose standard output is dropped.
struct ErrRun {
  int status = -1;  ///< exit status, -1 when the process did not exit normally
  std::string err;
};

/// `drumcal ARGS` run in `dir`; stdout is dropped, stderr captured (through dir/stderr.txt,
/// removed afterwards).
inline ErrRun run_in_stderr(const std::filesystem::path& dir, const std::string& args) {
  const std::filesystem::path err = dir / "stderr.txt";
  const std::string cmd = "cd \"" + dir.string() + "\" && " + DRUMCAL_BINARY + " " + args +
                          " > /dev/null 2> \"" + err.string() + "\"";
  const int rc = std::system(cmd.c_str());
  ErrRun o;
  o.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  o.err = slurp(err);
  std::filesystem::remove(err);
  return o;
}

/// A fresh empty folder <tmp>/drumcal_<prefix>_<name>_<pid>.
inline std::filesystem::path temp_dir(const std::string& prefix, const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / ("drumcal_" + prefix + "_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace test_support
