#include "coupled/residual.hpp"

#include <algorithm>
#include <cmath>

#include "closures/ktgf.hpp"
#include "coupled/regularisation.hpp"

namespace drumcal::coupled {

namespace {
Eigen::Vector2d velocity(const Eigen::VectorXd& x, int c) { return {x[kVars * c + 1], x[kVars * c + 2]}; }

/// Solids stress of Eq. (7) times alpha_s, from a velocity gradient G (G(i, j) = du_i/dx_j):
/// alpha mu (G + G^T) + alpha (lambda - 2/3 mu) tr(G) I, with am = alpha mu, al = alpha lambda.
Eigen::Matrix2d solids_stress(const Eigen::Matrix2d& G, double am, double al) {
  return am * (G + G.transpose()) + (al - 2.0 / 3.0 * am) * G.trace() * Eigen::Matrix2d::Identity();
}
}  // namespace

double solids_volume(const DrumMesh& mesh, const Eigen::VectorXd& x) {
  double v = 0;
  for (int c = 0; c < mesh.num_cells(); ++c) v += x[kVars * c] * mesh.area(c);
  return v;
}

std::vector<CellClosures> Residual::closures(const Eigen::VectorXd& x) const {
  const Scene& s = d_.scene();
  const auto& particles = s.particles;
  const auto& reg = s.numerics.regularisation;
  const double rho = particles.density_kgm3, dp = particles.diameter_m, e = particles.restitution, amax = particles.alpha_max;
  const int n = d_.num_cells();
  std::vector<CellClosures> out(n);
  for (int c = 0; c < n; ++c) {
    CellClosures& k = out[c];
    const double a = smooth_alpha_floor(x[kVars * c], reg.coupled_alpha_floor_width);
    const Eigen::Vector2d uc = velocity(x, c);
    for (const LsqTerm& t : d_.lsq(c)) {
      k.grad_u += (velocity(x, t.cell) - uc) * t.weight.transpose();
    }
    const ktgf::ValueSlope g0 = ktgf::g0_ogawa_regularised(a, amax, reg.g0_alpha_ratio);
    k.g0 = g0.value;
    const double dxx = k.grad_u(0, 0), dyy = k.grad_u(1, 1), dxy = 0.5 * (k.grad_u(0, 1) + k.grad_u(1, 0));
    const double trD = dxx + dyy, DD = dxx * dxx + dyy * dyy + 2 * dxy * dxy;
    // Algebraic Theta (the scene's form and regularisations, as the segregated step composes
    // them, without its under-relaxation): no gas phase in this residual, so K_sg = 0.
    // Floor and cap are smooth (coupled_cap_width; sharp at 0, as the segregated step).
    const double th_eq =
        a > reg.theta_dilute_alpha
            ? ktgf::theta_dilute_cutoff(a, reg.theta_dilute_alpha, reg.theta_dilute_blend,
                                        smooth_floor(ktgf::theta_algebraic(a, rho, dp, e, k.g0, 0.0, DD, trD),
                                                     reg.theta_min_m2s2, reg.coupled_cap_width),
                                        reg.theta_min_m2s2)
            : reg.theta_min_m2s2;
    k.theta = smooth_cap(th_eq, reg.theta_max_m2s2, reg.coupled_cap_width);
    const ktgf::ValueSlope pl =
        ktgf::plastic_pressure(a, reg.plastic_pressure_pa, reg.plastic_onset, amax, reg.plastic_exponent);
    k.p_kin = ktgf::solids_pressure(a, rho, e, k.g0, k.theta) + pl.value;
    const double c_kin = ktgf::dsolids_pressure_dalpha(a, rho, e, k.g0, g0.slope, k.theta) + pl.slope;
    const FrictionalStress fr = d_.friction().evaluate({a, k.p_kin, i2d_planar(dxx, dyy, dxy)});
    k.p_fr = fr.p_fr;
    k.p_s = k.p_kin + fr.p_fr;
    k.c_s = c_kin + fr.dp_fr_dalpha;
    k.mu = ktgf::mu_s_collisional(a, rho, dp, e, k.g0, k.theta) + ktgf::mu_s_kinetic(a, rho, dp, e, k.g0, k.theta) +
           fr.mu_fr;
    k.lambda = ktgf::lambda_s(a, rho, dp, e, k.g0, k.theta);
  }
  // Second pass: the least-squares gradient of p_s and the momentum diagonal estimate of the
  // momentum-interpolation flux (residual.cpp, interior faces).
  const DrumMesh& m = d_.mesh();
  for (int c = 0; c < n; ++c)
    for (const LsqTerm& t : d_.lsq(c)) out[c].grad_p += (out[t.cell].p_s - out[c].p_s) * t.weight;
  for (const Face& fc : m.faces()) {
    const int P = fc.owner, N = fc.neighbour;
    const double aP = smooth_alpha_floor(x[kVars * P], reg.coupled_alpha_floor_width);
    if (N < 0) {
      out[P].a_diag += aP * out[P].mu * fc.length / fc.dist;
      continue;
    }
    const double aN = smooth_alpha_floor(x[kVars * N], reg.coupled_alpha_floor_width);
    const double am = fc.weight * aP * out[P].mu + (1 - fc.weight) * aN * out[N].mu;
    out[P].a_diag += am * fc.length / fc.dist;
    out[N].a_diag += am * fc.length / fc.dist;
  }
  for (int c = 0; c < n; ++c) {
    const double a = smooth_alpha_floor(x[kVars * c], reg.coupled_alpha_floor_width);
    const double wt = dilute_weight(a, reg.coupled_dilute_alpha, reg.coupled_dilute_width);
    out[c].a_diag += (1 - wt) * dilute_relaxation_coefficient(rho, amax, kGravity, m.area(c), d_.velocity_scale());
  }
  return out;
}

void Residual::add_wall_forces(const Eigen::VectorXd& x, const std::vector<CellClosures>& k, Eigen::VectorXd& F) const {
  const DrumMesh& m = d_.mesh();
  const Scene& s = d_.scene();
  const auto& reg = s.numerics.regularisation;
  auto alpha = [&](int c) { return smooth_alpha_floor(x[kVars * c], reg.coupled_alpha_floor_width); };
  // Wall faces: no mass flux; the wall's normal reaction (p_s and the normal viscous stress) and
  // its tangential traction (no-slip: the viscous stress to the wall velocity; Johnson-Jackson:
  // Eq. 26 at the slip extrapolated to the face with the cell's gradient).
  for (int fi : m.wall_faces()) {
    const Face& fc = m.face(fi);
    const int P = fc.owner;
    const double L = fc.length, aP = alpha(P);
    const Eigen::Vector2d nrm = fc.normal, t(-nrm.y(), nrm.x());
    const Eigen::Vector2d uP = velocity(x, P), uw = d_.wall_velocity(fc.centre);
    const Eigen::Vector2d r = fc.centre - m.centroid(P);
    Eigen::Vector2d force = -k[P].p_s * L * nrm;
    // Share of the scene's wall in the face force (DiscretisationOptions::wall_homotopy); the
    // rest is the no-slip wall's.
    const double hom = d_.wall_kind() == WallKind::NoSlip ? 0.0 : d_.options().wall_homotopy;
    if (hom < 1.0) {
      Eigen::Matrix2d G = k[P].grad_u;
      G += ((uw - uP) / fc.dist - G * nrm) * nrm.transpose();
      force += (1.0 - hom) * (solids_stress(G, aP * k[P].mu, aP * k[P].lambda) * nrm * L);
    }
    if (hom > 0.0) {
      const Eigen::Matrix2d tau = solids_stress(k[P].grad_u, aP * k[P].mu, aP * k[P].lambda);
      Eigen::Vector2d wall_force = nrm.dot(tau * nrm) * L * nrm;
      if (d_.wall_kind() == WallKind::JohnsonJackson) {
        // numerics.wall_slip_extrapolation: the slip at the face (cell value + gradient . r) or at the cell centre
        const Eigen::Vector2d u_wall_side = s.numerics.wall_slip_extrapolation ? Eigen::Vector2d(uP + k[P].grad_u * r) : uP;
        const double slip = (u_wall_side - uw).dot(t);
        const double n_f = d_.wall_normal_stress() == WallNormalStress::FrictionalPressure ? k[P].p_fr : k[P].p_kin;
        const WallResponse wr = d_.wall().evaluate({aP, k[P].g0, k[P].theta, slip, n_f});
        wall_force += wr.tau * L * t;
      }
      force += hom * wall_force;
    }
    F[kVars * P + 1] += force.x();
    F[kVars * P + 2] += force.y();
  }
}

void Residual::evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& F, const BackwardEulerTerms* be) const {
  const DrumMesh& m = d_.mesh();
  const Scene& s = d_.scene();
  const double rho = s.particles.density_kgm3;
  const bool inertia = d_.options().inertia;
  const int n = m.num_cells();
  F.setZero(kVars * n);
  const std::vector<CellClosures> k = closures(x);
  const auto& reg = s.numerics.regularisation;
  // alpha_+ (smooth floor) weighs the closures, gravity and inertia; the continuity flux carries x.
  auto alpha = [&](int c) { return smooth_alpha_floor(x[kVars * c], reg.coupled_alpha_floor_width); };
  auto add_force = [&](int c, const Eigen::Vector2d& f) {
    F[kVars * c + 1] += f.x();
    F[kVars * c + 2] += f.y();
  };

  // Interior faces, owner P -> neighbour N.
  for (const Face& fc : m.faces()) {
    if (fc.neighbour < 0) continue;
    const int P = fc.owner, N = fc.neighbour;
    const double w = fc.weight, L = fc.length, dist = fc.dist;
    const Eigen::Vector2d nrm = fc.normal, ev = (m.centroid(N) - m.centroid(P)) / dist;
    const double aP = alpha(P), aN = alpha(N);
    const Eigen::Vector2d uP = velocity(x, P), uN = velocity(x, N);
    // Face velocity gradient: interpolated least-squares gradients with the compact two-point
    // difference along the centroid line (exact for a linear field).
    Eigen::Matrix2d G = w * k[P].grad_u + (1 - w) * k[N].grad_u;
    G += ((uN - uP) / dist - G * ev) * ev.transpose();
    const double am = w * aP * k[P].mu + (1 - w) * aN * k[N].mu;
    const double al = w * aP * k[P].lambda + (1 - w) * aN * k[N].lambda;
    const Eigen::Vector2d traction = solids_stress(G, am, al) * nrm * L;
    const double p_f = w * k[P].p_s + (1 - w) * k[N].p_s;
    // Solids volume flux alpha_f u_f.n L: u_f linear, alpha_f smoothly upwinded on u_f.n
    // (regularisation.hpp), from the unfloored unknowns.
    const Eigen::Vector2d u_f = w * uP + (1 - w) * uN;
    const double U_n = u_f.dot(nrm);
    const double a_f = smooth_upwind_alpha(x[kVars * P], x[kVars * N], w, smooth_upwind_sign(U_n, reg.coupled_upwind_width_ms));
    double Q = a_f * U_n * L;
    if (reg.coupled_rhie_chow > 0) {
      // Momentum interpolation of the solids-pressure part of the face velocity: the compact
      // difference of p_s against the interpolated cell gradients, D_f = A / a_P interpolated.
      // It vanishes for p_s linear in x (a uniform bed at rest under gravity, uniform p_s).
      const double D_f = w * m.area(P) / k[P].a_diag + (1 - w) * m.area(N) / k[N].a_diag;
      const double dp = (k[N].p_s - k[P].p_s) / dist - (w * k[P].grad_p + (1 - w) * k[N].grad_p).dot(ev);
      Q -= reg.coupled_rhie_chow * a_f * D_f * dp * L;
    }
    F[kVars * P] -= Q;
    F[kVars * N] += Q;
    Eigen::Vector2d force = traction - p_f * L * nrm;
    if (inertia) force -= rho * Q * u_f;
    add_force(P, force);
    add_force(N, -force);
  }

  add_wall_forces(x, k, F);

  // Cells: gravity, the Brinkman sink, backward-Euler accumulation.
  const Eigen::Vector2d g = d_.options().gravity;
  for (int c = 0; c < n; ++c) {
    const double A = m.area(c), a = alpha(c);
    const Eigen::Vector2d u = velocity(x, c);
    add_force(c, rho * a * A * g - d_.sink(c) * A * u);
    if (be) {
      const double a_old = smooth_alpha_floor(be->x_old[kVars * c], reg.coupled_alpha_floor_width);
      F[kVars * c] -= (x[kVars * c] - be->x_old[kVars * c]) * A / be->dt;
      if (inertia) add_force(c, -rho * A / be->dt * (a * u - a_old * velocity(be->x_old, c)));
    }
  }

  // Dilute cells: momentum rows w (balance) + (1 - w) S (u_target - u), u_target the mean of the
  // face neighbours' velocities (the wall's on a wall face) plus the settling velocity.
  std::vector<Eigen::Vector2d> sum_u(n, Eigen::Vector2d::Zero());
  std::vector<int> count(n, 0);
  for (const Face& fc : m.faces()) {
    if (fc.neighbour < 0) {
      sum_u[fc.owner] += d_.wall_velocity(fc.centre);
      ++count[fc.owner];
      continue;
    }
    sum_u[fc.owner] += velocity(x, fc.neighbour);
    sum_u[fc.neighbour] += velocity(x, fc.owner);
    ++count[fc.owner];
    ++count[fc.neighbour];
  }
  const double g_norm = g.norm();
  const Eigen::Vector2d settling =
      g_norm > 0 ? Eigen::Vector2d(reg.coupled_settling_ms * g / g_norm) : Eigen::Vector2d::Zero();
  const double amax = s.particles.alpha_max;
  for (int c = 0; c < n; ++c) {
    const double wt = dilute_weight(alpha(c), reg.coupled_dilute_alpha, reg.coupled_dilute_width);
    if (wt == 1.0) continue;
    const double S = dilute_relaxation_coefficient(rho, amax, kGravity, m.area(c), d_.velocity_scale());
    const Eigen::Vector2d target = sum_u[c] / count[c] + settling;
    const Eigen::Vector2d cond = S * (target - velocity(x, c));
    F[kVars * c + 1] = wt * F[kVars * c + 1] + (1 - wt) * cond.x();
    F[kVars * c + 2] = wt * F[kVars * c + 2] + (1 - wt) * cond.y();
  }
  if (!be) F[0] = solids_volume(m, x) - volume_;
}

Eigen::SparseMatrix<double> Residual::accumulation_jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& x_old,
                                                           const Eigen::SparseMatrix<double>& pattern) const {
  const DrumMesh& m = d_.mesh();
  const Scene& s = d_.scene();
  const auto& reg = s.numerics.regularisation;
  const double rho = s.particles.density_kgm3;
  Eigen::SparseMatrix<double> G = pattern;
  G.coeffs().setZero();
  for (int c = 0; c < m.num_cells(); ++c) {
    const double A = m.area(c);
    const int i = kVars * c;
    G.coeffRef(i, i) = -A;
    if (!d_.options().inertia) continue;
    const double a = smooth_alpha_floor(x[i], reg.coupled_alpha_floor_width);
    const double da = smooth_alpha_floor_slope(x[i], reg.coupled_alpha_floor_width);
    const double a_old = smooth_alpha_floor(x_old[i], reg.coupled_alpha_floor_width);
    const double w = dilute_weight(a, reg.coupled_dilute_alpha, reg.coupled_dilute_width);
    const double dw = w == 1.0 ? 0.0 : dilute_weight_slope(a, reg.coupled_dilute_alpha, reg.coupled_dilute_width);
    for (int k = 1; k <= 2; ++k) {
      const double mom = a * x[i + k] - a_old * x_old[i + k];
      G.coeffRef(i + k, i + k) = -w * rho * A * a;
      G.coeffRef(i + k, i) = -rho * A * (dw * da * mom + w * da * x[i + k]);
    }
  }
  return G;
}

void Residual::set_volume_row(Eigen::SparseMatrix<double>& J) const {
  const DrumMesh& m = d_.mesh();
  for (int j = 0; j < J.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(J, j); it; ++it)
      if (it.row() == 0) it.valueRef() = j % kVars == 0 ? m.area(j / kVars) : 0.0;
}

Eigen::VectorXd Residual::row_scale(const BackwardEulerTerms* be) const {
  const DrumMesh& m = d_.mesh();
  const auto& P = d_.scene().particles;
  Eigen::VectorXd s(kVars * m.num_cells());
  for (int c = 0; c < m.num_cells(); ++c) {
    const double A = m.area(c);
    s[kVars * c] = P.alpha_max * d_.velocity_scale() * std::sqrt(A);
    s[kVars * c + 1] = s[kVars * c + 2] = P.density_kgm3 * P.alpha_max * kGravity * A;
  }
  if (!be) s[0] = P.alpha_max * m.total_area();
  return s;
}

Eigen::VectorXd Residual::unknown_scale() const {
  Eigen::VectorXd s(kVars * d_.num_cells());
  for (int c = 0; c < d_.num_cells(); ++c) {
    s[kVars * c] = d_.scene().particles.alpha_max;
    s[kVars * c + 1] = s[kVars * c + 2] = d_.velocity_scale();
  }
  return s;
}

}  // namespace drumcal::coupled
