// The ensemble journal under contention and signals: a kernel lock (flock) refuses a second
// ensemble on the same folder; SIGTERM to mpirun's process group stops the ranks with no append
// after they exit; a journal that cannot be appended to is a clear error before any member, and
// an append that fails mid-run one after the compute thread is joined, never an abort; the
// final outputs are swapped into place with a manifest.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <grp.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "common/output_folder.hpp"
#include "support/cli_run.hpp"
#include "support/ishigami_study.hpp"
#include "support/mpi_scratch.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kBinary = DRUMCAL_BINARY;
using test_support::kMpirun;

// The scratch folder of this test process, removed when it exits.
const test_support::ScratchRoot scratch_root("mpilock");

fs::path scratch(const std::string& name) { return scratch_root.make(name); }

// Ishigami, 200 Saltelli rows -> 1000 members, each costing `cost_ms` of busy time.
fs::path write_study(const fs::path& dir, double cost_ms) {
  const fs::path p = dir / "study.toml";
  std::ofstream(p) << "[model]\nname = \"ishigami\"\ncost_ms = " << cost_ms << "\n"
                   << test_support::kIshigamiInputs
                   << "[method]\nname = \"sobol\"\nsamples = 200\nseed = 7\nbootstrap = 20\n";
  return p;
}

using Cli = test_support::ErrRun;
using test_support::slurp;

Cli run(const std::string& cmd, const fs::path& dir) {
  const int rc = std::system((cmd + " >" + (dir / "stdout.txt").string() + " 2>" + (dir / "stderr.txt").string()).c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(dir / "stderr.txt")};
}

std::vector<long> journal_indices(const fs::path& journal) {
  std::ifstream f(journal);
  std::string line;
  std::vector<long> idx;
  std::getline(f, line);  // header
  while (std::getline(f, line))
    if (!line.empty() && line.back() == '}') idx.push_back(json::parse(line).at("index").get<long>());
  return idx;
}

// Starts `sh -c cmd` as the leader of a new process group; returns its pid (= the group id).
pid_t spawn_group(const std::string& cmd) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  ::setpgid(pid, pid);
  return pid;
}

// Waits until the journal holds at least n records (or 60 s pass).
size_t wait_for_records(const fs::path& journal, size_t n) {
  const auto t0 = std::chrono::steady_clock::now();
  size_t seen = 0;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (fs::exists(journal) && (seen = journal_indices(journal).size()) >= n) break;
  }
  return seen;
}

}  // namespace

// Defect of issue 21: two ensembles on one folder both ran and computed most members twice.
TEST(EnsembleJournal, ASecondEnsembleOnTheSameFolderIsRefused) {
  const fs::path dir = scratch("two");
  const fs::path study = write_study(dir, 3.0);  // 1000 members x 3 ms: a few seconds
  const fs::path out = dir / "out";
  const pid_t first = spawn_group(kBinary + " ensemble " + study.string() + " --quiet --out " + out.string() +
                                  " >" + (dir / "first.out").string() + " 2>&1");
  ASSERT_GE(wait_for_records(out / "journal.jsonl", 20), 20u);
  const Cli second = run(kBinary + " ensemble " + study.string() + " --quiet --out " + out.string(), dir);
  int st = 0;
  ::waitpid(first, &st, 0);
  EXPECT_EQ(second.status, 2) << second.err;
  EXPECT_NE(second.err.find("drumcal: error: output folder '" + out.string() + "' is in use by another drumcal ensemble"),
            std::string::npos)
      << second.err;
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << slurp(dir / "first.out");
  const auto idx = journal_indices(out / "journal.jsonl");
  EXPECT_EQ(idx.size(), 1000u);
  EXPECT_EQ(std::set<long>(idx.begin(), idx.end()).size(), 1000u) << "a member was computed twice";
  // The finished folder: outputs listed in its manifest, the journal unlisted (it only grows).
  const drumcal::Manifest m = drumcal::read_manifest(out.string());
  EXPECT_EQ(m.command, "ensemble");
  EXPECT_EQ(m.status, "ok");
  for (const auto& [rel, bytes] : m.files) {
    EXPECT_NE(rel, "journal.jsonl");
    EXPECT_EQ(fs::file_size(out / rel), bytes) << rel;
  }
}

// The lock is a kernel lock on the journal file, whoever holds it (here: this test process).
TEST(EnsembleJournal, AJournalLockedByAnotherProcessIsRefusedUnderMpirun) {
  const fs::path dir = scratch("held");
  const fs::path study = write_study(dir, 0.0);
  const fs::path out = dir / "out";
  fs::create_directories(out);
  const int fd = ::open((out / "journal.jsonl").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  const Cli two = run(kMpirun + "2 " + kBinary + " ensemble " + study.string() + " --quiet --out " + out.string(), dir);
  EXPECT_EQ(two.status, 2) << two.err;
  EXPECT_NE(two.err.find("is in use by another drumcal ensemble"), std::string::npos) << two.err;
  EXPECT_EQ(fs::file_size(out / "journal.jsonl"), 0u);  // nothing written into the locked journal
  ::close(fd);
  const Cli after = run(kBinary + " ensemble " + study.string() + " --quiet --out " + out.string(), dir);
  EXPECT_EQ(after.status, 0) << after.err;
}

// Defect of issue 21: killing mpirun's process group left the ranks appending for 1-2 s (mpirun
// signals its ranks, which run in process groups of their own, with SIGCONT at once and SIGTERM
// after odls_base_sigkill_timeout = 1 s).
TEST(EnsembleJournal, SigtermToTheMpirunGroupStopsTheAppends) {
  const fs::path dir = scratch("term");
  const fs::path study = write_study(dir, 5.0);  // 1000 members x 5 ms on 2 ranks: a few seconds
  const fs::path out = dir / "out", journal = out / "journal.jsonl";
  const pid_t group = spawn_group(kMpirun + "2 " + kBinary + " ensemble " + study.string() + " --quiet --out " +
                                  out.string() + " >" + (dir / "mpirun.out").string() + " 2>&1");
  ASSERT_GE(wait_for_records(journal, 100), 100u);
  ASSERT_EQ(::kill(-group, SIGTERM), 0);
  int st = 0;
  ::waitpid(group, &st, 0);
  // Every process of the group has ended once no kill(-group, 0) succeeds.
  for (int i = 0; i < 500 && ::kill(-group, 0) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_NE(::kill(-group, 0), 0) << "a rank is still running after its mpirun ended";
  // mpirun sends SIGCONT at once and SIGTERM only a second later: rank 0 stops on the SIGCONT.
  EXPECT_NE(slurp(dir / "mpirun.out").find("stopped by signal 18 (mpirun is ending the job)"), std::string::npos)
      << slurp(dir / "mpirun.out");
  const auto size_at_exit = fs::file_size(journal);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(fs::file_size(journal), size_at_exit) << "the journal grew after the ranks were stopped";
  const auto before = journal_indices(journal);
  ASSERT_LT(before.size(), 1000u) << "the ensemble finished before the signal";
  EXPECT_FALSE(fs::exists(out / "study.json"));
  // The journal ends in whole records and the same command resumes from them.
  const std::string text = slurp(journal);
  EXPECT_EQ(text.back(), '\n');
  const Cli rest = run(kBinary + " ensemble " + study.string() + " --quiet --out " + out.string(), dir);
  ASSERT_EQ(rest.status, 0) << rest.err;
  const auto idx = journal_indices(journal);
  EXPECT_EQ(idx.size(), 1000u);
  EXPECT_EQ(std::set<long>(idx.begin(), idx.end()).size(), 1000u);
  EXPECT_EQ(json::parse(slurp(out / "study.json"))["members"]["resumed_from_journal"].get<long>(),
            static_cast<long>(before.size()));
}

// The pid of the process whose parent is `parent` and whose environment has
// OMPI_COMM_WORLD_RANK=<rank> (0 if none).
pid_t rank_pid(pid_t parent, int rank) {
  const std::string want = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream st(e.path() / "stat");
    std::string stat;
    std::getline(st, stat);
    const size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 2));
    char state = 0;
    long ppid = 0;
    rest >> state >> ppid;
    if (ppid != parent) continue;
    const std::string env = slurp(e.path() / "environ");
    if (env.find(want + '\0') != std::string::npos) return static_cast<pid_t>(std::stol(name));
  }
  return 0;
}

// A stop and continue of rank 0 (as a Ctrl-Z and fg of the job do) is not taken for mpirun's
// termination: the ensemble finishes.
TEST(EnsembleJournal, AStopAndContinueOfRankZeroDoesNotEndTheEnsemble) {
  const fs::path dir = scratch("stopcont");
  const fs::path study = write_study(dir, 2.0);
  const fs::path out = dir / "out", journal = out / "journal.jsonl";
  const pid_t group = spawn_group("exec env " + kMpirun + "2 " + kBinary + " ensemble " + study.string() +
                                  " --quiet --out " + out.string() + " >" + (dir / "mpirun.out").string() + " 2>&1");
  ASSERT_GE(wait_for_records(journal, 50), 50u);
  const pid_t r0 = rank_pid(group, 0);
  ASSERT_GT(r0, 0) << "rank 0 not found among the children of mpirun";
  ASSERT_EQ(::kill(r0, SIGSTOP), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(600));  // longer than the 250 ms running window
  ASSERT_EQ(::kill(r0, SIGCONT), 0);
  int st = 0;
  ::waitpid(group, &st, 0);
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << slurp(dir / "mpirun.out");
  EXPECT_EQ(journal_indices(journal).size(), 1000u);
  EXPECT_TRUE(fs::exists(out / "study.json"));
}

// One process: SIGTERM (as Ctrl-C or a batch system sends) stops rank 0 before its next append,
// with status 128 + 15 and a message, instead of the default abrupt end.
TEST(EnsembleJournal, SigtermStopsASingleProcessEnsembleWithAMessage) {
  const fs::path dir = scratch("term1");
  const fs::path study = write_study(dir, 5.0);
  const fs::path out = dir / "out", journal = out / "journal.jsonl";
  const pid_t pid = spawn_group("exec " + kBinary + " ensemble " + study.string() + " --quiet --out " + out.string() +
                                " 2>" + (dir / "err.txt").string());
  ASSERT_GE(wait_for_records(journal, 50), 50u);
  ::kill(pid, SIGTERM);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st)) << "ended by the signal's default action, not by the handler";
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGTERM);
  EXPECT_NE(slurp(dir / "err.txt").find("stopped by signal 15"), std::string::npos) << slurp(dir / "err.txt");
  EXPECT_EQ(slurp(journal).back(), '\n');
}

// Runs `sh -c cmd` as user nobody (65534) when this test runs as root, else as this user, and
// returns its exit status (-1 if it did not exit).
static int run_unprivileged(const std::string& cmd) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::geteuid() == 0 && (::setgroups(0, nullptr) != 0 || ::setgid(65534) != 0 || ::setuid(65534) != 0))
      std::_Exit(126);
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// Defect of issue 21: an existing journal that could not be appended to (chmod 444) aborted the
// process (exit 134, "terminate called without an active exception": the error was thrown
// while the compute thread ran). Now it is refused before any member runs. Root writes through
// chmod 444, so as root the runs are made as user nobody in a folder it owns.
TEST(EnsembleJournal, AReadOnlyJournalIsRefusedBeforeAnyMember) {
  const fs::path dir = scratch("readonly");
  const fs::path study = write_study(dir, 0.0);
  const fs::path parent = dir / "p", out = parent / "out", journal = out / "journal.jsonl";
  fs::create_directories(parent);
  if (::geteuid() == 0) {
    ASSERT_EQ(::chown(parent.c_str(), 65534, 65534), 0);
    fs::permissions(dir, fs::perms::others_read | fs::perms::others_exec, fs::perm_options::add);
  }
  const std::string cmd = kBinary + " ensemble " + study.string() + " --quiet --out " + out.string();
  ASSERT_EQ(run_unprivileged("DRUMCAL_ENSEMBLE_STOP_AFTER=100 " + cmd + " 2>/dev/null"), 75);
  fs::permissions(journal, fs::perms::owner_read | fs::perms::group_read | fs::perms::others_read);
  const auto size = fs::file_size(journal);
  const fs::path err = parent / "err.txt";  // in the folder the user of the run owns
  EXPECT_EQ(run_unprivileged(cmd + " 2>" + err.string()), 2) << slurp(err);
  EXPECT_EQ(slurp(err).find("terminate called"), std::string::npos) << slurp(err);
  EXPECT_NE(slurp(err).find("drumcal: error: " + journal.string() + ": cannot open the journal for appending"),
            std::string::npos)
      << slurp(err);
  EXPECT_EQ(fs::file_size(journal), size);
  EXPECT_FALSE(fs::exists(out / "study.json"));
}

// An append that fails while members run (here EFBIG: a file-size limit set on the running
// process at the journal's size, SIGXFSZ ignored) is a clear error once the compute thread has
// been joined, not an abort; the same command then resumes.
TEST(EnsembleJournal, AnAppendThatFailsMidRunIsAClearError) {
  const fs::path dir = scratch("fsize");
  const fs::path study = write_study(dir, 3.0);
  const fs::path out = dir / "out", journal = out / "journal.jsonl", err = dir / "err.txt";
  const std::string cmd = kBinary + " ensemble " + study.string() + " --quiet --out " + out.string();
  const pid_t pid = spawn_group("trap '' XFSZ; exec " + cmd + " 2>" + err.string());
  ASSERT_GE(wait_for_records(journal, 50), 50u);
  const rlim_t at = static_cast<rlim_t>(fs::file_size(journal));
  const struct rlimit lim{at, at};
  ASSERT_EQ(::prlimit(pid, RLIMIT_FSIZE, &lim, nullptr), 0);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st)) << "ended by a signal: " << slurp(err);
  EXPECT_EQ(WEXITSTATUS(st), 2) << slurp(err);
  EXPECT_EQ(slurp(err).find("terminate called"), std::string::npos) << slurp(err);
  EXPECT_NE(slurp(err).find("drumcal: error: " + journal.string() + ": write failed"), std::string::npos)
      << slurp(err);
  EXPECT_FALSE(fs::exists(out / "study.json"));
  const Cli rest = run(cmd, dir);  // a torn last record, if the limit cut one, is dropped
  ASSERT_EQ(rest.status, 0) << rest.err;
  const auto idx = journal_indices(journal);
  EXPECT_EQ(idx.size(), 1000u);
  EXPECT_EQ(std::set<long>(idx.begin(), idx.end()).size(), 1000u);
}

// A journal that cannot be opened for writing is refused before any member runs (here it is a
// folder: the open fails for root as for anyone).
TEST(EnsembleJournal, AJournalThatCannotBeOpenedIsRefusedBeforeAnyMember) {
  const fs::path dir = scratch("isdir");
  const fs::path study = write_study(dir, 0.0);
  const fs::path out = dir / "out";
  fs::create_directories(out / "journal.jsonl");
  const Cli r = run(kBinary + " ensemble " + study.string() + " --quiet --out " + out.string(), dir);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("drumcal: error: " + (out / "journal.jsonl").string() + ": cannot open the journal"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out / "study.json"));
}
