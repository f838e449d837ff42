#include "coupled/newton.hpp"

#include <chrono>
#include <cmath>
#include <optional>

#include <Eigen/SparseLU>


namespace drumcal::coupled {

namespace {
double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
/// Whether a solve was easy enough to lengthen the next step: at most easy_iterations linear
/// solves, or at most twice that on at most one fresh Jacobian (modified Newton converges
/// linearly, so it takes more solves for the same difficulty).
bool easy_solve(const NewtonReport& n, int easy_iterations) {
  return n.iterations <= easy_iterations || (n.jacobian_evaluations <= 1 && n.iterations <= 2 * easy_iterations);
}
}  // namespace

NewtonReport newton_solve(const Residual& R, Eigen::VectorXd& x, const NewtonOptions& opt, const BackwardEulerTerms* be,
                          JacobianCache* cache_in) {
  NewtonReport rep;
  JacobianCache local;
  JacobianCache& cache = cache_in ? *cache_in : local;
  const Discretisation& d = R.discretisation();
  const Eigen::VectorXd rs = R.row_scale(be);
  auto norm = [&](const Eigen::VectorXd& F) { return F.cwiseQuotient(rs).lpNorm<Eigen::Infinity>(); };
  auto worst_row = [&](const Eigen::VectorXd& F) {
    Eigen::Index i = 0;
    F.cwiseQuotient(rs).cwiseAbs().maxCoeff(&i);
    return static_cast<int>(i);
  };
  Eigen::VectorXd V = Eigen::VectorXd::Zero(x.size());  // pseudo-time accumulation weights
  for (int c = 0; c < d.num_cells(); ++c) {
    const double A = d.mesh().area(c);
    V[kVars * c] = A;
    V[kVars * c + 1] = V[kVars * c + 2] = d.scene().particles.density_kgm3 * d.scene().particles.alpha_max * A;
  }
  if (R.is_volume_row(0, be)) V[0] = 0.0;
  std::optional<ColouredJacobian> jac;  // built at the first fresh Jacobian of this solve
  const int max_age = std::max(1, opt.jacobian_max_age);
  // This solve's matrix from the cached Jacobian (its x_J, this solve's dt and x_old, or the
  // steady volume row); false when the cache cannot serve this kind of solve.
  auto assemble_from_cache = [&]() -> bool {
    if (!cache.valid_ || cache.rest_.rows() != x.size() || (be && cache.rest_is_steady_)) return false;
    cache.matrix_ = cache.rest_;
    if (be) cache.matrix_.coeffs() += R.accumulation_jacobian(cache.x_J_, be->x_old, cache.rest_).coeffs() / be->dt;
    else if (!cache.rest_is_steady_) R.set_volume_row(cache.matrix_);
    return true;
  };
  Eigen::VectorXd F = R(x, be), F_new, x_new;
  double r = norm(F), dtau = opt.ptc_dtau0;
  bool factorised = false;   // cache.lu_ holds this solve's unshifted matrix
  bool force_fresh = false;  // the last step on a reused Jacobian was poor
  rep.residual_history.push_back(r);
  rep.worst_row_history.push_back(worst_row(F));
  for (int it = 0; it < opt.max_iterations; ++it) {
    if (!std::isfinite(r)) {
      rep.reason = "the residual is not finite";
      break;
    }
    if (r <= opt.tol) {
      rep.converged = true;
      break;
    }
    double t0 = now_s();
    const bool continuation = opt.pseudo_transient && dtau < opt.ptc_dtau_max;
    bool fresh = continuation || force_fresh || !cache.valid_ || cache.age_ >= max_age;
    bool need_factor = false;
    if (!fresh && !factorised) {
      if (assemble_from_cache()) need_factor = true;
      else fresh = true;
    }
    if (fresh) {
      if (!jac) {
        jac.emplace(R);
        rep.colours = jac->colours();
      }
      cache.matrix_ = jac->evaluate(x, be);
      ++rep.jacobian_evaluations;
      cache.rest_ = cache.matrix_;
      if (be) cache.rest_.coeffs() -= R.accumulation_jacobian(x, be->x_old, cache.matrix_).coeffs() / be->dt;
      cache.rest_is_steady_ = be == nullptr;
      cache.x_J_ = x;
      cache.valid_ = true;
      cache.age_ = 0;
      force_fresh = false;
      if (continuation)
        for (int i = 0; i < x.size(); ++i) cache.matrix_.coeffRef(i, i) -= V[i] / dtau;  // F is the net force: V dx/dtau = F(x + dx)
      need_factor = true;
    }
    rep.jacobian_s += now_s() - t0;
    t0 = now_s();
    bool ok = true;
    if (need_factor) {
      ok = cache.lu_.factorize(cache.matrix_);
      ++rep.factorisations;
      factorised = ok && !continuation;
      cache.steady_factorised_ = ok && !continuation && be == nullptr;
    }
    const Eigen::VectorXd dx = ok ? cache.lu_.solve(-F) : Eigen::VectorXd();
    rep.factorisation_s += now_s() - t0;
    ++rep.iterations;
    ++cache.age_;
    if (dx.size() == 0) {
      if (!fresh) {  // a stale Jacobian may be singular where a fresh one is not
        force_fresh = true;
        factorised = false;
        --it;
        continue;
      }
      rep.reason = "singular Jacobian at iteration " + std::to_string(it);
      break;
    }
    if (continuation) {
      ++rep.continuation_steps;
      x_new = x + dx;
      R.evaluate(x_new, F_new, be);
      const double r_new = norm(F_new);
      if (!std::isfinite(r_new) || r_new > 10 * r) {  // the step left the basin: shorter pseudo-time step
        dtau *= 0.25;
        continue;
      }
      rep.dtau_history.push_back(dtau);
      dtau = std::min(opt.ptc_dtau_max, dtau * r / r_new);
      x = x_new;
      F = F_new;
      r = r_new;
    } else {
      double lambda = 1.0, r_new = 0.0;
      for (;;) {
        x_new = x + lambda * dx;
        R.evaluate(x_new, F_new, be);
        r_new = norm(F_new);
        // Sufficient decrease of the scaled max norm (Armijo with c = 1e-4).
        if (std::isfinite(r_new) && r_new <= (1 - 1e-4 * lambda) * r) break;
        lambda *= 0.5;
        if (lambda < opt.min_step) break;
      }
      if (lambda < opt.min_step) {
        if (!fresh) {  // the reused Jacobian's direction failed: retry this iterate with a fresh one
          force_fresh = true;
          factorised = false;
          --it;
          continue;
        }
        rep.reason = "line search failed at iteration " + std::to_string(it) + " (residual " + std::to_string(r) + ")";
        break;
      }
      if (!fresh && r_new > opt.jacobian_refresh_ratio * r) {
        force_fresh = true;
        factorised = false;
      }
      x = x_new;
      F = F_new;
      r = r_new;
      rep.step_history.push_back(lambda);
    }
    rep.residual_history.push_back(r);
    rep.worst_row_history.push_back(worst_row(F));
  }
  if (!rep.converged && rep.reason.empty()) {
    if (r <= opt.tol) rep.converged = true;
    else rep.reason = "no convergence in " + std::to_string(opt.max_iterations) + " iterations (residual " + std::to_string(r) + ")";
  }
  rep.residual_evaluations = jac ? jac->residual_evaluations() : 0;
  return rep;
}

MarchReport march_to_steady(const Residual& R, Eigen::VectorXd& x, const MarchOptions& opt) {
  MarchReport rep;
  const Eigen::VectorXd rs = R.row_scale();
  NewtonOptions step;
  step.tol = opt.step_tol;
  // Modified Newton's linear convergence takes more solves per step than Newton's.
  step.max_iterations = opt.jacobian_max_age > 1 ? 2 * opt.step_max_iterations : opt.step_max_iterations;
  step.jacobian_max_age = opt.jacobian_max_age;
  JacobianCache cache;
  auto account = [&](const NewtonReport& n) {
    rep.jacobian_s += n.jacobian_s;
    rep.factorisation_s += n.factorisation_s;
    rep.jacobian_evaluations += n.jacobian_evaluations;
    rep.factorisations += n.factorisations;
  };
  double dt = opt.dt0;
  double r = R(x).cwiseQuotient(rs).lpNorm<Eigen::Infinity>();
  const double r0 = r;
  while (r > opt.handover_residual) {
    if (rep.steps >= opt.max_steps) {
      rep.reason = "no handover in " + std::to_string(opt.max_steps) + " steps (steady residual " + std::to_string(r) + ")";
      return rep;
    }
    if (!std::isfinite(r)) {
      rep.reason = "the steady residual is not finite at t = " + std::to_string(rep.time_s) + " s";
      return rep;
    }
    Eigen::VectorXd xs = x;
    const BackwardEulerTerms be{x, dt};
    const NewtonReport n = newton_solve(R, xs, step, &be, &cache);
    rep.step_newton_iterations += n.iterations;
    account(n);
    if (!n.converged) {
      cache.clear();
      ++rep.rejected_steps;
      dt *= 0.5;
      if (dt < opt.dt_min) {
        rep.reason = "step below dt_min at t = " + std::to_string(rep.time_s) + " s (" + n.reason + ")";
        return rep;
      }
      continue;
    }
    x = xs;
    rep.time_s += dt;
    ++rep.steps;
    rep.dt.push_back(dt);
    r = R(x).cwiseQuotient(rs).lpNorm<Eigen::Infinity>();
    rep.steady_residual.push_back(r);
    if (opt.on_step) opt.on_step(rep, r0);
    if (easy_solve(n, opt.easy_iterations)) dt = std::min(opt.dt_max, dt * opt.grow);
  }
  NewtonOptions steady;
  steady.tol = opt.tol;
  steady.max_iterations = opt.steady_max_iterations;
  steady.jacobian_max_age = opt.jacobian_max_age;
  rep.steady = newton_solve(R, x, steady, nullptr, &cache);
  account(rep.steady);
  rep.converged = rep.steady.converged;
  if (!rep.converged) rep.reason = "steady Newton after the march: " + rep.steady.reason;
  return rep;
}

ContinuationReport continue_in_parameter(const std::function<NewtonReport(double, Eigen::VectorXd&)>& solve,
                                         Eigen::VectorXd& x, const ContinuationOptions& opt) {
  ContinuationReport rep;
  auto account = [&](const NewtonReport& n) {
    rep.newton_iterations += n.iterations;
    rep.jacobian_s += n.jacobian_s;
    rep.factorisation_s += n.factorisation_s;
  };
  double s = opt.s0;
  {
    const NewtonReport n = solve(s, x);
    account(n);
    if (!n.converged) {
      rep.reason = "no steady state at the start s = " + std::to_string(s) + " (" + n.reason + ")";
      return rep;
    }
    rep.s.push_back(s);
    rep.iterations.push_back(n.iterations);
  }
  const double dir = opt.s1 >= opt.s0 ? 1.0 : -1.0;
  double ds = opt.ds0, ds_prev = 0.0;
  Eigen::VectorXd x_prev = x;
  while (dir * (opt.s1 - s) > 0.0) {
    if (static_cast<int>(rep.s.size()) > opt.max_steps) {
      rep.reason = "s1 not reached in " + std::to_string(opt.max_steps) + " steps (s = " + std::to_string(s) + ")";
      return rep;
    }
    const double step = std::min(ds, dir * (opt.s1 - s));
    Eigen::VectorXd xs = x;
    if (ds_prev > 0.0) xs += (x - x_prev) * (step / ds_prev);
    const NewtonReport n = solve(s + dir * step, xs);
    account(n);
    if (!n.converged) {
      ++rep.failed_steps;
      ds = 0.5 * step;
      if (ds < opt.ds_min) {
        rep.reason = "step below ds_min after s = " + std::to_string(s) + " (" + n.reason + ")";
        return rep;
      }
      continue;
    }
    x_prev = x;
    x = xs;
    s += dir * step;
    ds_prev = step;
    rep.s.push_back(s);
    rep.iterations.push_back(n.iterations);
    if (opt.on_step) opt.on_step(s, static_cast<int>(rep.s.size()) - 1);
    if (easy_solve(n, opt.easy_iterations)) ds = std::min(opt.ds_max, step * opt.grow);
  }
  rep.converged = true;
  return rep;
}

ArclengthReport continue_affine_homotopy(const Residual& F0, const Residual& F1, Eigen::VectorXd& x, double s,
                                         const Eigen::VectorXd& x_prev, double s_prev, double s_end,
                                         const ArclengthOptions& opt) {
  ArclengthReport rep;
  const Eigen::VectorXd rs = F0.row_scale(), us = F0.unknown_scale();
  const Eigen::Index n = x.size();
  auto F = [&](const Eigen::VectorXd& xv, double sv) -> Eigen::VectorXd { return (1 - sv) * F0(xv) + sv * F1(xv); };
  auto norm = [&](const Eigen::VectorXd& Fv) { return Fv.cwiseQuotient(rs).lpNorm<Eigen::Infinity>(); };
  ColouredJacobian J0(F0), J1(F1);
  // Scaled tangent (dx / us, ds), unit length, from the secant of the last two points.
  auto secant = [&](const Eigen::VectorXd& xa, double sa, const Eigen::VectorXd& xb, double sb) {
    Eigen::VectorXd t(n + 1);
    t.head(n) = (xb - xa).cwiseQuotient(us);
    t[n] = sb - sa;
    return Eigen::VectorXd(t / t.norm());
  };
  Eigen::VectorXd t = secant(x_prev, s_prev, x, s);
  const double dir_end = s_end >= s ? 1.0 : -1.0;
  double ds = opt.ds0;
  rep.s.push_back(s);
  double last_sign = t[n] >= 0 ? 1.0 : -1.0;
  // Corrector from the predicted point (xp, sp); on success xc, sc hold the point on the branch.
  auto correct = [&](Eigen::VectorXd& xc, double& sc, const Eigen::VectorXd& xp, double sp, int& iters,
                     bool pin_s) -> bool {
    for (iters = 0; iters < opt.max_corrector_iterations; ++iters) {
      const Eigen::VectorXd F0v = F0(xc), F1v = F1(xc);
      const Eigen::VectorXd Fv = (1 - sc) * F0v + sc * F1v;
      const double r = norm(Fv);
      if (!std::isfinite(r)) return false;
      const double g = pin_s ? 0.0 : t.head(n).dot((xc - xp).cwiseQuotient(us)) + t[n] * (sc - sp);
      if (r <= opt.tol && std::abs(g) <= 1e-10) return true;
      double t0 = now_s();
      const Eigen::SparseMatrix<double> Ja = J0.evaluate(xc), Jb = J1.evaluate(xc);
      Eigen::SparseMatrix<double> Js = (1 - sc) * Ja + sc * Jb;
      rep.jacobian_s += now_s() - t0;
      const Eigen::VectorXd Fs = F1v - F0v;  // dF/ds of the affine homotopy
      // Bordered system in the scaled unknowns: [J diag(us), Fs; t_x^T, t_s] [dy; ds] = -[F; g]
      // (or ds = 0 when s is pinned), solved as one sparse LU. Eigen's SparseLU rather than the
      // project's KLU wrapper: the border adds a dense row and column, and the wrapper's pivot
      // reuse is tuned to J's own pattern; these solves are few (tens per fold).
      std::vector<Eigen::Triplet<double>> trip;
      trip.reserve(Js.nonZeros() + 2 * n + 1);
      for (int k = 0; k < Js.outerSize(); ++k)
        for (Eigen::SparseMatrix<double>::InnerIterator it(Js, k); it; ++it)
          trip.emplace_back(it.row(), it.col(), it.value() * us[it.col()]);
      for (Eigen::Index i = 0; i < n; ++i) {
        if (!pin_s && Fs[i] != 0.0) trip.emplace_back(i, n, Fs[i]);
        if (!pin_s) trip.emplace_back(n, i, t[i]);
      }
      trip.emplace_back(n, n, pin_s ? 1.0 : t[n]);
      Eigen::SparseMatrix<double> B(n + 1, n + 1);
      B.setFromTriplets(trip.begin(), trip.end());
      t0 = now_s();
      Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
      lu.compute(B);
      if (lu.info() != Eigen::Success) return false;
      Eigen::VectorXd rhs(n + 1);
      rhs.head(n) = -Fv;
      rhs[n] = -g;
      const Eigen::VectorXd d = lu.solve(rhs);
      rep.factorisation_s += now_s() - t0;
      ++rep.newton_iterations;
      xc += d.head(n).cwiseProduct(us);
      if (!pin_s) sc += d[n];
    }
    return norm(F(xc, sc)) <= opt.tol;
  };
  while (static_cast<int>(rep.s.size()) <= opt.max_steps) {
    const Eigen::VectorXd xp = x + ds * t.head(n).cwiseProduct(us);
    const double sp = s + ds * t[n];
    Eigen::VectorXd xc = xp;
    double sc = sp;
    int iters = 0;
    if (!correct(xc, sc, xp, sp, iters, false)) {
      ++rep.failed_steps;
      ds *= 0.5;
      if (ds < opt.ds_min) {
        rep.reason = "arclength step below ds_min at s = " + std::to_string(s);
        rep.s_out = s;
        return rep;
      }
      continue;
    }
    if (dir_end * (sc - s_end) >= 0.0) {
      // Crossed s_end: steady Newton at s_end from the state interpolated between s and sc.
      const double w = (s_end - s) / (sc - s);
      Eigen::VectorXd xe = (1 - w) * x + w * xc;
      double se = s_end;
      if (correct(xe, se, xe, se, iters, true)) {
        x = xe;
        rep.s.push_back(s_end);
        rep.s_out = s_end;
        rep.converged = true;
        return rep;
      }
      ++rep.failed_steps;
      ds *= 0.5;
      if (ds < opt.ds_min) {
        rep.reason = "no solution at s_end from the bracketing points";
        rep.s_out = s;
        return rep;
      }
      continue;
    }
    const Eigen::VectorXd t_new = secant(x, s, xc, sc);
    const double sign = t_new[n] >= 0 ? 1.0 : -1.0;
    if (sign != last_sign) ++rep.turning_points;
    last_sign = sign;
    t = t_new;
    x = xc;
    s = sc;
    rep.s.push_back(s);
    if (iters <= opt.easy_iterations) ds = std::min(opt.ds_max, ds * opt.grow);
  }
  rep.reason = "s_end not reached in " + std::to_string(opt.max_steps) + " steps (s = " + std::to_string(s) + ")";
  rep.s_out = s;
  return rep;
}

}  // namespace drumcal::coupled
