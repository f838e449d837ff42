#include "ensemble_mpi.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <mpi.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <ctime>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

#include "common/atomic_file.hpp"
#include "common/output_folder.hpp"
#include "common/progress.hpp"
#include "common/input_error.hpp"
#include "study.hpp"

namespace drumcal::uq {

namespace fs = std::filesystem;

namespace {

constexpr int kTagAssign = 11;
constexpr int kTagStop = 12;
constexpr int kTagResult = 13;

/// MPI_Init_thread / MPI_Finalize around the command (the other commands never call MPI).
class MpiSession {
 public:
  MpiSession() {
    int init = 0;
    MPI_Initialized(&init);
    if (!init) {
      MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided_);
      owns_ = true;
    } else {
      MPI_Query_thread(&provided_);
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~MpiSession() {
    int fin = 0;
    MPI_Finalized(&fin);
    if (owns_ && !fin) MPI_Finalize();
  }
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }
  int provided() const { return provided_; }

 private:
  bool owns_ = false;
  int provided_ = MPI_THREAD_SINGLE, rank_ = 0, size_ = 1;
};

void write_all(int fd, const std::string& s, const std::string& path) {
  size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::write(fd, s.data() + off, s.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(path + ": write failed: " + std::strerror(errno));
    }
    off += static_cast<size_t>(n);
  }
}

void sync_fd(int fd, const std::string& path) {
  if (::fsync(fd) != 0) throw std::runtime_error(path + ": fsync failed: " + std::strerror(errno));
}

std::string header_line(const Study& st) {
  nlohmann::ordered_json h;
  h["type"] = "drumcal-ensemble-journal";
  h["version"] = 1;
  h["fingerprint"] = st.fingerprint();
  h["study"] = st.spec().file;
  h["method"] = st.spec().method_name();
  h["samples"] = st.spec().samples;
  h["seed"] = st.spec().seed;
  h["members"] = st.members();
  return h.dump();
}

/// SIGINT / SIGTERM during an ensemble (mpirun forwards them to every rank when it is stopped or
/// killed). Workers write no file and end at once; rank 0 records the signal, and its journal
/// loop stops before the next append, makes what it wrote durable and exits (the member on its
/// compute thread is dropped: a rerun computes it). std::atomic<int> is lock-free here, so
/// storing to it is signal-safe.
std::atomic<int> g_ensemble_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal flag must be lock-free");
extern "C" void on_ensemble_signal_rank0(int sig) { g_ensemble_signal.store(sig); }
extern "C" void on_ensemble_signal_worker(int sig) { std::_Exit(128 + sig); }

/// Open MPI's mpirun, when it is itself signalled (Ctrl-C, SIGTERM to it or to its process
/// group), first sends SIGCONT to every rank and SIGTERM only odls_base_sigkill_timeout (1 s)
/// later; the ranks run in process groups of their own, so a group kill does not reach them.
/// Rank 0 therefore takes a SIGCONT that arrives while it runs as the start of that sequence:
/// its journal loop ticked less than kSigcontRunningNs before (so it was not stopped: a SIGCONT
/// after a Ctrl-Z's stop finds an old tick and is ignored). clock_gettime is signal-safe.
constexpr long long kSigcontRunningNs = 250'000'000;
std::atomic<long long> g_loop_tick_ns{0};
static_assert(std::atomic<long long>::is_always_lock_free, "the tick must be lock-free");
long long monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<long long>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}
extern "C" void on_ensemble_sigcont_rank0(int sig) {
  const long long tick = g_loop_tick_ns.load();
  if (tick > 0 && monotonic_ns() - tick < kSigcontRunningNs) g_ensemble_signal.store(sig);
}

/// Ends rank 0 after a signal: the journal is already synced up to its last whole record.
[[noreturn]] void exit_on_signal(int fd, const std::string& journal, long written) {
  const int sig = g_ensemble_signal.load();
  if (fd >= 0) ::fsync(fd);
  std::fprintf(stderr,
               "\ndrumcal: ensemble: stopped by signal %d%s after journaling %ld member(s) in this run (%s); "
               "rerun the same command to resume\n",
               sig, sig == SIGCONT ? " (mpirun is ending the job)" : "", written, journal.c_str());
  std::fflush(stderr);
  std::_Exit(128 + (sig == SIGCONT ? SIGTERM : sig));
}

/// Opens the journal for appending (created empty if missing) and takes an exclusive kernel
/// lock on it (flock, released when the process ends, even by a kill), so that a second
/// ensemble on the same folder is refused instead of computing the same members again. Fails
/// before any member runs if the journal cannot be opened for writing.
int open_and_lock_journal(const std::string& path, const std::string& dir) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0)
    throw std::runtime_error(path + ": cannot open the journal for appending: " + std::strerror(errno) +
                             " (make it writable, or use another --out folder)");
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    ::close(fd);
    if (e == EWOULDBLOCK)
      throw std::runtime_error("output folder '" + dir + "' is in use by another drumcal ensemble (its journal " +
                               path + " is locked); wait for that run to end or use another --out folder");
    throw std::runtime_error(path + ": cannot lock the journal: " + std::strerror(e));
  }
  return fd;
}

/// Reads an existing journal into `done` (first record per index wins), truncating a torn last
/// line; writes the header into an empty or headerless journal. `fd` is the locked journal
/// (open_and_lock_journal). Returns the number of duplicate records.
long open_journal(int fd, const std::string& path, const Study& st, std::map<long, MemberResult>& done) {
  long duplicates = 0;
  if (fs::file_size(path) > 0) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    size_t pos = 0, good_end = 0;
    int line_no = 0;
    bool header_seen = false;
    while (pos < text.size()) {
      const size_t nl = text.find('\n', pos);
      if (nl == std::string::npos) break;  // torn last line (killed mid-write): dropped below
      const std::string line = text.substr(pos, nl - pos);
      ++line_no;
      pos = nl + 1;
      if (line.empty()) {
        good_end = pos;
        continue;
      }
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(line);
      } catch (const std::exception& e) {
        throw InputError(path + ":" + std::to_string(line_no) + ": corrupt journal record (" + e.what() +
                         "); move the journal away to start afresh");
      }
      if (!header_seen) {
        if (!j.is_object() || j.value("type", "") != "drumcal-ensemble-journal")
          throw InputError(path + ":1: not a drumcal ensemble journal (no header line)");
        if (j.value("fingerprint", "") != st.fingerprint()) {
          std::ostringstream m;
          m << path << ": this journal belongs to a different study, sample size or seed (journal: study '"
            << j.value("study", "?") << "', method " << j.value("method", "?") << ", samples "
            << j.value("samples", 0L) << ", seed " << j.value("seed", 0ULL) << ", fingerprint "
            << j.value("fingerprint", "?") << "; this run: study '" << st.spec().file << "', method "
            << st.spec().method_name() << ", samples " << st.spec().samples << ", seed " << st.spec().seed
            << ", fingerprint " << st.fingerprint()
            << "). Restart with the same study and options, or use another --out folder "
               "(or delete the journal to start afresh).";
          throw InputError(m.str());
        }
        header_seen = true;
        good_end = pos;
        continue;
      }
      try {
        MemberResult r = st.from_journal(line);
        if (!done.emplace(r.index, std::move(r)).second) ++duplicates;
      } catch (const std::exception& e) {
        throw InputError(path + ":" + std::to_string(line_no) + ": journal record does not match this study's design (" +
                         e.what() + "); move the journal away to start afresh");
      }
      good_end = pos;
    }
    if (!header_seen) {
      // Empty or torn header: start the journal afresh.
      done.clear();
      good_end = 0;
    }
    if (good_end < text.size()) {
      if (::ftruncate(fd, static_cast<off_t>(good_end)) != 0)
        throw std::runtime_error(path + ": cannot truncate a torn last line: " + std::strerror(errno));
      if (good_end < text.size() && header_seen)
        std::cerr << "drumcal: ensemble: dropped a torn last journal line (" << (text.size() - good_end)
                  << " bytes)\n";
    }
    if (header_seen) return duplicates;
  }
  if (::ftruncate(fd, 0) != 0) throw std::runtime_error(path + ": cannot start the journal: " + std::strerror(errno));
  write_all(fd, header_line(st) + "\n", path);
  sync_fd(fd, path);
  // Make the new file's directory entry durable too.
  const int dfd = ::open(fs::path(path).parent_path().c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return duplicates;
}

/// Names that mark a folder as an ensemble output (check_output_folder).
const std::vector<std::string>& ensemble_output_files() {
  static const std::vector<std::string> files{"journal.jsonl", "study.json", "members.csv"};
  return files;
}

std::string fmt(double x, const char* f = "%.4g") {
  char b[64];
  std::snprintf(b, sizeof b, f, x);
  return b;
}

void print_summary(const std::string& json_text, const std::string& dir, double wall, int ranks) {
  const auto j = nlohmann::ordered_json::parse(json_text);
  std::cout << "drumcal ensemble: " << j["study"]["method"].get<std::string>() << " study, "
            << j["members"]["done"].get<long>() << " members (" << j["members"]["failed"].get<long>()
            << " failed, " << j["members"]["resumed_from_journal"].get<long>() << " from the journal) in "
            << fmt(wall, "%.3g") << " s on " << ranks << " rank" << (ranks > 1 ? "s" : "") << "\n";
  auto val = [](const nlohmann::ordered_json& v) { return v.is_number() ? fmt(v.get<double>()) : std::string("nan"); };
  if (j.contains("indices"))
    for (auto o = j["indices"].begin(); o != j["indices"].end(); ++o) {
      std::cout << "  " << o.key() << " (rows used " << j["index_rows"][o.key()]["used"].get<long>() << "):\n";
      for (auto p = o.value().begin(); p != o.value().end(); ++p) {
        const auto& v = p.value();
        std::cout << "    " << p.key() << ": S1 " << val(v["S1"]) << " [" << val(v["S1_ci"][0]) << ", "
                  << val(v["S1_ci"][1]) << "]  ST " << val(v["ST"]) << " [" << val(v["ST_ci"][0]) << ", "
                  << val(v["ST_ci"][1]) << "]\n";
      }
    }
  if (j.contains("morris"))
    for (auto o = j["morris"]["effects"].begin(); o != j["morris"]["effects"].end(); ++o) {
      std::cout << "  " << o.key() << ":\n";
      for (auto p = o.value().begin(); p != o.value().end(); ++p)
        std::cout << "    " << p.key() << ": mu* " << val(p.value()["mu_star"]) << "  sigma " << val(p.value()["sigma"]) << "\n";
    }
  if (j.contains("angle_of_repose_bands"))
    for (const auto& b : j["angle_of_repose_bands"])
      std::cout << "  angle of repose at " << fmt(b["rpm"].get<double>()) << " rpm: mean " << val(b["mean"]) << " deg, std "
                << val(b["std"]) << ", 5/50/95 % " << val(b["q05"]) << " / " << val(b["q50"]) << " / " << val(b["q95"]) << "\n";
  std::cout << "  wrote " << (fs::path(dir) / "study.json").string() << ", members.csv and plots\n";
}

}  // namespace

// Over 120 lines: the rank protocol (steps 1-3 below) is kept in one place so that every MPI send has its receive in view.
void run_ensemble(const std::string& study_file, const EnsembleOptions& opt, const ModelFactory& factory) {
  const auto t0 = std::chrono::steady_clock::now();
  MpiSession mpi;
  const int rank = mpi.rank(), size = mpi.size();

  // 1. Every rank reads the study and builds the same design (deterministic from the seed).
  //    An input error is the same on every rank: rank 0 reports it, the others exit silently.
  std::unique_ptr<Study> study;
  std::unique_ptr<ForwardModel> model;
  std::string dir;
  try {
    StudySpec spec = load_study(study_file);
    if (opt.samples > 0) {
      if (opt.samples < 2) throw InputError("--samples: must be >= 2");
      spec.samples = opt.samples;
    }
    if (opt.seed) spec.seed = *opt.seed;
    model = factory(spec);
    StudyInputs inputs = resolve_inputs(spec, model->parameter_keys());
    study = std::make_unique<Study>(std::move(spec), std::move(inputs));
    dir = !opt.out_dir.empty() ? opt.out_dir
          : !study->spec().out_dir.empty() ? study->spec().out_dir
          : (fs::path("out") / fs::path(study_file).stem()).string();
  } catch (const InputError&) {
    if (rank == 0) throw;
    throw SilentExit(2);
  }

  // 2. Rank 0 opens the journal (may refuse it) and tells the others whether to go on.
  std::map<long, MemberResult> done;
  const std::string journal = (fs::path(dir) / "journal.jsonl").string();
  std::string error;
  long duplicates = 0;
  int fd = -1;  // rank 0: the locked journal, open for appending until the process ends
  if (rank == 0) {
    try {
      try {
        check_output_folder(dir, ensemble_output_files());
        ensure_writable_directory(dir);
      } catch (const std::exception& e) {
        throw std::runtime_error(std::string(!opt.out_dir.empty() ? "--out" : !study->spec().out_dir.empty()
                                                 ? study_file + ": key 'output.dir'" : "default output folder") +
                                 ": " + e.what());
      }
      fd = open_and_lock_journal(journal, dir);
      duplicates = open_journal(fd, journal, *study, done);
    } catch (const std::exception& e) {
      if (fd >= 0) ::close(fd);  // releases the lock
      fd = -1;
      error = e.what();
      if (error.empty()) error = "journal error";
    }
  }
  int len = static_cast<int>(error.size());
  MPI_Bcast(&len, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (len > 0) {
    if (size == 1) throw InputError(error);
    // Under mpirun a rank that exits non-zero ends the job: rank 0 prints the error (as the
    // driver prints an InputError) before any rank leaves the barrier, so the message is never
    // lost to a worker's early exit.
    if (rank == 0) std::cerr << "drumcal: error: " << error << std::endl;
    MPI_Barrier(MPI_COMM_WORLD);
    throw SilentExit(2);
  }
  std::signal(SIGINT, rank == 0 ? on_ensemble_signal_rank0 : on_ensemble_signal_worker);
  std::signal(SIGTERM, rank == 0 ? on_ensemble_signal_rank0 : on_ensemble_signal_worker);
  if (rank == 0 && size > 1) std::signal(SIGCONT, on_ensemble_sigcont_rank0);
  if (size > 1) {
    // A kill -9 of mpirun sends the ranks nothing, and they would go on until Open MPI notices
    // the lost daemon (about 1 s of appends measured): the kernel sends SIGTERM when it dies.
    const pid_t parent = ::getppid();
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) std::raise(SIGTERM);  // it died before the request
  }

  const long total = study->members();
  if (rank == 0 && study->spec().sequence == Sequence::kSobol && study->spec().method != Method::kMorris &&
      (study->spec().samples & (study->spec().samples - 1)) != 0 && !opt.quiet)
    std::cerr << "drumcal: ensemble: note: samples = " << study->spec().samples
              << " is not a power of 2; Sobol designs are best balanced at powers of 2\n";
  const int k = study->k();

  // 3a. Workers: evaluate what rank 0 sends until told to stop.
  if (rank != 0) {
    std::deque<std::pair<long, std::vector<double>>> queue;
    bool stop = false;
    while (true) {
      while (true) {
        MPI_Status st;
        int flag = 0;
        if (queue.empty() && !stop) {
          MPI_Probe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &st);
          flag = 1;
        } else {
          MPI_Iprobe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
        }
        if (!flag) break;
        if (st.MPI_TAG == kTagStop) {
          MPI_Recv(nullptr, 0, MPI_BYTE, 0, kTagStop, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
          stop = true;
          break;
        }
        int count = 0;
        MPI_Get_count(&st, MPI_DOUBLE, &count);
        std::vector<double> buf(count);
        MPI_Recv(buf.data(), count, MPI_DOUBLE, 0, kTagAssign, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        queue.emplace_back(static_cast<long>(buf[0]), std::vector<double>(buf.begin() + 1, buf.end()));
      }
      if (queue.empty()) {
        if (stop) break;
        continue;
      }
      auto [index, x] = std::move(queue.front());
      queue.pop_front();
      MemberResult r = study->evaluate(*model, index, x.data());
      r.rank = rank;
      const std::string line = study->to_journal(r);
      MPI_Send(line.data(), static_cast<int>(line.size()), MPI_CHAR, 0, kTagResult, MPI_COMM_WORLD);
    }
    return;
  }

  // 3b. Rank 0: coordinate, journal, and (optionally) evaluate on a second thread.
  try {
    const long resumed = static_cast<long>(done.size());
    std::deque<long> pending;
    for (long i = 0; i < total; ++i)
      if (!done.count(i)) pending.push_back(i);
    const long to_run = static_cast<long>(pending.size());
    std::mutex mu;
    std::vector<MemberResult> local_done;
    auto take = [&]() -> long {
      std::lock_guard<std::mutex> lock(mu);
      if (pending.empty()) return -1;
      const long i = pending.front();
      pending.pop_front();
      return i;
    };
    const bool threads_ok = mpi.provided() >= MPI_THREAD_FUNNELED;
    const bool local_eval = size == 1 || (opt.rank0_evaluates && threads_ok);
    if (size > 1 && opt.rank0_evaluates && !threads_ok)
      std::cerr << "drumcal: ensemble: MPI gives no thread support; rank 0 only coordinates\n";
    std::thread compute;
    // On any error below, the compute thread gets no further member and is joined before the
    // error leaves this scope (a joinable std::thread's destructor would end the process).
    struct JoinCompute {
      std::thread& t;
      std::mutex& m;
      std::deque<long>& p;
      ~JoinCompute() {
        if (!t.joinable()) return;
        {
          std::lock_guard<std::mutex> lock(m);
          p.clear();
        }
        t.join();
      }
    } join_compute{compute, mu, pending};
    std::vector<int> outstanding(size, 0);
    std::vector<bool> stopped(size, false);
    auto assign = [&](int w) {
      // Near the end, hand a second member only to idle workers, so that no worker sits on a
      // queued member while another is idle (the tail would cost up to a member's time).
      if (outstanding[w] >= 1) {
        std::lock_guard<std::mutex> lock(mu);
        if (static_cast<long>(pending.size()) < 2L * size) return;
      }
      const long i = take();
      if (i < 0) {
        if (outstanding[w] == 0 && !stopped[w]) {
          MPI_Send(nullptr, 0, MPI_BYTE, w, kTagStop, MPI_COMM_WORLD);
          stopped[w] = true;
        }
        return;
      }
      std::vector<double> buf(1 + k);
      buf[0] = static_cast<double>(i);
      std::copy(study->values(i), study->values(i) + k, buf.begin() + 1);
      MPI_Send(buf.data(), 1 + k, MPI_DOUBLE, w, kTagAssign, MPI_COMM_WORLD);
      ++outstanding[w];
    };
    // The workers get their first members before rank 0's own thread starts taking members, so
    // that every rank has work even when rank 0 is scheduled first on a loaded machine.
    for (int w = 1; w < size; ++w)
      for (int p = 0; p < std::max(1, opt.prefetch); ++p) assign(w);
    if (local_eval && to_run > 0)
      compute = std::thread([&] {
        for (long i = take(); i >= 0; i = take()) {
          if (g_ensemble_signal.load() != 0) return;
          MemberResult r = study->evaluate(*model, i, study->values(i));
          r.rank = 0;
          std::lock_guard<std::mutex> lock(mu);
          local_done.push_back(std::move(r));
        }
      });

    long stop_after = 0;
    if (const char* s = std::getenv("DRUMCAL_ENSEMBLE_STOP_AFTER")) stop_after = std::atol(s);

    long failed = 0;
    for (const auto& [i, r] : done) failed += r.ok ? 0 : 1;
    ProgressLine progress("ensemble", static_cast<double>(to_run), "members");
    progress.set_enabled(!opt.quiet && to_run > 0);
    long written = 0;
    int backoff_us = 50;
    std::string buf;
    while (written < to_run) {
      g_loop_tick_ns.store(monotonic_ns());
      if (g_ensemble_signal.load() != 0) exit_on_signal(fd, journal, written);
      std::vector<std::string> lines;
      MPI_Status st;
      int flag = 0;
      while (true) {
        MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, &st);
        if (!flag) break;
        int count = 0;
        MPI_Get_count(&st, MPI_CHAR, &count);
        buf.resize(count);
        MPI_Recv(buf.data(), count, MPI_CHAR, st.MPI_SOURCE, kTagResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        --outstanding[st.MPI_SOURCE];
        lines.push_back(buf);
        assign(st.MPI_SOURCE);
      }
      {
        std::vector<MemberResult> mine;
        {
          std::lock_guard<std::mutex> lock(mu);
          mine.swap(local_done);
        }
        for (const auto& r : mine) lines.push_back(study->to_journal(r));
      }
      if (lines.empty()) {
        std::this_thread::sleep_for(std::chrono::microseconds(backoff_us));
        backoff_us = std::min(backoff_us * 2, 2000);
        continue;
      }
      backoff_us = 50;
      for (const auto& line : lines) {
        if (g_ensemble_signal.load() != 0) exit_on_signal(fd, journal, written);
        // Round-trip through the record so that statistics use exactly what the journal holds.
        MemberResult r = study->from_journal(line);
        write_all(fd, line + "\n", journal);
        ++written;
        failed += r.ok ? 0 : 1;
        done.emplace(r.index, std::move(r));
        if (stop_after > 0 && written == stop_after) {
          sync_fd(fd, journal);
          std::fprintf(stderr, "drumcal: ensemble: DRUMCAL_ENSEMBLE_STOP_AFTER=%ld reached; exiting as if killed\n",
                       stop_after);
          std::fflush(stderr);
          std::_Exit(75);
        }
      }
      sync_fd(fd, journal);
      progress.update(static_cast<double>(written),
                      "failed " + std::to_string(failed) + ", total " + std::to_string(done.size()) + "/" +
                          std::to_string(total) + ", " + std::to_string(size) + " rank" + (size > 1 ? "s" : ""));
    }
    if (compute.joinable()) compute.join();
    if (g_ensemble_signal.load() != 0) exit_on_signal(fd, journal, written);
    for (int w = 1; w < size; ++w)
      if (!stopped[w]) {
        MPI_Send(nullptr, 0, MPI_BYTE, w, kTagStop, MPI_COMM_WORLD);
        stopped[w] = true;
      }
    if (to_run > 0)
      progress.finish("failed " + std::to_string(failed) + ", total " + std::to_string(done.size()) + "/" +
                      std::to_string(total));

    std::vector<MemberResult> results;
    results.reserve(done.size());
    for (auto& [i, r] : done) results.push_back(std::move(r));
    RunInfo info;
    info.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    info.ranks = size;
    info.resumed = resumed;
    info.journal = journal;
    if (duplicates > 0)
      std::cerr << "drumcal: ensemble: the journal held " << duplicates << " duplicate record(s); the first of each was used\n";
    const std::string js = study->analyse(results, info);
    // The outputs are staged beside the folder with a link to the journal and swapped into
    // place as a whole; the journal (same file, still locked) is unlisted in the manifest: it
    // only grows while a run is under way.
    StagedFolder stage(dir, "ensemble", ensemble_output_files());
    study->write_outputs(stage.path(), results, js);
    const fs::path link = fs::path(stage.path()) / "journal.jsonl";
    std::error_code ec;
    fs::create_hard_link(journal, link, ec);
    if (ec) fs::copy_file(journal, link, ec);
    if (ec) throw std::runtime_error("cannot place the journal in '" + stage.path() + "': " + ec.message());
    stage.commit("ok", "", {"journal.jsonl"});
    ::close(fd);
    fd = -1;
    if (!opt.quiet) print_summary(js, dir, info.wall_time_s, size);
  } catch (const std::exception& e) {
    if (size > 1) {
      std::cerr << "drumcal: error: " << e.what() << "\n";
      MPI_Abort(MPI_COMM_WORLD, 3);
    }
    throw;
  }
}

}  // namespace drumcal::uq
