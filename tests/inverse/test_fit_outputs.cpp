// `drumcal fit` output folders, all or nothing: a failed fit (failing_surrogate, every point in
// its failure region) replaces an earlier fit's folder with its own fit.json (status failed)
// and manifest, and leaves none of the earlier fit's pictures; the live history lives in the
// staging folder, never in the folder of the previous fit.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "common/output_folder.hpp"
#include "support/cli_run.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kBin = DRUMCAL_BINARY;
const std::string kRoot = DRUMCAL_SOURCE_ROOT;

using Cli = test_support::CliRun;
using test_support::slurp;

Cli fit(const fs::path& spec, const fs::path& out, const fs::path& logs) {
  const std::string cmd = "\"" + kBin + "\" fit \"" + spec.string() + "\" --quiet --out \"" + out.string() + "\" >\"" +
                          (logs / "stdout.txt").string() + "\" 2>\"" + (logs / "stderr.txt").string() + "\"";
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(logs / "stdout.txt"), slurp(logs / "stderr.txt")};
}

// failing_surrogate fails wherever wall.specularity > 0.5: bounds below it give a normal fit,
// bounds above it a fit without one successful evaluation.
fs::path spec(const fs::path& dir, const std::string& name, const std::string& bounds, double start) {
  const fs::path p = dir / (name + ".toml");
  std::ofstream(p) << "[model]\nname = \"failing_surrogate\"\n[targets]\nfile = \"" << kRoot
                   << "/tests/data/targets/ok.toml\"\nspeeds = [20]\n[[parameter]]\nkey = \"wall.specularity\"\n"
                   << "bounds = " << bounds << "\nstart = " << start << "\n";
  return p;
}

}  // namespace

// Defect of issue 21: a failed fit left an earlier fit's pictures beside its own fit.json.
TEST(FitOutputs, AFailedFitLeavesNoPictureOfTheEarlierFit) {
  const fs::path d = fs::temp_directory_path() / ("drumcal_fitout_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  const fs::path out = d / "out";
  const Cli ok = fit(spec(d, "ok", "[0.001, 0.4]", 0.1), out, d);
  ASSERT_EQ(ok.status, 0) << ok.out << ok.err;
  EXPECT_NE(ok.out.find(".tmp-"), std::string::npos) << "the live history is in the staging folder: " << ok.out;
  const bool gnuplot = std::system("command -v gnuplot >/dev/null 2>&1") == 0;
  if (gnuplot) {
    ASSERT_TRUE(fs::exists(out / "misfit_vs_evaluations.png"));
  }
  EXPECT_EQ(drumcal::read_manifest(out.string()).status, "ok");
  EXPECT_FALSE(fs::exists(out / "history.live.csv"));

  const Cli bad = fit(spec(d, "bad", "[0.6, 1.0]", 0.8), out, d);
  EXPECT_NE(bad.status, 0) << bad.out << bad.err;
  EXPECT_NE(bad.err.find("drumcal: error: fit failed"), std::string::npos) << bad.err;
  const auto j = nlohmann::json::parse(slurp(out / "fit.json"));
  EXPECT_EQ(j["status"], "failed");
  for (const char* stale : {"misfit_vs_evaluations.png", "misfit_vs_wall_time.png"})
    EXPECT_FALSE(fs::exists(out / stale)) << stale << " of the earlier fit is still there";
  const drumcal::Manifest m = drumcal::read_manifest(out.string());
  EXPECT_EQ(m.command, "fit");
  EXPECT_EQ(m.status, "failed");
  for (const auto& [rel, bytes] : m.files) {
    ASSERT_TRUE(fs::exists(out / rel)) << rel;
    EXPECT_EQ(fs::file_size(out / rel), bytes) << rel;
  }
  for (const auto& e : fs::directory_iterator(d))
    EXPECT_EQ(e.path().filename().string().find("out.tmp-"), std::string::npos) << "left behind: " << e.path();
  fs::remove_all(d);
}
