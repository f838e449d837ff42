#include "coupled/sensitivity.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "common/input_error.hpp"
#include "coupled/jacobian.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal::coupled {

namespace {
double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// F of the steady problem of `scene` with `key` set to `value` (file units), at x.
Eigen::VectorXd residual_at(const Scene& scene, const DrumMesh& mesh, double volume, const Eigen::VectorXd& x,
                            const std::string& key, double value) {
  Scene s = scene;
  apply_parameter(s, key, value, "sensitivity step");
  const Discretisation d(s, mesh);
  return Residual(d, volume)(x);
}
}  // namespace

ParameterDerivative residual_parameter_derivative(const Scene& scene, const DrumMesh& mesh, double volume,
                                                  const Eigen::VectorXd& x, const std::string& key,
                                                  double relative_step) {
  const KeyInfo* ki = find_key(key);
  if (!ki) throw_input_error(scene.source_file, 0, key, "not a scene key (" + key_hint(key) + ")");
  if (ki->type != KeyType::kFloat || !ki->f)
    throw_input_error(scene.source_file, 0, key, "a sensitivity needs a float key, this one is " +
                                                     std::string(ki->type_name()));
  ParameterDerivative out;
  out.key = key;
  if (key == "drum.diameter_m" || key == "numerics.cell_size_m" || key == "drum.fill_fraction") {
    // F is differenced on a fixed grid with a fixed solids volume: a key that changes the grid
    // or the volume has a derivative this route does not see.
    out.status = "changes the grid or the solids volume";
    return out;
  }
  Scene copy = scene;
  out.value = *ki->f(copy) / ki->to_si;
  const double width = std::isfinite(ki->hi - ki->lo) ? ki->hi - ki->lo : 1.0;
  const double h = relative_step * std::max(std::abs(out.value), 1e-3 * width);
  out.step = h;
  const double p = out.value;
  // Inside the range with the open ends excluded (a step onto an open end is not allowed).
  auto allowed = [&](double v) { return ki->in_range(v); };
  if (allowed(p - h) && allowed(p + h)) {
    out.dF_dp = (residual_at(scene, mesh, volume, x, key, p + h) - residual_at(scene, mesh, volume, x, key, p - h)) /
                (2 * h);
  } else {
    // Second-order one-sided: (-3 F0 + 4 F1 - F2) / (2 h) toward the inside of the range.
    out.one_sided = true;
    const double sgn = allowed(p + 2 * h) ? 1.0 : -1.0;
    const Eigen::VectorXd F0 = Residual(Discretisation(scene, mesh), volume)(x);
    out.dF_dp = sgn * (-3.0 * F0 + 4.0 * residual_at(scene, mesh, volume, x, key, p + sgn * h) -
                       residual_at(scene, mesh, volume, x, key, p + 2 * sgn * h)) /
                (2 * h);
  }
  if (out.dF_dp.cwiseAbs().maxCoeff() == 0.0) out.status = "not in F";
  return out;
}

Eigen::VectorXd jacobian_times(const Residual& residual, const Eigen::VectorXd& x, const Eigen::VectorXd& v) {
  const double vmax = v.cwiseQuotient(residual.unknown_scale()).lpNorm<Eigen::Infinity>();
  if (!(vmax > 0)) return Eigen::VectorXd::Zero(x.size());
  const double h = 1e-4 / vmax;
  return (residual(x + h * v) - residual(x - h * v)) / (2 * h);
}

bool SteadyLinearisation::reuse(const Residual& residual, const Eigen::VectorXd& x, JacobianCache& cache) {
  if (!cache.holds_steady_factorisation() || cache.jacobian_state().size() != x.size()) return false;
  cache_ = &cache;
  residual_ = &residual;
  x_ = x;
  return true;
}

bool SteadyLinearisation::factorise(const Residual& residual, const Eigen::VectorXd& x) {
  cache_ = nullptr;
  double t0 = now_s();
  ColouredJacobian jac(residual);
  J_ = jac.evaluate(x);  // steady: row 0 is the volume row
  jacobian_s += now_s() - t0;
  t0 = now_s();
  const bool ok = lu_.factorize(J_);
  factorisation_s += now_s() - t0;
  if (!ok) reason = "the steady Jacobian is singular at the state";
  return ok;
}

Eigen::MatrixXd SteadyLinearisation::forward(const Eigen::MatrixXd& dF_dp) {
  const double t0 = now_s();
  Eigen::MatrixXd S(dF_dp.rows(), dF_dp.cols());
  if (cache_) {
    // Iterative refinement on the exact J(x) products with the LU of J(x_J) as the solver.
    const Eigen::VectorXd rs = residual_->row_scale();
    refinements = 0;
    for (Eigen::Index j = 0; j < dF_dp.cols(); ++j) {
      const Eigen::VectorXd b = -dF_dp.col(j);
      const double bnorm = b.cwiseQuotient(rs).lpNorm<Eigen::Infinity>();
      Eigen::VectorXd s = cache_->solve(b);
      ++solves;
      bool done = bnorm == 0.0;
      for (int it = 0; s.size() == b.size() && !done && it < max_refinements; ++it) {
        const Eigen::VectorXd r = b - jacobian_times(*residual_, x_, s);
        if (r.cwiseQuotient(rs).lpNorm<Eigen::Infinity>() <= refine_tol * bnorm) {
          done = true;
          break;
        }
        const Eigen::VectorXd ds = cache_->solve(r);
        ++solves;
        ++refinements;
        if (ds.size() != b.size()) break;
        s += ds;
      }
      if (s.size() != b.size() || !done) {
        reason = "the refinement on the reused Jacobian did not converge within " + std::to_string(max_refinements) +
                 " iterations";
        solve_s += now_s() - t0;
        return {};
      }
      S.col(j) = s;
    }
    solve_s += now_s() - t0;
    return S;
  }
  for (Eigen::Index j = 0; j < dF_dp.cols(); ++j) {
    const Eigen::VectorXd col = lu_.solve(-dF_dp.col(j));
    ++solves;
    if (col.size() != dF_dp.rows()) {
      reason = "a forward-sensitivity solve failed";
      return {};
    }
    S.col(j) = col;
  }
  solve_s += now_s() - t0;
  return S;
}

Eigen::MatrixXd SteadyLinearisation::adjoint(const Eigen::MatrixXd& dg_dx, const Eigen::MatrixXd& dF_dp) {
  const double t0 = now_s();
  Eigen::MatrixXd G(dg_dx.cols(), dF_dp.cols());
  for (Eigen::Index k = 0; k < dg_dx.cols(); ++k) {
    const Eigen::VectorXd lambda = lu_.solve_transposed(dg_dx.col(k));
    ++solves;
    if (lambda.size() != dg_dx.rows()) {
      reason = "an adjoint solve failed";
      return {};
    }
    G.row(k) = -(lambda.transpose() * dF_dp);
  }
  solve_s += now_s() - t0;
  return G;
}

}  // namespace drumcal::coupled
