#pragma once
// Synthetic twin on the DRUM forward model (issue 5, "What it must show"), for the tests in
// tests/inverse (fast variant) and tests/slow (reduced twin): targets are the model's own outputs
// at known parameters (cold start, fixed-length run, so bit-identical at the truth), then a fit
// from a distant start must recover the parameters. The full 4-parameter, 3-speed twin is
// experiments/twin/ (results/summary.md there).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "fit.hpp"
#include "fit_spec.hpp"
#include "forward/drum_model.hpp"
#include "targets.hpp"

namespace drumcal::twin_test {

struct TwinParameter {
  std::string key;
  double truth, lo, hi, start;
  inverse::Scale scale;
  double rel_tol = 0.02;  ///< |recovered - truth| / truth asserted below this
};

struct TwinCase {
  std::vector<TwinParameter> parameters;
  std::vector<double> speeds;
  std::vector<double> r_over_R;  ///< profile targets at the model's own samples (0.05 apart)
  std::vector<std::pair<std::string, std::string>> fidelity;
  int max_evaluations = 60;
  double fd_step = 0.05;
  double initial_step = 0.1;
  double function_tolerance = 1e-4;   ///< Ceres function_tolerance / NLopt ftol_rel
  double parameter_tolerance = 1e-3;  ///< Ceres parameter_tolerance / NLopt xtol_rel
};

inline std::unique_ptr<ForwardModel> twin_model() {
  return make_drum_model(std::string(DRUMCAL_SOURCE_ROOT) + "/experiments/study/case06.toml",
                         {{"wall.collisional", "true"}, {"wall.frictional", "true"}});
}

inline Fidelity twin_fidelity(const TwinCase& tc) { return Fidelity{"twin test", tc.fidelity, {}}; }

inline ParameterPoint truth_point(const TwinCase& tc) {
  ParameterPoint p;
  for (const auto& q : tc.parameters) p[q.key] = q.truth;
  return p;
}

/// The model's outputs at the truth as targets (angle sigma 0.5 deg, profile 0.01 m/s or 5 %).
inline inverse::Targets twin_targets(const ForwardModel& model, const TwinCase& tc) {
  inverse::Targets t;
  t.file = "synthetic twin (drum model, in memory)";
  t.provenance.label = "synthetic twin on the drum model";
  for (double rpm : tc.speeds) {
    Case c;
    c.rpm = rpm;
    c.parameters = truth_point(tc);
    const CaseResult r = model.evaluate_case(c, twin_fidelity(tc));
    EXPECT_TRUE(r.ok) << r.reason;
    inverse::SpeedTarget st;
    st.rpm = rpm;
    st.angle_deg = r.angle_of_repose_deg;
    st.angle_sigma_deg = 0.5;
    for (double rr : tc.r_over_R) {
      double u = std::numeric_limits<double>::quiet_NaN();
      for (const auto& p : r.profile)
        if (std::abs(p.r_over_R - rr) < 1e-9) u = p.u_t;
      EXPECT_TRUE(std::isfinite(u)) << "no valid profile sample at r/R = " << rr;
      st.profile.push_back({rr, u, std::max(0.01, 0.05 * std::abs(u))});
    }
    t.speeds.push_back(st);
  }
  return t;
}

inline inverse::FitSpec twin_spec(const TwinCase& tc, const std::string& optimizer) {
  inverse::FitSpec s;
  s.file = "drum twin test spec";
  s.title = "drum twin test";
  s.model = "drum";
  s.speeds = tc.speeds;
  for (const auto& q : tc.parameters) {
    inverse::ParameterSpec p;
    p.key = q.key;
    p.lo = q.lo;
    p.hi = q.hi;
    p.scale = q.scale;
    p.start = {q.start};
    s.parameters.push_back(p);
  }
  s.optimizer.name = optimizer;
  s.optimizer.max_evaluations = tc.max_evaluations;
  s.optimizer.fd_step = tc.fd_step;
  s.optimizer.initial_step = tc.initial_step;
  s.optimizer.function_tolerance = tc.function_tolerance;
  s.optimizer.parameter_tolerance = tc.parameter_tolerance;
  s.fidelity = twin_fidelity(tc);
  s.warm_starts = false;  // outputs independent of the order of evaluation
  s.threads = 1;
  return s;
}

/// Fits with `optimizer` and checks each parameter against its truth within its rel_tol.
inline void expect_twin_recovered(const TwinCase& tc, const std::string& optimizer) {
  const auto model = twin_model();
  const inverse::Targets targets = twin_targets(*model, tc);
  inverse::FitRunOptions ro;
  ro.progress = false;
  const inverse::FitResult r = inverse::run_fit(twin_spec(tc, optimizer), targets, *model, ro);
  ASSERT_FALSE(r.x.empty()) << r.status << ": " << r.message;
  EXPECT_LT(r.misfit, r.initial_misfit);
  for (size_t i = 0; i < tc.parameters.size(); ++i) {
    const auto& q = tc.parameters[i];
    const double rel = std::abs(r.x[i] - q.truth) / q.truth;
    EXPECT_LT(rel, q.rel_tol) << optimizer << ": " << q.key << " = " << r.x[i] << ", truth " << q.truth
                            << ", start " << q.start << " (" << r.status << ", " << r.points
                            << " points, misfit " << r.misfit << " from " << r.initial_misfit << ")";
    const double sd = r.ident.ok && i < static_cast<size_t>(r.ident.std.size()) ? r.ident.std[i] : NAN;
    std::cout << "[twin] " << optimizer << " " << q.key << " = " << r.x[i] << " (truth " << q.truth
              << ", rel. error " << rel << ", 1-sigma from the targets' sigmas " << sd / q.truth << " relative), "
              << r.points << " points, " << r.case_solves << " solves, " << r.wall_time_s << " s, misfit "
              << r.misfit << " (" << r.status << ")\n";
  }
}

}  // namespace drumcal::twin_test
