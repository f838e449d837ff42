// The ensemble layer through the built drumcal binary: 1 rank against 2 ranks, a run stopped
// midway and restarted, a journal of another study refused, a kill -9 and restart, a torn
// journal line.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "support/ishigami_study.hpp"
#include "support/mpi_scratch.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kBinary = DRUMCAL_BINARY;
using test_support::kMpirun;

// The scratch folder of this test process, removed when it exits.
const test_support::ScratchRoot scratch_root("mpi");

fs::path scratch(const std::string& name) { return scratch_root.make(name); }

// Ishigami with a failure region (so failed members also travel through the layer):
// 200 Saltelli rows -> 1000 members.
std::string study_text(double cost_ms) {
  return R"(
[model]
name = "ishigami"
cost_ms = )" + std::to_string(cost_ms) + R"(
[[model.fail_region]]
key = "x1"
lo = 2.8
hi = 4.0
)" + test_support::kIshigamiInputs + R"([method]
name = "sobol"
samples = 200
seed = 99
scramble = "owen"
bootstrap = 100
)";
}

fs::path write_study(const fs::path& dir, double cost_ms = 0) {
  const fs::path p = dir / "study.toml";
  std::ofstream(p) << study_text(cost_ms);
  return p;
}

struct RunResult {
  int status = -1;
  std::string err;
};

RunResult run(const std::string& cmd, const fs::path& dir) {
  const std::string errf = (dir / "stderr.txt").string();
  const int rc = std::system((cmd + " >" + (dir / "stdout.txt").string() + " 2>" + errf).c_str());
  RunResult r;
  r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  std::ifstream e(errf);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  return r;
}

json read_json(const fs::path& p) {
  std::ifstream f(p);
  return json::parse(f);
}

// Journal records (lines after the header) and their member indices.
std::vector<long> journal_indices(const fs::path& journal) {
  std::ifstream f(journal);
  std::string line;
  std::vector<long> idx;
  std::getline(f, line);  // header
  while (std::getline(f, line))
    if (!line.empty()) idx.push_back(json::parse(line).at("index").get<long>());
  return idx;
}

std::string analysis_of(const json& j) {
  return j["indices"].dump() + j["convergence"].dump() + j["bands"].dump() + j["failures"].dump();
}

}  // namespace

TEST(MpiEnsemble, OneAndTwoRanksGiveIdenticalResults) {
  const fs::path dir = scratch("ranks");
  const fs::path study = write_study(dir);
  const RunResult one = run(kBinary + " ensemble " + study.string() + " --out " + (dir / "one").string(), dir);
  ASSERT_EQ(one.status, 0) << one.err;
  const RunResult two = run(kMpirun + "2 " + kBinary + " ensemble " + study.string() + " --out " + (dir / "two").string(), dir);
  ASSERT_EQ(two.status, 0) << two.err;
  const json a = read_json(dir / "one" / "study.json"), b = read_json(dir / "two" / "study.json");
  EXPECT_EQ(a["run"]["ranks"].get<int>(), 1);
  EXPECT_EQ(b["run"]["ranks"].get<int>(), 2);
  // Byte-identical indices (and everything else statistical).
  EXPECT_EQ(a["indices"].dump(), b["indices"].dump());
  EXPECT_EQ(analysis_of(a), analysis_of(b));
  EXPECT_EQ(a["members"]["done"].get<long>(), 1000);
  EXPECT_GT(a["members"]["failed"].get<long>(), 0);
  EXPECT_EQ(a["members"]["failed"], b["members"]["failed"]);
  // Both ranks evaluated members in the 2-rank run (rank 1 a worker, rank 0 on its thread).
  std::ifstream csv(dir / "two" / "members.csv");
  std::string line;
  std::getline(csv, line);
  std::set<std::string> ranks;
  long rows = 0;
  while (std::getline(csv, line)) {
    ranks.insert(line.substr(line.rfind(',') + 1));
    ++rows;
  }
  EXPECT_EQ(rows, 1000);
  EXPECT_TRUE(ranks.count("1")) << "no member from rank 1";
  EXPECT_TRUE(fs::exists(dir / "one" / "indices_angle_of_repose_deg_20rpm.png") ||
              std::system("gnuplot --version >/dev/null 2>&1") != 0);
}

// Rank 0 exits abruptly after journaling 300 members (DRUMCAL_ENSEMBLE_STOP_AFTER, as a kill
// would); the same command then finishes the rest, computing no member twice, and gives the
// same results as an uninterrupted run.
TEST(MpiEnsemble, StoppedMidwayAndRestartedGivesTheSameResults) {
  const fs::path dir = scratch("restart");
  const fs::path study = write_study(dir);
  const std::string out = (dir / "out").string();
  const std::string cmd = kMpirun + "2 " + kBinary + " ensemble " + study.string() + " --out " + out;
  const RunResult first = run("DRUMCAL_ENSEMBLE_STOP_AFTER=300 " + cmd, dir);
  EXPECT_NE(first.status, 0);
  EXPECT_FALSE(fs::exists(dir / "out" / "study.json"));
  EXPECT_EQ(journal_indices(dir / "out" / "journal.jsonl").size(), 300u);
  const RunResult second = run(cmd, dir);
  ASSERT_EQ(second.status, 0) << second.err;
  const auto idx = journal_indices(dir / "out" / "journal.jsonl");
  EXPECT_EQ(idx.size(), 1000u);
  EXPECT_EQ(std::set<long>(idx.begin(), idx.end()).size(), 1000u) << "a member was computed twice";
  const json j = read_json(dir / "out" / "study.json");
  EXPECT_EQ(j["members"]["resumed_from_journal"].get<long>(), 300);

  const RunResult clean = run(kBinary + " ensemble " + study.string() + " --quiet --out " + (dir / "clean").string(), dir);
  ASSERT_EQ(clean.status, 0) << clean.err;
  const json c = read_json(dir / "clean" / "study.json");
  EXPECT_EQ(j["indices"].dump(), c["indices"].dump());
  EXPECT_EQ(analysis_of(j), analysis_of(c));

  // A finished run restarted computes nothing and rewrites the same results.
  const RunResult again = run(cmd, dir);
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_EQ(journal_indices(dir / "out" / "journal.jsonl").size(), 1000u);
  EXPECT_EQ(read_json(dir / "out" / "study.json")["members"]["resumed_from_journal"].get<long>(), 1000);
  EXPECT_EQ(read_json(dir / "out" / "study.json")["indices"].dump(), c["indices"].dump());

  // The journal of this study is refused for another seed, with a clear message.
  const RunResult other = run(kBinary + " ensemble " + study.string() + " --seed 5 --out " + out, dir);
  EXPECT_EQ(other.status, 2);
  EXPECT_NE(other.err.find("belongs to a different study, sample size or seed"), std::string::npos) << other.err;
  EXPECT_NE(other.err.find("drumcal: error:"), std::string::npos) << other.err;
}

// kill -9 of a one-rank run part-way (members cost 1 ms each), then a torn line appended as a
// kill mid-write would leave; the restart drops the torn line and completes with every member
// exactly once and the same indices as an uninterrupted run.
TEST(MpiEnsemble, KilledWithSigkillAndRestarted) {
  const fs::path dir = scratch("kill");
  const fs::path study = write_study(dir, 1.0);
  const std::string out = (dir / "out").string();
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string outopt = out;
    ::execl(kBinary.c_str(), kBinary.c_str(), "ensemble", study.c_str(), "--quiet", "--out", outopt.c_str(),
            static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  const fs::path journal = dir / "out" / "journal.jsonl";
  const auto t0 = std::chrono::steady_clock::now();
  size_t seen = 0;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (fs::exists(journal) && (seen = journal_indices(journal).size()) >= 150) break;
  }
  ::kill(pid, SIGKILL);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run finished before it was killed";
  const size_t before = journal_indices(journal).size();
  EXPECT_GE(before, 150u);
  EXPECT_LT(before, 1000u);
  std::ofstream(journal, std::ios::app) << R"({"index":999,"inputs":{"x1":0.1)";  // torn record
  const RunResult rest = run(kBinary + " ensemble " + study.string() + " --quiet --out " + out, dir);
  ASSERT_EQ(rest.status, 0) << rest.err;
  EXPECT_NE(rest.err.find("torn"), std::string::npos) << rest.err;
  const auto idx = journal_indices(journal);
  EXPECT_EQ(idx.size(), 1000u);
  EXPECT_EQ(std::set<long>(idx.begin(), idx.end()).size(), 1000u);
  const json j = read_json(dir / "out" / "study.json");
  EXPECT_EQ(j["members"]["resumed_from_journal"].get<long>(), static_cast<long>(before));

  // Same values as a cost-free run of the same design (the cost changes only the time).
  const fs::path d2 = scratch("kill_ref");
  const RunResult ref = run(kBinary + " ensemble " + write_study(d2).string() + " --quiet --out " + (d2 / "out").string(), d2);
  ASSERT_EQ(ref.status, 0) << ref.err;
  EXPECT_EQ(j["indices"].dump(), read_json(d2 / "out" / "study.json")["indices"].dump());
}

TEST(MpiEnsemble, BadStudyIsAnInputErrorOnEveryRankCount) {
  const fs::path dir = scratch("bad");
  const fs::path p = dir / "bad.toml";
  std::string text = study_text(0);
  text.replace(text.find("samples = 200"), 13, "samples = 0");
  std::ofstream(p) << text;
  const RunResult one = run(kBinary + " ensemble " + p.string(), dir);
  EXPECT_EQ(one.status, 2);
  EXPECT_NE(one.err.find("method.samples"), std::string::npos) << one.err;
  const RunResult two = run(kMpirun + "2 " + kBinary + " ensemble " + p.string(), dir);
  EXPECT_NE(two.status, 0);
  EXPECT_NE(two.err.find("method.samples"), std::string::npos) << two.err;
}
