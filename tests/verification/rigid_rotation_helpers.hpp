#pragma once
// Helpers shared by the verification tests that start a drum from a uniform field or compare it
// with rigid rotation omega x r (test_solver_analytic.cpp, test_steady_verification.cpp).
#include <algorithm>
#include <cmath>

#include "core/two_fluid_solver.hpp"

namespace drumcal::test_support {

/// Fills every cell with alpha_s = a at rest (the caller then calls refresh_closures()).
inline void fill_uniform(TwoFluidSolver& s, double a) {
  FlowField& f = s.field();
  f.alpha_s.setConstant(a);
  f.us_x.setZero();
  f.us_y.setZero();
  f.ug_x.setZero();
  f.ug_y.setZero();
  f.p.setZero();
}

/// || u - omega x r || in the area-weighted L2 norm [m/s] of the solids (`gas`: of the gas).
inline double deviation_from_rigid(const TwoFluidSolver& s, double omega, bool gas = false) {
  const auto& m = s.mesh();
  const auto& f = s.field();
  double sum = 0, area = 0;
  for (int c = 0; c < m.num_cells(); ++c) {
    const Eigen::Vector2d x = m.centroid(c);
    const double ux = gas ? f.ug_x[c] : f.us_x[c], uy = gas ? f.ug_y[c] : f.us_y[c];
    sum += m.area(c) * (std::pow(ux + omega * x.y(), 2) + std::pow(uy - omega * x.x(), 2));
    area += m.area(c);
  }
  return std::sqrt(sum / area);
}

/// max over cells of |u - omega x r| [m/s], over both phases (`with_gas` = false: the solids only).
inline double max_deviation_from_rigid(const TwoFluidSolver& s, double omega, bool with_gas = true) {
  const auto& m = s.mesh();
  const auto& f = s.field();
  double worst = 0;
  for (int c = 0; c < m.num_cells(); ++c) {
    const Eigen::Vector2d x = m.centroid(c);
    worst = std::max(worst, std::hypot(f.us_x[c] + omega * x.y(), f.us_y[c] - omega * x.x()));
    if (with_gas) worst = std::max(worst, std::hypot(f.ug_x[c] + omega * x.y(), f.ug_y[c] - omega * x.x()));
  }
  return worst;
}

}  // namespace drumcal::test_support
