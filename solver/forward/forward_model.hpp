#pragma once
/// \file forward_model.hpp
/// The one interface through which inverse/ and uq/ call a forward model. They never look
/// behind it: a drum solver, an analytic test model (Rosenbrock, Ishigami) or a surrogate are
/// all a ForwardModel.
///
/// Parameters are addressed by scene key (the path `--set` takes, e.g. "wall.specularity"), so a
/// parameter point is a set of scene overrides. Each Case is one speed with its own parameter
/// point (speed-dependent parameters are then just different points per case).
///
/// Thread safety: evaluate_case is const and must be callable concurrently from several threads
/// (no global state). evaluate() runs a batch of cases concurrently on `threads` threads.
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace drumcal {

/// Opaque solver state that an evaluation may hand back for warm-starting a later one.
struct SolverState;

/// Scene-key -> value. Keys are validated by the model (unknown key: std::invalid_argument).
using ParameterPoint = std::map<std::string, double>;

struct ProfileSample {
  double r_over_R;  ///< distance from the centre along the 30-degree line / R
  double u_t;       ///< tangential solids velocity [m/s], positive with the wall motion
};

/// A named level of cost and accuracy: a set of scene overrides ("numerics.cell_size_m" = "0.01",
/// "numerics.mode" = "steady", ...). An empty fidelity uses the base scene as it is.
/// `cold_overrides` apply on top of `overrides` only to a case that starts cold (no usable warm
/// start): e.g. a longer spin-up from the initial bed ("numerics.revolutions" = "4") where a
/// warm-started case, which starts from a settled neighbour, runs a shorter fixed length.
struct Fidelity {
  std::string name = "default";
  std::vector<std::pair<std::string, std::string>> overrides;
  std::vector<std::pair<std::string, std::string>> cold_overrides;
  /// The drum model with numerics.step = "coupled": where the coupled step finds no steady state,
  /// true runs the segregated steady mode (and its transient fallback) instead, as `drumcal run`
  /// does; false makes the case fail with the coupled step's reason, so that a fit never mixes
  /// the two routes' results (another model: gas phase in, no steady state).
  bool coupled_fallback = true;
};

struct Case {
  double rpm = 20.0;
  ParameterPoint parameters;
  /// Scene keys whose output derivatives are asked for (CaseResult::derivatives); empty: none.
  std::vector<std::string> derivative_keys;
  std::shared_ptr<const SolverState> warm_start;  ///< may be null (cold start)
  /// Non-empty: the model also writes its run folder here (the drum model: the folder of
  /// `drumcal run`, result.json included, for the scene it ran). Models without one ignore it.
  std::string output_dir;
};

/// Derivatives of one CaseResult's outputs with respect to the keys of Case::derivative_keys, per
/// file unit of each key. The drum model gives them for a coupled steady state (the steady
/// sensitivities, docs/sensitivities.md); a model or run that cannot says why in `reason`.
struct OutputDerivatives {
  bool ok = false;
  std::string reason;                   ///< empty when ok
  std::string method;                   ///< how they were computed
  std::vector<std::string> keys;        ///< as asked
  /// Per key: "ok", "one-sided (at the range's end)", or why there is no derivative (then that
  /// key's entries are NaN).
  std::vector<std::string> key_status;
  std::vector<double> angle_of_repose_deg;       ///< per key
  std::vector<double> active_layer_thickness_m;  ///< per key (NaN without an active layer)
  std::vector<std::vector<double>> profile;      ///< [i][j]: d CaseResult::profile[i].u_t / d key j
  std::vector<std::string> kinks;       ///< outputs at a kink, each with what was done there
  double wall_time_s = 0;               ///< cost of the derivatives alone (inside wall_time_s)
};

/// The outputs of one forward evaluation of one speed: what the fit (inverse::CaseOutcome), the
/// studies and the fidelity ladder (LadderRow) hold, each with only its own fields beside it.
struct CaseResult {
  double rpm = 0.0;                ///< the case's speed
  bool ok = false;                 ///< the evaluation finished and measured the angle of repose
  std::string reason;              ///< empty when ok; otherwise why it failed (time, cell, quantity)
  std::string mode;                ///< "steady" or "transient" (or "analytic")
  std::string mode_reason;         ///< why the mode is what it is (drum model; else empty)
  std::string steadiness;          ///< drum model: numerics.auto_steady's note (else empty)
  double angle_of_repose_deg = 0;  ///< dynamic angle of repose (alpha_s = 0.3 iso-line)
  double active_layer_thickness_m = 0;  ///< 0 when none was found
  std::vector<ProfileSample> profile;   ///< the valid points only
  std::map<std::string, double> extra;  ///< further scalar outputs a model offers
  double wall_time_s = 0;          ///< the cost of this case
  long steps = 0;                  ///< time steps or nonlinear iterations spent
  int cells = 0;                   ///< grid cells (drum model; else 0)
  std::shared_ptr<const SolverState> state;  ///< final state, for warm starts (may be null)
  OutputDerivatives derivatives;             ///< when Case::derivative_keys was not empty
};

class ForwardModel {
 public:
  virtual ~ForwardModel() = default;
  /// One speed at one parameter point.
  virtual CaseResult evaluate_case(const Case& c, const Fidelity& f) const = 0;
  /// Scene keys this model accepts as parameters (for validation and for listing).
  virtual std::vector<std::string> parameter_keys() const = 0;
  virtual std::string name() const = 0;

  /// A batch of cases evaluated concurrently on up to `threads` threads (order preserved); each
  /// result's rpm is its case's.
  std::vector<CaseResult> evaluate(const std::vector<Case>& cases, const Fidelity& f,
                                   int threads = 1) const;
};

}  // namespace drumcal
