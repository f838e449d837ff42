#pragma once
/// \file fit_spec.hpp
/// Fit specification: which model, which targets and speeds, which parameters (by scene key) with
/// bounds, scale, start and sharing, the weights of the terms, the optimiser and its options, the
/// fidelity and the threads. Read from TOML (experiments/fits/case06.toml is an example):
///
///     title = "case 06: shared phi and delta with k_lo, k_hi"
///     threads = 2
///     [model]
///     name = "drum"                          # or an analytic test model: "drum_surrogate",
///                                            # "rosenbrock", "failing_surrogate"
///     base_scene = "../study/case06.toml"    # relative to this file (drum only)
///     overrides = ["wall.collisional=true"]  # like --set, applied to the base scene
///     [targets]
///     file = "../targets/dem-drum.toml"
///     speeds = [20, 42, 65]
///     [weights]
///     angle = 1.0
///     profile = 1.0
///     active_layer = 0.0
///     normalise_groups = true                # each group (angle, profile, active layer) counts
///                                            # as a whole: its residuals are divided by
///                                            # sqrt(its size), see engine.hpp
///     [adequacy]                             # when the report says the model cannot fit
///     reduced_chi2_threshold = 4.0           # a group's chi^2 / n above this
///     slope_sigmas = 2.0                     # tan(angle)-rpm slopes differ by more than this
///                                            # many standard errors of the targets' slope
///     [[parameter]]
///     key = "wall.specularity"
///     bounds = [0.001, 1.0]
///     scale = "log"                          # "linear" | "log"
///     start = 0.1                            # or start = [a, b, c], one per speed
///     shared = true                          # or per_speed = true
///     [optimizer]
///     name = "ceres_lm"                      # see optimizer_names()
///     max_evaluations = 300
///     ...                                    # see OptimizerOptions
///     [fidelity]
///     name = "default"
///     overrides = ["numerics.cell_size_m=0.01", "numerics.mode=steady"]
///     cold_overrides = ["numerics.revolutions=4"]  # on top of overrides, only for a case that
///                                            # starts cold (no earlier solution to warm-start from)
///     warm_starts = true                     # false: every case starts cold (reproducible
///                                            # outputs independent of the evaluation order)
///     coupled_fallback = true                # false: a case the coupled steady step cannot
///                                            # reach fails instead of running the segregated
///                                            # step (Fidelity::coupled_fallback)
///
/// Errors are drumcal::InputError naming file, line, key and the allowed range.
#include <string>
#include <utility>
#include <vector>

#include "forward/forward_model.hpp"

namespace drumcal::inverse {

enum class Scale { kLinear, kLog };

struct ParameterSpec {
  std::string key;  ///< scene key, e.g. "models.friction.k_lo"
  double lo = 0, hi = 1;
  Scale scale = Scale::kLinear;
  std::vector<double> start;  ///< one value (shared or all speeds) or one per speed
  bool per_speed = false;
  int line = 0;
};

/// Options of every optimiser (each uses the ones that apply to it). Defaults suit a noisy
/// forward model evaluated in the scaled space [0,1]^n.
struct OptimizerOptions {
  std::string name = "ceres_lm";   ///< canonical name (canonical_optimizer_name)
  int max_evaluations = 300;       ///< parameter points requested by the optimiser (cache hits
                                   ///< included; not forward solves), shared by all starts
  int max_iterations = 100;        ///< Ceres iterations per start
  /// Wall-time budget of the optimiser runs [s] (0: none). Checked after each Ceres iteration
  /// and before each NLopt evaluation; the evaluations running then finish first, and the
  /// identifiability analysis at the best point still runs. Status "max_wall_time".
  double max_wall_time_s = 0.0;
  double function_tolerance = 1e-8;  ///< Ceres function_tolerance; NLopt ftol_rel
  double parameter_tolerance = 1e-6; ///< Ceres parameter_tolerance; NLopt xtol_rel (scaled space)
  double gradient_tolerance = 1e-10; ///< Ceres gradient_tolerance
  double fd_step = 1e-2;           ///< central-difference step in scaled units (each side)
  double covariance_fd_step = 0;   ///< step for the Jacobian at the optimum (0: fd_step)
  double initial_step = 0.1;       ///< NLopt initial step in scaled units
  int multistart = 1;              ///< local runs from the start and (n-1) design points
  std::string multistart_design = "lhs";  ///< "lhs" or "random" (seeded)
  unsigned seed = 1;               ///< seed of the multistart design and of NLopt's global codes
  std::string local_optimizer = "bobyqa";  ///< local optimiser of mlsl_lds
  double failure_penalty_factor = 10.0;  ///< NLopt: failed point costs factor*max(1, worst ok misfit)
  double svd_flag_ratio = 1e-3;    ///< flag combinations with s_i/s_max below this
  bool bounds_line_search = false; ///< Ceres: projected line search after each bounded step
  /// Ceres' initial_trust_region_radius (its default 1e4: Levenberg-Marquardt's first step is
  /// nearly Gauss-Newton). A smaller radius damps the first steps, which keeps a model with a
  /// bounded basin of convergence (the coupled steady route) near its start.
  double initial_trust_region_radius = 1e4;
  /// How the Jacobian of the residuals is taken (Ceres' steps, the covariance, the
  /// identifiability): "central" (2n + 1 points, fd_step) or "exact" (the forward model's own
  /// output derivatives, one point: the drum model's steady sensitivities of a coupled steady
  /// state, docs/sensitivities.md). With "exact", a point whose derivatives are not available
  /// (a transient or segregated run, a key outside the coupled residual) falls back to central
  /// differences, and the fit's output counts those points.
  std::string derivatives = "central";
};

struct FitSpec {
  std::string file;         ///< the spec file
  std::string title;
  std::string model = "drum";
  std::string base_scene;   ///< resolved relative to the spec file (drum only)
  std::vector<std::pair<std::string, std::string>> model_overrides;  ///< [model].overrides, --set
  std::string targets_file; ///< resolved relative to the spec file
  int base_scene_line = 0;  ///< lines of model.base_scene and targets.file (for messages)
  int targets_file_line = 0;
  std::vector<double> speeds;
  std::vector<ParameterSpec> parameters;
  double weight_angle = 1.0;
  double weight_profile = 1.0;
  double weight_active_layer = 0.0;
  /// [weights].normalise_groups: each residual of a group (kind angle, profile or active layer,
  /// over all speeds) is divided by sqrt(n_group), so each group adds its weight^2 times its
  /// mean squared standardised residual to 2 misfit, whatever its size.
  bool normalise_groups = false;
  double reduced_chi2_threshold = 4.0;  ///< [adequacy]: flag a group whose chi^2 / n exceeds it
  double slope_sigmas = 2.0;            ///< [adequacy]: flag a slope difference beyond this many
                                        ///< standard errors of the targets' tan(angle) slope
  OptimizerOptions optimizer;
  Fidelity fidelity;
  /// [fidelity].warm_starts: start each new case from the nearest earlier solution (cheaper; its
  /// outputs then depend on the order of evaluation, a noise the finite differences see). false:
  /// every case starts cold, so one parameter point always gives the same outputs.
  bool warm_starts = true;
  int threads = 2;
};

/// Reads and validates a fit spec (paths in it are resolved relative to its folder; load_fit_spec
/// also checks that the base scene and the targets file exist, parse_fit_spec reads text only).
FitSpec load_fit_spec(const std::string& path);
FitSpec parse_fit_spec(const std::string& text, const std::string& file, const std::string& base_dir);

/// All optimiser names accepted (canonical form).
const std::vector<std::string>& optimizer_names();
/// Canonical name for `name` (case-insensitive; NLopt spellings such as "LN_BOBYQA" accepted);
/// throws std::invalid_argument listing the valid names.
std::string canonical_optimizer_name(const std::string& name);
bool is_ceres_optimizer(const std::string& canonical);

/// Splits "key=value" (as --set takes); throws InputError naming `where` if malformed.
std::pair<std::string, std::string> split_override(const std::string& kv, const std::string& where);

}  // namespace drumcal::inverse
