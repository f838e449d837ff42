#pragma once
/// \file study.hpp
/// A study made concrete: its design (every member's unit point and parameter values), the
/// evaluation of one member through the ForwardModel interface, and the analysis of the
/// finished members into study.json, members.csv and plots.
///
/// A member is one parameter point evaluated at every speed of the study (one Case per speed;
/// a speed-bound parameter enters only its speed's case). Its outputs are the study's outputs of
/// interest; an output it could not produce is NaN (JSON null) and the member is "failed" with
/// the reason.
///
/// Failed members (the strategy, per output of interest):
///  - sobol: the design's structure is kept. A Saltelli row j (A_j, B_j and every A_B^(i)_j) is
///    used for an output only when all k + 2 of its members have that output; otherwise the whole
///    row is dropped. The remaining rows are still a complete Saltelli design, so the estimators
///    stay consistent; they then estimate the indices of the model restricted to the region
///    where it succeeds (exactly so when the failure region is a product set). Rows used and
///    dropped are reported per output.
///  - morris: an elementary effect needs both points of its step; a step with a failed end is
///    dropped, the other steps of the trajectory are kept. Effects used are reported per factor.
///  - propagation: failed members are left out of the statistics, with a count.
/// In all cases study.json reports the failure count and fraction, the commonest reasons, and
/// where the failures lie: per parameter, the range of the failed members' values and a
/// 10-bin histogram of failed against all members over the parameter's sampled range.
#include <cstdint>
#include <string>
#include <vector>

#include "forward/forward_model.hpp"
#include "study_spec.hpp"

namespace drumcal::uq {

struct MemberResult {
  long index = 0;
  std::vector<double> inputs;   ///< parameter values, in StudyInputs order
  std::vector<double> outputs;  ///< one per output of interest (NaN: not available)
  bool ok = false;
  std::string reason;
  double time_s = 0;
  int rank = 0;
};

struct RunInfo {
  double wall_time_s = 0;
  int ranks = 1;
  long resumed = 0;  ///< members taken from an earlier run's journal
  std::string journal;
};

class Study {
 public:
  /// Builds the design. Throws InputError when the method cannot use the inputs.
  Study(StudySpec spec, StudyInputs inputs);

  const StudySpec& spec() const { return spec_; }
  const StudyInputs& inputs() const { return inputs_; }
  int k() const { return inputs_.k(); }
  long members() const { return members_; }
  const double* unit_point(long i) const { return &unit_[static_cast<size_t>(i) * k()]; }
  const double* values(long i) const { return &values_[static_cast<size_t>(i) * k()]; }
  const std::string& fingerprint() const { return fingerprint_; }
  std::vector<std::string> output_names() const;

  /// Evaluates member `index` at parameter values `x` (size k). Never throws for model
  /// failures: they come back as ok = false with the reason.
  MemberResult evaluate(const ForwardModel& model, long index, const double* x) const;

  /// The analysis of all members (results sorted by index, one per member) as study.json text.
  std::string analyse(const std::vector<MemberResult>& results, const RunInfo& info) const;

  /// Writes DIR/study.json, DIR/members.csv and the PNGs (atomically; PNGs skipped with a
  /// warning when gnuplot is missing or fails).
  void write_outputs(const std::string& dir, const std::vector<MemberResult>& results,
                     const std::string& study_json) const;

  /// One journal record (a JSON object on one line, no newline) and back. from_journal checks
  /// the record against the design (index range, inputs) and throws std::runtime_error on a
  /// mismatch.
  std::string to_journal(const MemberResult& r) const;
  MemberResult from_journal(const std::string& line) const;

 private:
  StudySpec spec_;
  StudyInputs inputs_;
  long members_ = 0;
  std::vector<double> unit_, values_;
  std::string fingerprint_;
  // Morris bookkeeping
  int morris_levels_ = 0;
  double morris_delta_ = 0;
  std::vector<int> morris_factor_;
  std::vector<double> morris_step_;
};

/// Evaluates every member in this process on `threads` threads, without a journal: the
/// estimators' path for tests and library users. Returns study.json text.
std::string run_study_in_process(const Study& study, const ForwardModel& model, int threads = 1,
                                 std::vector<MemberResult>* results = nullptr);

}  // namespace drumcal::uq
