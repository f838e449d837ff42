#include "common/gnuplot.hpp"

#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>

namespace drumcal {
namespace {

namespace fs = std::filesystem;

std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

/// Runs a shell command and captures stdout+stderr (popen: no library in the dependency list
/// runs processes; std::system cannot capture output).
int run_capture(const std::string& cmd, std::string& out) {
  out.clear();
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::array<char, 512> buf{};
  while (fgets(buf.data(), static_cast<int>(buf.size()), p)) out += buf.data();
  return pclose(p);
}

/// A warning goes to *warning when the caller collects them, else to stderr.
bool warn(const std::string& text, std::string* warning) {
  if (warning)
    *warning = text;
  else
    std::cerr << "drumcal: warning: " << text << "\n";
  return false;
}

std::string replace_all(std::string s, const std::string& a, const std::string& b) {
  for (size_t p = s.find(a); p != std::string::npos; p = s.find(a, p + b.size())) s.replace(p, a.size(), b);
  return s;
}

}  // namespace

std::string gnuplot_png_terminal() {
  static std::once_flag once;
  static std::string term;
  std::call_once(once, [] {
    std::string out;
    if (run_capture("gnuplot -e \"set terminal\" </dev/null", out) != 0) return;
    term = out.find("pngcairo") != std::string::npos ? "pngcairo"
           : out.find(" png ") != std::string::npos  ? "png"
                                                     : "";
  });
  return term;
}

bool gnuplot_available() { return !gnuplot_png_terminal().empty(); }

bool run_gnuplot(const std::string& script, std::string* warning) {
  if (!gnuplot_available())
    return warn("gnuplot with a png terminal not found; skipping " + script + " (data and script are kept)",
                warning);
  std::string out;
  const fs::path sp(script);
  const std::string folder = sp.has_parent_path() ? sp.parent_path().string() : ".";
  const int rc = run_capture(
      "cd " + shell_quote(folder) + " && gnuplot " + shell_quote(sp.filename().string()) + " </dev/null", out);
  if (rc != 0) return warn("gnuplot failed on " + script + ": " + out, warning);
  return true;
}

bool finish_pngs(const std::string& script, const std::vector<std::pair<std::string, std::string>>& tmp_to_png,
                 std::string* warning) {
  std::error_code ec;
  if (!run_gnuplot(script, warning)) {
    for (const auto& [tmp, png] : tmp_to_png) fs::remove(tmp, ec);
    return false;
  }
  bool ok = true;
  for (const auto& [tmp, png] : tmp_to_png) {
    fs::rename(tmp, png, ec);
    if (ec) {
      ok = warn("cannot move " + tmp + " to " + png + ": " + ec.message(), warning);
      fs::remove(tmp, ec);
    }
  }
  return ok;
}

bool finish_png(const std::string& script, const std::string& png_tmp, const std::string& png,
                std::string* warning) {
  return finish_pngs(script, {{png_tmp, png}}, warning);
}

bool render_png(const std::string& script_text, const std::string& png, std::string* warning) {
  if (!gnuplot_available()) return warn("gnuplot not found: skipped " + png, warning);
  const fs::path p(png);
  const std::string stem = p.filename().string() + ".tmp." + std::to_string(::getpid());
  const std::string tmp_png = (p.parent_path() / (stem + ".png")).string();
  const std::string tmp_gp = (p.parent_path() / (stem + ".gp")).string();
  const std::string term = gnuplot_png_terminal() == "pngcairo" ? "pngcairo size 900,600 enhanced font 'Sans,11'"
                                                                 : "png size 900,600";
  std::string s = replace_all(script_text, "@TERMINAL@", term);
  s = replace_all(s, "@OUTPUT@", "\"" + stem + ".png\"");  // gnuplot runs in the script's folder
  {
    std::ofstream f(tmp_gp);
    f << s;
    if (!f) return warn("cannot write gnuplot script " + tmp_gp, warning);
  }
  const bool ok = finish_png(tmp_gp, tmp_png, png, warning);
  std::error_code ec;
  fs::remove(tmp_gp, ec);
  return ok;
}

}  // namespace drumcal
