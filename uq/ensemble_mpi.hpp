#pragma once
/// \file ensemble_mpi.hpp
/// The ensemble layer: runs a study's members on MPI ranks (Open MPI), journals every finished
/// member, resumes after a kill, and writes the study's outputs. `mpirun -np N drumcal
/// ensemble STUDY` and plain `drumcal ensemble STUDY` (one rank, MPI singleton) run the same code.
///
/// Scheduling (dynamic): rank 0 owns the list of unfinished members (ascending index) and hands
/// out member indices with their parameter values; each worker holds up to `prefetch`
/// assignments so that it never waits for rank 0 between members; a result returns to rank 0,
/// which journals it and sends the worker its next member. Rank 0 also evaluates members itself
/// on a second thread (MPI_THREAD_FUNNELED: only its main thread calls MPI) unless
/// `rank0_evaluates` is off; with one rank it is the only evaluator.
///
/// Journal DIR/journal.jsonl: a header line (study fingerprint, method, samples, seed) and one
/// JSON record per finished member (index, inputs, outputs, status, reason, time_s, rank),
/// written by rank 0 only and fsync'ed before the member counts as done. A restart with the
/// same command reads it, drops a torn last line, skips every recorded member, and computes only
/// the rest; a journal of a different study, sample size or seed is refused with an InputError.
/// Statistics are computed from the members sorted by index, never in arrival order, so the
/// same seed gives byte-identical indices for any number of ranks and across restarts.
///
/// Test hook: the environment variable DRUMCAL_ENSEMBLE_STOP_AFTER=K makes rank 0 exit
/// abruptly (status 75, no outputs written) right after journaling its K-th member of the run,
/// as a kill would.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "forward/forward_model.hpp"
#include "study_spec.hpp"

namespace drumcal::uq {

struct EnsembleOptions {
  std::string out_dir;                 ///< empty: [output].dir of the study, else out/<stem>
  long samples = 0;                    ///< > 0 overrides method.samples
  std::optional<std::uint64_t> seed;   ///< overrides method.seed
  bool rank0_evaluates = true;         ///< rank 0 evaluates members besides coordinating
  int prefetch = 2;                    ///< assignments a worker holds at once
  bool quiet = false;                  ///< no progress line, no summary on stdout
};

using ModelFactory = std::function<std::unique_ptr<ForwardModel>(const StudySpec&)>;

/// Thrown on ranks other than 0 for an input error that rank 0 reports: the command exits with
/// `code` without printing (rank 0 prints the message once).
struct SilentExit : std::runtime_error {
  explicit SilentExit(int c) : std::runtime_error("silent exit"), code(c) {}
  int code;
};

/// Runs the ensemble on MPI_COMM_WORLD; initialises MPI (MPI_Init_thread) if needed and
/// finalises it. Throws InputError (rank 0) or SilentExit (other ranks) on bad input.
void run_ensemble(const std::string& study_file, const EnsembleOptions& options,
                  const ModelFactory& factory);

}  // namespace drumcal::uq
