#pragma once
/// \file engine.hpp
/// The evaluation engine between the optimisers and a ForwardModel.
///
///  - Residual: for each speed s and each term, r = w (sim - target) / sigma:
///      angle of repose                     "angle@<rpm>rpm"
///      each target profile point           "profile@<rpm>rpm[r/R=<r>]" (the simulated profile is
///                                          linearly interpolated to the target r/R; up to 0.1
///                                          beyond its ends the end value is used and counted)
///      active layer (if its weight > 0)    "active_layer@<rpm>rpm"
///    misfit = 0.5 * sum r^2 (the Ceres cost). Terms of weight 0 are left out. With the spec's
///    [weights].normalise_groups, w of each term is divided by sqrt(n), n the number of terms
///    of its kind (angle, profile or active layer) over all speeds, so each group adds
///    w^2 * mean((sim - target)^2 / sigma^2) to 2 misfit.
///  - Concurrency: a batch of parameter points becomes one batch of Cases (points x speeds) for
///    ForwardModel::evaluate on `threads` threads; batches from several threads (multistart) may
///    run at once.
///  - Cache: each Case is cached by (rpm, exact scene-key parameter point), so a point is never
///    solved twice and a finite-difference column of a per-speed parameter re-solves only its own
///    speed. Points are also cached by their exact scaled vector. Concurrent requests for a case
///    already in flight wait for it instead of solving it again.
///  - Warm start: a new case gets the CaseResult::state of the nearest (Euclidean distance in
///    the scaled parameters it depends on) earlier finished case of the same speed; none when the
///    spec's [fidelity].warm_starts is false (every case cold, outputs independent of history).
///  - Failure: a case with ok = false (or an exception) makes the point failed, with its reason
///    ("20 rpm: <reason>"); the point's misfit is +inf. Never thrown.
///  - History: every distinct point, in order of completion, with time, outputs and status. An
///    observer (set_point_observer) sees each new point as it completes, in index order, so a
///    long fit can write its history as it goes.
#include <Eigen/Dense>

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "fit_spec.hpp"
#include "forward/forward_model.hpp"
#include "common/progress.hpp"
#include "parameter_space.hpp"
#include "targets.hpp"

namespace drumcal::inverse {

/// One speed of a parameter point: the model's result, shared with the case cache (never null),
/// and what the engine adds to it.
struct CaseOutcome {
  std::shared_ptr<const CaseResult> result;
  bool warm_started = false;
  int extrapolated_profile_points = 0;  ///< target points beyond the simulated profile's ends
};

struct PointEvaluation {
  long index = -1;     ///< order of completion (0-based)
  double time_s = 0;   ///< seconds since the engine started, at completion
  std::string stage;   ///< who asked (optimiser, start, "jacobian", ...)
  std::vector<double> u, x;  ///< scaled and physical parameters
  std::vector<CaseOutcome> cases;  ///< in speed order
  bool ok = false;
  std::string reason;
  std::vector<double> residuals;  ///< empty when failed
  double misfit = 0;              ///< 0.5 sum r^2; +inf when failed
};

struct ResidualInfo {
  std::string name;
  std::string kind;  ///< "angle", "profile", "active_layer"
  double rpm = 0;
  double r_over_R = 0;  ///< profile points only
  double target = 0, sigma = 0, weight = 0;
};

class Engine {
 public:
  using EvalPtr = std::shared_ptr<const PointEvaluation>;

  /// Validates that every speed has a target and every parameter key is one the model accepts
  /// (InputError otherwise). The model, targets and space must outlive the engine.
  Engine(const ForwardModel& model, Fidelity fidelity, const Targets& targets, const FitSpec& spec,
         const ParameterSpace& space, int threads);

  /// Evaluates points concurrently (order preserved). Never throws for a failed model case.
  std::vector<EvalPtr> evaluate(const std::vector<std::vector<double>>& us,
                                const std::string& stage, int threads = 0);
  EvalPtr evaluate(const std::vector<double>& u, const std::string& stage, int threads = 0);

  /// Jacobian of the residuals with respect to the scaled parameters. With the spec's
  /// optimizer.derivatives = "exact": from the forward model's output derivatives at u (one
  /// point, every case asked for them); where they are not available, and always with
  /// "central": by central differences of half-width h (one-sided at a bound, where the stencil
  /// would leave [0,1], or where one side fails), the 2n+1 points evaluated as one concurrent
  /// batch.
  struct Jacobian {
    bool ok = false;
    std::string reason;
    std::string method;           ///< "exact" or "central differences"
    std::string fallback_reason;  ///< "exact" asked for but not available: why (method is then central)
    Eigen::MatrixXd J;
    Eigen::VectorXd r;
    int one_sided_columns = 0;
    int failed_columns = 0;  ///< columns set to zero because both sides failed
    std::vector<int> failed_column_index;      ///< which ones
    std::vector<std::string> failed_column_reason;  ///< the reason of one of its failed points
  };
  Jacobian jacobian(const std::vector<double>& u, double h, const std::string& stage,
                    int threads = 0);
  /// Always by central differences (the comparison beside an exact Jacobian).
  Jacobian central_jacobian(const std::vector<double>& u, double h, const std::string& stage, int threads = 0);

  const std::vector<ResidualInfo>& residual_info() const { return info_; }
  size_t residual_count() const { return info_.size(); }
  const ParameterSpace& space() const { return space_; }
  const std::vector<const SpeedTarget*>& speed_targets() const { return speed_targets_; }
  int threads() const { return threads_; }

  bool exact_derivatives() const { return exact_; }
  long exact_jacobians() const { return exact_jacobians_.load(); }
  long fallback_jacobians() const { return fallback_jacobians_.load(); }  ///< "exact" asked, central taken
  std::string first_fallback_reason() const;  ///< why the first of those fell back (empty: none did)
  long points() const;            ///< distinct points evaluated
  long case_solves() const { return case_solves_.load(); }
  long case_cache_hits() const { return case_hits_.load(); }
  long point_cache_hits() const { return point_hits_.load(); }
  long failed_points() const;
  std::vector<EvalPtr> history() const;
  EvalPtr best() const;  ///< best ok point so far (null if none)
  double worst_ok_misfit() const;
  double elapsed_s() const;

  /// Progress line updated after each point (may be null). Not owned.
  void set_progress(ProgressLine* p) { progress_ = p; }

  /// Called once per new distinct point, in index order, while the engine's lock is held (keep it
  /// short: one CSV line). It must not call back into the engine. If it throws, the engine stops
  /// calling it and keeps the message (observer_error); the fit itself goes on.
  using PointObserver = std::function<void(const PointEvaluation&)>;
  void set_point_observer(PointObserver f) { observer_ = std::move(f); }
  std::string observer_error() const;

  /// Asked by the optimisers after each Ceres iteration and before each NLopt evaluation: a
  /// non-empty status ("stopped", "max_wall_time") ends the run with that status and message.
  /// The evaluations already running finish first. Must be thread-safe (it is called from the
  /// optimiser threads); set before the fit starts.
  struct StopRequest {
    std::string status, message;
    bool requested() const { return !status.empty(); }
  };
  using StopCheck = std::function<StopRequest()>;
  void set_stop_check(StopCheck f) { stop_check_ = std::move(f); }
  StopRequest stop_request() const { return stop_check_ ? stop_check_() : StopRequest{}; }

 private:
  struct CaseEntry;
  std::shared_ptr<CaseEntry> find_warm_start_locked(size_t speed, const std::vector<double>& sub) const;
  void residuals_for(PointEvaluation& pe) const;
  /// The exact Jacobian at an evaluated point; false with *why when a case lacks derivatives.
  bool exact_jacobian(const PointEvaluation& pe, Eigen::MatrixXd* J, std::string* why) const;

  const ForwardModel& model_;
  Fidelity fidelity_;
  const ParameterSpace& space_;
  std::vector<const SpeedTarget*> speed_targets_;
  std::vector<ResidualInfo> info_;
  double w_angle_, w_profile_, w_al_;
  int threads_;
  bool warm_starts_;
  bool exact_ = false;
  std::atomic<long> exact_jacobians_{0}, fallback_jacobians_{0};
  std::string first_fallback_reason_;  ///< guarded by mutex_

  mutable std::mutex mutex_;
  std::map<std::pair<double, ParameterPoint>, std::shared_ptr<CaseEntry>> case_cache_;
  std::vector<std::vector<std::shared_ptr<CaseEntry>>> done_by_speed_;
  std::map<std::vector<double>, EvalPtr> point_cache_;
  std::vector<EvalPtr> history_;
  EvalPtr best_;
  double worst_ok_ = 0;
  long failed_ = 0;
  std::atomic<long> case_solves_{0}, case_hits_{0}, point_hits_{0};
  ProgressLine* progress_ = nullptr;
  PointObserver observer_;
  std::string observer_error_;
  StopCheck stop_check_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace drumcal::inverse
