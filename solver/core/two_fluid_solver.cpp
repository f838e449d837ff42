#include "core/two_fluid_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "boundary/wall_normal_stress.hpp"
#include "closures/ktgf.hpp"

namespace drumcal {
namespace {

constexpr int kNv = 6;  // unknowns per cell in the coupled system
enum Var { kAlpha = 0, kUsx = 1, kUsy = 2, kUgx = 3, kUgy = 4, kP = 5 };
inline int idx(int c, int v) { return kNv * c + v; }

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Gauss gradient of a cell field whose face values face_value(face) gives:
/// grad q_P = (1/V_P) sum_f q_f n_f A_f (outward normals).
template <class FaceValue>
std::vector<Eigen::Vector2d> gauss_gradient(const DrumMesh& mesh, FaceValue&& face_value) {
  std::vector<Eigen::Vector2d> out(mesh.num_cells(), Eigen::Vector2d::Zero());
  for (const Face& fc : mesh.faces()) {
    const double qf = face_value(fc);
    out[fc.owner] += qf * fc.length * fc.normal;
    if (fc.neighbour >= 0) out[fc.neighbour] -= qf * fc.length * fc.normal;
  }
  for (int c = 0; c < mesh.num_cells(); ++c) out[c] /= mesh.area(c);
  return out;
}

double harmonic(double a, double b) { return (a > 0 && b > 0) ? 2.0 * a * b / (a + b) : 0.0; }

/// Fraction of a convex polygon's area below the line y = h (Sutherland-Hodgman clip).
double area_below(const std::vector<Eigen::Vector2d>& poly, double h) {
  std::vector<Eigen::Vector2d> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const auto& p = poly[i];
    const auto& q = poly[(i + 1) % poly.size()];
    const bool pin = p.y() <= h, qin = q.y() <= h;
    if (pin) out.push_back(p);
    if (pin != qin) {
      const double t = (h - p.y()) / (q.y() - p.y());
      out.push_back(p + t * (q - p));
    }
  }
  if (out.size() < 3) return 0.0;
  double a = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    const auto& p = out[i];
    const auto& q = out[(i + 1) % out.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

/// A face value linearised in the two cells' alpha: value = k + sP alpha_P + sN alpha_N.
struct FaceValue {
  double k, sP, sN;
};

/// Face value of the solids pressure: the harmonic mean of the two cell values (weighted).
/// At the free surface p_s drops from the bed's value to ~0 across one face; the arithmetic mean
/// would push the empty cell's (massless) solids with half the bed's pressure, the harmonic mean
/// puts the whole jump on the bed's surface cell, where the mass is. In the bed, where p_s is
/// smooth, both agree to second order. Linearised in alpha through p_s = p_s* + c (alpha - alpha*).
FaceValue solids_pressure_face(double pP, double pN, double cP, double cN, double aP, double aN,
                               double w) {
  const double den = w * pN + (1 - w) * pP;
  if (!(pP > 0) || !(pN > 0) || den <= 0) {
    // one side empty: the face carries no solids pressure
    return {0.0, 0.0, 0.0};
  }
  const double h = pP * pN / den;
  // d h / d pP = pN (den - pP (1-w)) / den^2 = pN^2 w / den^2 ; d h / d pN = pP^2 (1-w) / den^2
  const double sP = pN * pN * w / (den * den) * cP;
  const double sN = pP * pP * (1 - w) / (den * den) * cN;
  return {h - sP * aP - sN * aN, sP, sN};
}

}  // namespace

TwoFluidSolver::TwoFluidSolver(const Scene& scene)
    : TwoFluidSolver(scene, DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m)) {}

TwoFluidSolver::TwoFluidSolver(const Scene& scene, DrumMesh mesh)
    : scene_(scene), mesh_(std::move(mesh)) {
  friction_ = make_frictional_viscosity(scene_.models.friction.model,
                                        {scene_.particles.alpha_max, scene_.models.friction,
                                         scene_.numerics.regularisation});
  wall_ = make_wall_model(scene_.wall.solids, {scene_.particles.alpha_max,
                                               scene_.particles.density_kgm3, scene_.wall,
                                               scene_.numerics.regularisation});
  drag_ = make_drag_model(scene_.models.drag.model);
  const int n = mesh_.num_cells();
  f_.resize(n);
  f_.theta.setConstant(scene_.numerics.regularisation.theta_min_m2s2);
  cell_.resize(n);
  for (auto* g : {&grad_p_, &grad_ps_, &grad_usx_, &grad_usy_, &grad_ugx_, &grad_ugy_})
    g->assign(n, Eigen::Vector2d::Zero());
}

Eigen::Vector2d TwoFluidSolver::wall_velocity(const Eigen::Vector2d& x) const {
  const double w = scene_.operation.omega();
  return {-w * x.y(), w * x.x()};
}

WallResponse TwoFluidSolver::wall_response(const Face& fc, double& slip) const {
  const int P = fc.owner;
  const Cell& k = cell_[P];
  const Eigen::Vector2d uw = wall_velocity(fc.centre);
  const Eigen::Vector2d t(-fc.normal.y(), fc.normal.x());  // direction of counter-clockwise motion
  slip = Eigen::Vector2d(f_.us_x[P] - uw.x(), f_.us_y[P] - uw.y()).dot(t);
  const double n_f = wall_normal_stress(scene_.models.friction.model, k.p_kin, k.p_fr);
  return wall_->evaluate({std::max(f_.alpha_s[P], 0.0), k.g0, k.theta, slip, n_f});
}

void TwoFluidSolver::initialise_flat_bed() {
  const int n = mesh_.num_cells();
  const double a0 = scene_.particles.alpha_init;
  const double target = scene_.drum.fill_fraction * mesh_.total_area();
  // Bisection on the bed level h so that the bed (alpha_init below y = h) fills the fraction.
  double lo = -mesh_.radius(), hi = mesh_.radius();
  std::vector<std::vector<Eigen::Vector2d>> polys(n);
  for (int c = 0; c < n; ++c) polys[c] = mesh_.vertices(c);
  for (int it = 0; it < 100; ++it) {
    const double h = 0.5 * (lo + hi);
    double a = 0;
    for (int c = 0; c < n; ++c) a += area_below(polys[c], h);
    (a < target ? lo : hi) = h;
  }
  const double h = 0.5 * (lo + hi);
  for (int c = 0; c < n; ++c) f_.alpha_s[c] = a0 * area_below(polys[c], h) / mesh_.area(c);
  f_.us_x.setZero();
  f_.us_y.setZero();
  f_.ug_x.setZero();
  f_.ug_y.setZero();
  // Hydrostatic gas pressure as a start (relative to the centre cell).
  for (int c = 0; c < n; ++c) f_.p[c] = -scene_.gas.density_kgm3 * kGravity * mesh_.centroid(c).y();
  f_.theta.setConstant(scene_.numerics.regularisation.theta_min_m2s2);
  refresh_closures();
}

void TwoFluidSolver::initialise_lithostatic_bed() {
  // A flat bed at rest in equilibrium with its own weight: below the bed level h each cell's
  // alpha_s solves p_s(alpha_s, Theta_min) = rho_s alpha_s g (h - y), the lithostatic load of a
  // column (the same granular pressure, Eq. 17, and regularised g0 the solver uses), so the bed
  // does not collapse at t = 0. h is chosen so that the solids volume equals that of the flat bed
  // at alpha_init filling drum.fill_fraction (same mass as initialise_flat_bed).
  const auto& P = scene_.particles;
  const auto& reg = scene_.numerics.regularisation;
  const double th = reg.theta_min_m2s2, rho = P.density_kgm3;
  const int n = mesh_.num_cells();
  auto alpha_at_load = [&](double load) {
    double lo = 0.0, hi = P.alpha_max * (1.0 - 1e-9);
    for (int it = 0; it < 80; ++it) {
      const double a = 0.5 * (lo + hi);
      const auto g0 = ktgf::g0_ogawa_regularised(a, P.alpha_max, reg.g0_alpha_ratio);
      (ktgf::solids_pressure(a, rho, P.restitution, g0.value, th) < load ? lo : hi) = a;
    }
    return 0.5 * (lo + hi);
  };
  auto fill = [&](double h) {
    // column load with the local alpha (integrated down from the surface on a fine 1-D grid)
    const int m = 400;
    const double y0 = -mesh_.radius();
    std::vector<double> ya(m + 1), aa(m + 1);
    double load = 0.0;
    for (int k = 0; k <= m; ++k) {
      const double y = h - (h - y0) * k / m;
      const double a = alpha_at_load(load);
      ya[k] = y;
      aa[k] = a;
      load += rho * a * kGravity * (h - y0) / m;
    }
    for (int c = 0; c < n; ++c) {
      const double y = mesh_.centroid(c).y();
      if (y >= h) {
        f_.alpha_s[c] = 0.0;
        continue;
      }
      const double s = (h - y) / (h - y0) * m;
      const int k = std::min(m - 1, static_cast<int>(s));
      const double w = s - k;
      f_.alpha_s[c] = (1 - w) * aa[k] + w * aa[k + 1];
    }
    return solids_volume();
  };
  initialise_flat_bed();  // velocities, pressure, theta; and the target solids volume
  const double target = solids_volume();
  double lo = -mesh_.radius(), hi = mesh_.radius();
  for (int it = 0; it < 60; ++it) {
    const double h = 0.5 * (lo + hi);
    (fill(h) < target ? lo : hi) = h;
  }
  fill(0.5 * (lo + hi));
  // exact mass match (the level bisection leaves a tiny residual)
  f_.alpha_s *= target / solids_volume();
  refresh_closures();
}

void TwoFluidSolver::set_rigid_rotation() {
  for (int c = 0; c < mesh_.num_cells(); ++c) {
    const Eigen::Vector2d u = wall_velocity(mesh_.centroid(c));
    f_.us_x[c] = f_.ug_x[c] = u.x();
    f_.us_y[c] = f_.ug_y[c] = u.y();
  }
}

double TwoFluidSolver::solids_volume() const {
  double v = 0;
  for (int c = 0; c < mesh_.num_cells(); ++c) v += f_.alpha_s[c] * mesh_.area(c);
  return v;
}

/// Gauss gradients. kind 0: zero normal gradient at the wall (face value = cell value);
/// kind 1: wall value extrapolated with the previous gradient (pressures);
/// kind 2/3: solids velocity x/y (wall velocity for no-slip, cell value otherwise);
/// kind 4/5: gas velocity x/y (no-slip: wall velocity).
void TwoFluidSolver::gradients(const Eigen::VectorXd& q, std::vector<Eigen::Vector2d>& g,
                               int kind) const {
  const bool solids_no_slip = scene_.wall.solids == "no_slip";
  g = gauss_gradient(mesh_, [&](const Face& fc) {
    const int P = fc.owner, N = fc.neighbour;
    if (N >= 0) return fc.weight * q[P] + (1 - fc.weight) * q[N];
    if (kind == 1) return q[P] + g[P].dot(fc.centre - mesh_.centroid(P));
    if ((kind == 2 || kind == 3) && solids_no_slip) return wall_velocity(fc.centre)[kind - 2];
    if (kind == 4 || kind == 5) return wall_velocity(fc.centre)[kind - 4];
    return q[P];
  });
}

void TwoFluidSolver::solids_pressure_gradient() {
  grad_ps_ = gauss_gradient(mesh_, [&](const Face& fc) {
    const int P = fc.owner, N = fc.neighbour;
    if (N >= 0) return solids_pressure_face(cell_[P].p_s, cell_[N].p_s, 0, 0, 0, 0, fc.weight).k;
    return cell_[P].p_s + grad_ps_[P].dot(fc.centre - mesh_.centroid(P));
  });
}

void TwoFluidSolver::update_closures(double dt, bool update_theta) {
  gradients(f_.p, grad_p_, 1);
  gradients(f_.us_x, grad_usx_, 2);
  gradients(f_.us_y, grad_usy_, 3);
  gradients(f_.ug_x, grad_ugx_, 4);
  gradients(f_.ug_y, grad_ugy_, 5);
  compute_closures(dt, update_theta);
  solids_pressure_gradient();
}

void TwoFluidSolver::refresh_closures() { update_closures(scene_.numerics.dt_s, true); }

void TwoFluidSolver::compute_closures(double dt, bool update_theta) {
  const FlowField& f = f_;
  const auto& P = scene_.particles;
  const auto& reg = scene_.numerics.regularisation;
  const double rho = P.density_kgm3, d = P.diameter_m, e = P.restitution, amax = P.alpha_max;
  const double rho_g = scene_.gas.density_kgm3, mu_g = scene_.gas.viscosity_pas;
  const bool algebraic = scene_.models.granular_temperature.model == "algebraic";
  const int n = mesh_.num_cells();
  for (int c = 0; c < n; ++c) {
    Cell& k = cell_[c];
    const double a = std::max(f.alpha_s[c], 0.0);
    const ktgf::ValueSlope g0 = ktgf::g0_ogawa_regularised(a, amax, reg.g0_alpha_ratio);
    k.g0 = g0.value;
    k.dg0 = g0.slope;
    // Strain rate of the solids (plane, D_zz = 0).
    const double dxx = grad_usx_[c].x(), dyy = grad_usy_[c].y();
    const double dxy = 0.5 * (grad_usx_[c].y() + grad_usy_[c].x());
    const double trD = dxx + dyy, DD = dxx * dxx + dyy * dyy + 2 * dxy * dxy;
    const double slip = std::hypot(f.us_x[c] - f.ug_x[c], f.us_y[c] - f.ug_y[c]);
    k.K = a > 0 ? drag_->K(a, rho_g, mu_g, d, slip) : 0.0;
    double theta = ktgf::theta_floored(f.theta[c], reg.theta_min_m2s2);
    if (algebraic && update_theta) {
      // Dilute cells (alpha_s below numerics.regularisation.alpha_momentum_floor) carry no
      // fluctuation energy: there the local balance degenerates (Theta ~ 1/alpha^2 under
      // compression), as MFiX also cuts it off below its dilute threshold.
      const double th_eq = a > reg.alpha_momentum_floor
                               ? ktgf::theta_floored(ktgf::theta_algebraic(a, rho, d, e, k.g0, k.K, DD, trD),
                                                     reg.theta_min_m2s2)
                               : reg.theta_min_m2s2;
      // Geometric under-relaxation within the Picard iterations (the fixed point is unchanged).
      theta = std::sqrt(theta * th_eq);
    }
    k.theta = theta;
    const double p_kin = ktgf::solids_pressure(a, rho, e, k.g0, theta);
    const double c_kin = ktgf::dsolids_pressure_dalpha(a, rho, e, k.g0, k.dg0, theta);
    const FrictionalStress fr = friction_->evaluate({a, p_kin, i2d_planar(dxx, dyy, dxy)});
    k.p_s = p_kin + fr.p_fr;
    k.c_s = c_kin + fr.dp_fr_dalpha;
    k.p_kin = p_kin;
    k.p_fr = fr.p_fr;
    k.mu = ktgf::mu_s_collisional(a, rho, d, e, k.g0, theta) +
           ktgf::mu_s_kinetic(a, rho, d, e, k.g0, theta) + fr.mu_fr;
    k.mu_kc = k.mu - fr.mu_fr;
    k.lam = ktgf::lambda_s(a, rho, d, e, k.g0, theta);
    k.a_s = rho * std::max(a, reg.alpha_momentum_floor) / dt;
    k.a_g = rho_g * std::max(1.0 - a, reg.alpha_momentum_floor) / dt;
  }
  // Viscous part of the momentum "diagonal" per unit volume (for momentum interpolation).
  std::vector<double> vs(n, 0.0), vg(n, 0.0);
  for (const Face& fc : mesh_.faces()) {
    const int Pc = fc.owner, N = fc.neighbour;
    if (N < 0) continue;
    const double ms = harmonic(std::max(f.alpha_s[Pc], 0.0) * cell_[Pc].mu,
                               std::max(f.alpha_s[N], 0.0) * cell_[N].mu) * fc.length / fc.dist;
    const double mg = mu_g * fc.length / fc.dist;
    vs[Pc] += ms;
    vs[N] += ms;
    vg[Pc] += mg;
    vg[N] += mg;
  }
  for (int c = 0; c < n; ++c) {
    cell_[c].a_s += vs[c] / mesh_.area(c);
    cell_[c].a_g += vg[c] / mesh_.area(c);
    f_.p_s[c] = cell_[c].p_s;
    f_.mu_s[c] = cell_[c].mu;
    if (algebraic) f_.theta[c] = cell_[c].theta;
  }
}

void TwoFluidSolver::assemble(double dt, const FlowField& old, std::vector<Eigen::Triplet<double>>& T,
                              Eigen::VectorXd& b) {
  const int n = mesh_.num_cells();
  const auto& Pp = scene_.particles;
  const double rho = Pp.density_kgm3, rho_g = scene_.gas.density_kgm3, mu_g = scene_.gas.viscosity_pas;
  const double floor_a = scene_.numerics.regularisation.alpha_momentum_floor;
  T.clear();
  b.setZero(kNv * n);
  face_Us_.resize(mesh_.num_faces());
  auto add = [&](int r, int c, double v) { T.emplace_back(r, c, v); };

  // Current iterate as a vector (for evaluating lagged fluxes).
  Eigen::VectorXd x(kNv * n);
  for (int c = 0; c < n; ++c) {
    x[idx(c, kAlpha)] = f_.alpha_s[c];
    x[idx(c, kUsx)] = f_.us_x[c];
    x[idx(c, kUsy)] = f_.us_y[c];
    x[idx(c, kUgx)] = f_.ug_x[c];
    x[idx(c, kUgy)] = f_.ug_y[c];
    x[idx(c, kP)] = f_.p[c];
  }
  // p_s linearised in alpha: p_s = c_s alpha + k_s
  auto ps_const = [&](int c) { return cell_[c].p_s - cell_[c].c_s * f_.alpha_s[c]; };

  // ---- 1. Cell terms: accumulation, drag, gravity, Newton parts of alpha * grad p ----------
  for (int c = 0; c < n; ++c) {
    const double V = mesh_.area(c);
    const Cell& k = cell_[c];
    const double a = f_.alpha_s[c];
    const int rA = idx(c, kAlpha), rSx = idx(c, kUsx), rSy = idx(c, kUsy), rGx = idx(c, kUgx),
              rGy = idx(c, kUgy);
    add(rA, rA, V / dt);
    b[rA] += V / dt * old.alpha_s[c];
    const double ms = rho * std::max(a, floor_a) * V / dt;
    const double mg = rho_g * std::max(1.0 - a, floor_a) * V / dt;
    add(rSx, rSx, ms);
    b[rSx] += ms * old.us_x[c];
    add(rSy, rSy, ms);
    b[rSy] += ms * old.us_y[c];
    add(rGx, rGx, mg);
    b[rGx] += mg * old.ug_x[c];
    add(rGy, rGy, mg);
    b[rGy] += mg * old.ug_y[c];
    // Drag K (u_s - u_g), Eqs. 4-5, implicit in both phases.
    const double KV = k.K * V;
    for (int d = 0; d < 2; ++d) {
      const int rs = idx(c, kUsx + d), rg = idx(c, kUgx + d);
      add(rs, rs, KV);
      add(rs, rg, -KV);
      add(rg, rg, KV);
      add(rg, rs, -KV);
    }
    // Gravity alpha rho g (g = -g e_y) and the alpha grad p share the lagged alpha* of the
    // inertia term: an alpha-implicit force next to an inertia floored at alpha_momentum_floor
    // couples d(alpha) to d(u) with a gain g dt / alpha_floor in nearly empty surface cells,
    // which made the Picard iterations run away there. (The alpha* grad p part is in the face
    // loop; the bed's stiff response to compaction stays implicit through p_s(alpha).)
    b[rSy] -= rho * kGravity * V * a;
    b[rGy] -= rho_g * kGravity * V * (1.0 - a);
  }

  // Mixture continuity rows are skipped in the pinned cell 0 (see add_form_cont).
  auto add_form = [&](int row_cell, int var, double scale, const LinForm& L) {
    const int r = idx(row_cell, var);
    for (int k2 = 0; k2 < L.n; ++k2) add(r, L.col[k2], scale * L.coef[k2]);
    b[r] -= scale * L.c;
  };
  auto add_form_cont = [&](int row_cell, double scale, const LinForm& L) {
    if (row_cell == 0) return;
    add_form(row_cell, kP, scale, L);
  };

  // ---- 2. Interior faces ------------------------------------------------------------------
  for (const Face& fc : mesh_.faces()) {
    const int P = fc.owner, N = fc.neighbour;
    const Eigen::Vector2d nA = fc.normal * fc.length;
    const double w = fc.weight, A = fc.length, dist = fc.dist;
    if (N < 0) continue;
    const Cell &kP_ = cell_[P], &kN = cell_[N];
    const double aP = f_.alpha_s[P], aN = f_.alpha_s[N];
    const FaceValue psf = solids_pressure_face(kP_.p_s, kN.p_s, kP_.c_s, kN.c_s, aP, aN, w);
    // Pressure (Gauss, linear interpolation): +alpha* p_f nA in P, - in N.
    for (int d = 0; d < 2; ++d) {
      add(idx(P, kUsx + d), idx(P, kP), aP * nA[d] * w);
      add(idx(P, kUsx + d), idx(N, kP), aP * nA[d] * (1 - w));
      add(idx(N, kUsx + d), idx(P, kP), -aN * nA[d] * w);
      add(idx(N, kUsx + d), idx(N, kP), -aN * nA[d] * (1 - w));
      add(idx(P, kUgx + d), idx(P, kP), (1 - aP) * nA[d] * w);
      add(idx(P, kUgx + d), idx(N, kP), (1 - aP) * nA[d] * (1 - w));
      add(idx(N, kUgx + d), idx(P, kP), -(1 - aN) * nA[d] * w);
      add(idx(N, kUgx + d), idx(N, kP), -(1 - aN) * nA[d] * (1 - w));
      // Solids pressure p_s(alpha) (Eq. 5): p_s,f nA with the face value linearised in alpha:
      // p_s,f = hf* + sP (alpha_P - alpha_P*) + sN (alpha_N - alpha_N*).
      add(idx(P, kUsx + d), idx(P, kAlpha), nA[d] * psf.sP);
      add(idx(P, kUsx + d), idx(N, kAlpha), nA[d] * psf.sN);
      b[idx(P, kUsx + d)] -= nA[d] * psf.k;
      add(idx(N, kUsx + d), idx(P, kAlpha), -nA[d] * psf.sP);
      add(idx(N, kUsx + d), idx(N, kAlpha), -nA[d] * psf.sN);
      b[idx(N, kUsx + d)] += nA[d] * psf.k;
    }
    // Viscous stresses: implicit normal-gradient part, lagged transpose and bulk parts.
    const double mus_f = harmonic(std::max(aP, 0.0) * kP_.mu, std::max(aN, 0.0) * kN.mu);
    // Bulk coefficient alpha (lambda - 2/3 mu) at the face, built from the same harmonic means as
    // mus_f so that mus_f + bulk_f = mus_f / 3 + harm(alpha lambda) >= 0 (an arithmetic mean of
    // the bulk term next to a harmonic shear viscosity goes negative where mu jumps).
    const double bulk_f = harmonic(std::max(aP, 0.0) * kP_.lam, std::max(aN, 0.0) * kN.lam) - 2.0 / 3.0 * mus_f;
    const double cs = mus_f * A / dist, cg = mu_g * A / dist;
    Eigen::Matrix2d Gs, Gg;  // face velocity gradients G_ij = d u_i / d x_j
    Gs.row(0) = w * grad_usx_[P].transpose() + (1 - w) * grad_usx_[N].transpose();
    Gs.row(1) = w * grad_usy_[P].transpose() + (1 - w) * grad_usy_[N].transpose();
    Gg.row(0) = w * grad_ugx_[P].transpose() + (1 - w) * grad_ugx_[N].transpose();
    Gg.row(1) = w * grad_ugy_[P].transpose() + (1 - w) * grad_ugy_[N].transpose();
    // Transpose and bulk parts of Eq. 7 split in face coordinates (n, t):
    //   normal:     (mu_f + bulk_f) du_n/dn  -> implicit, coefficient mu_f/3 + alpha lambda >= 0
    //               + bulk_f du_t/dt          -> lagged
    //   tangential: mu_f du_n/dt              -> lagged
    // Lagging the whole transpose/bulk part (plain deferred correction) made the frictional bed
    // (mu_fr ~ 1e2 Pa s, strongly variable) unstable; only the tangential derivatives are lagged.
    const Eigen::Vector2d tf(-fc.normal.y(), fc.normal.x());
    const double cn = (mus_f + bulk_f) * A / dist;  // implicit normal-gradient coefficient
    const Eigen::Vector2d ts = (bulk_f * tf.dot(Gs * tf)) * nA + (mus_f * fc.normal.dot(Gs * tf)) * A * tf;
    const Eigen::Vector2d tg = mu_g * Gg.transpose() * fc.normal * A - 2.0 / 3.0 * mu_g * Gg.trace() * nA;
    for (int d = 0; d < 2; ++d) {
      const int sP = idx(P, kUsx + d), sN = idx(N, kUsx + d), gP = idx(P, kUgx + d), gN = idx(N, kUgx + d);
      add(sP, sP, cs);
      add(sP, sN, -cs);
      add(sN, sN, cs);
      add(sN, sP, -cs);
      add(gP, gP, cg);
      add(gP, gN, -cg);
      add(gN, gN, cg);
      add(gN, gP, -cg);
      b[sP] += ts[d];
      b[sN] -= ts[d];
      for (int e = 0; e < 2; ++e) {
        const double c2 = cn * fc.normal[d] * fc.normal[e];
        const int eP = idx(P, kUsx + e), eN = idx(N, kUsx + e);
        add(sP, eP, c2);
        add(sP, eN, -c2);
        add(sN, eN, c2);
        add(sN, eP, -c2);
      }
      b[gP] += tg[d];
      b[gN] -= tg[d];
    }
    // Momentum interpolation (Rhie-Chow) coefficients from the local 2x2 momentum "diagonal"
    // [a_s + K, -K; -K, a_g + K] (inertia + viscous, per unit volume), whose inverse gives each
    // phase's velocity response to grad p and grad p_s including the drag coupling.
    const double af = w * aP + (1 - w) * aN;
    const double Kf = w * kP_.K + (1 - w) * kN.K;
    const double as = w * kP_.a_s + (1 - w) * kN.a_s, ag = w * kP_.a_g + (1 - w) * kN.a_g;
    const double det = as * ag + Kf * (as + ag);
    const double Dsp = ((ag + Kf) * af + Kf * (1 - af)) / det, Dsps = (ag + Kf) / det;
    const double Dgp = (Kf * af + (as + Kf) * (1 - af)) / det, Dgps = Kf / det;
    const double gp_n = (w * grad_p_[P] + (1 - w) * grad_p_[N]).dot(fc.normal);
    const double gps_n = (w * grad_ps_[P] + (1 - w) * grad_ps_[N]).dot(fc.normal);
    auto velocity_flux = [&](int ux, double Dp, double Dps) {
      LinForm L;
      L.add(idx(P, ux), w * nA.x());
      L.add(idx(P, ux + 1), w * nA.y());
      L.add(idx(N, ux), (1 - w) * nA.x());
      L.add(idx(N, ux + 1), (1 - w) * nA.y());
      L.add(idx(P, kP), A * Dp / dist);
      L.add(idx(N, kP), -A * Dp / dist);
      L.c += A * Dp * gp_n;
      L.add(idx(P, kAlpha), A * Dps * kP_.c_s / dist);
      L.add(idx(N, kAlpha), -A * Dps * kN.c_s / dist);
      L.c += A * Dps / dist * (ps_const(P) - ps_const(N)) + A * Dps * gps_n;
      return L;
    };
    const LinForm Us = velocity_flux(kUsx, Dsp, Dsps);
    face_Us_[&fc - &mesh_.faces()[0]] = Us;
    const LinForm Ug = velocity_flux(kUgx, Dgp, Dgps);
    const double Us0 = Us.eval(x), Ug0 = Ug.eval(x);
    const int upS = Us0 >= 0 ? P : N, upG = Ug0 >= 0 ? P : N;
    const double aS = f_.alpha_s[upS], aGu = f_.alpha_s[upG];
    // Solids: F_s = a_up* U + U* a_up - a_up* U*   (Newton-linearised product)
    LinForm Fs = Us;
    for (int k2 = 0; k2 < Fs.n; ++k2) Fs.coef[k2] *= aS;
    Fs.c = aS * Us.c;
    Fs.add(idx(P, kAlpha), upS == P ? Us0 : 0.0);
    Fs.add(idx(N, kAlpha), upS == N ? Us0 : 0.0);
    Fs.c -= aS * Us0;
    // Gas: F_g = (1-a*)U + U*(1-a) - (1-a*)U* = (1-a*) U - U* a + U* a*
    LinForm Fg;
    Fg.n = 0;
    for (int k2 = 0; k2 < Ug.n; ++k2) Fg.add(Ug.col[k2], (1 - aGu) * Ug.coef[k2]);
    Fg.c = (1 - aGu) * Ug.c + Ug0 * aGu;
    // the "- U* a" term (fixed pattern: both alphas listed)
    LinForm Fg2;
    Fg2.add(idx(P, kAlpha), upG == P ? -Ug0 : 0.0);
    Fg2.add(idx(N, kAlpha), upG == N ? -Ug0 : 0.0);
    add_form(P, kAlpha, 1.0, Fs);
    add_form(N, kAlpha, -1.0, Fs);
    add_form_cont(P, 1.0, Fs);
    add_form_cont(N, -1.0, Fs);
    add_form_cont(P, 1.0, Fg);
    add_form_cont(N, -1.0, Fg);
    add_form_cont(P, 1.0, Fg2);
    add_form_cont(N, -1.0, Fg2);
    // Momentum convection, non-conservative first-order upwind with the lagged mass flux:
    // inflow into a cell adds m (u_cell - u_upwind).
    const double msf = rho * aS * Us0, mgf = rho_g * (1 - aGu) * Ug0;
    for (int d = 0; d < 2; ++d) {
      const int sP = idx(P, kUsx + d), sN = idx(N, kUsx + d), gP = idx(P, kUgx + d), gN = idx(N, kUgx + d);
      const double inN = std::max(msf, 0.0), inP = std::max(-msf, 0.0);
      add(sN, sN, inN);
      add(sN, sP, -inN);
      add(sP, sP, inP);
      add(sP, sN, -inP);
      const double ginN = std::max(mgf, 0.0), ginP = std::max(-mgf, 0.0);
      add(gN, gN, ginN);
      add(gN, gP, -ginN);
      add(gP, gP, ginP);
      add(gP, gN, -ginP);
    }
  }

  // ---- 3. Wall faces ---------------------------------------------------------------------
  for (int fi : mesh_.wall_faces()) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner;
    const Cell& k = cell_[P];
    const double a = f_.alpha_s[P], A = fc.length;
    const Eigen::Vector2d nrm = fc.normal, nA = nrm * A, r = fc.centre - mesh_.centroid(P);
    const Eigen::Vector2d uw = wall_velocity(fc.centre);
    const Eigen::Vector2d t(-nrm.y(), nrm.x());
    // Pressure and solids pressure at the wall: extrapolated with the lagged gradient.
    const double ps_extra = grad_ps_[P].dot(r), p_extra = grad_p_[P].dot(r);
    for (int d = 0; d < 2; ++d) {
      add(idx(P, kUsx + d), idx(P, kP), a * nA[d]);
      b[idx(P, kUsx + d)] -= a * nA[d] * p_extra;
      add(idx(P, kUgx + d), idx(P, kP), (1 - a) * nA[d]);
      b[idx(P, kUgx + d)] -= (1 - a) * nA[d] * p_extra;
      add(idx(P, kUsx + d), idx(P, kAlpha), nA[d] * k.c_s);
      b[idx(P, kUsx + d)] -= nA[d] * (ps_const(P) + ps_extra);
    }
    // Gas: no-slip on the moving wall.
    const double cg = mu_g * A / fc.dist;
    for (int d = 0; d < 2; ++d) {
      add(idx(P, kUgx + d), idx(P, kUgx + d), cg);
      b[idx(P, kUgx + d)] += cg * uw[d];
    }
    // Solids: the wall model (no-slip, free-slip, Johnson-Jackson Eq. 26).
    const double amu = std::max(a, 0.0) * k.mu;
    const double cs = amu * A / fc.dist;
    double slip0 = 0.0;
    const WallResponse wr = wall_response(fc, slip0);
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) {
        double coef;
        if (wr.no_slip) coef = (i == j) ? cs : 0.0;
        // normal component: u.n -> 0 through the normal viscous stress; tangential: tau(slip)
        else coef = cs * nrm[i] * nrm[j] - wr.dtau_dslip * A * t[i] * t[j];
        add(idx(P, kUsx + i), idx(P, kUsx + j), coef);
      }
      if (wr.no_slip) b[idx(P, kUsx + i)] += cs * uw[i];
      else b[idx(P, kUsx + i)] += (wr.tau - wr.dtau_dslip * (slip0 + uw.dot(t))) * A * t[i];
    }
  }
  // Pressure pin in cell 0.
  add(idx(0, kP), idx(0, kP), 1.0);
  b[idx(0, kP)] = 0.0;
}

void TwoFluidSolver::solve_theta_transport(double dt, const FlowField& old) {
  // Eq. (13), non-conservative form (the solids continuity subtracted):
  //   3/2 rho [alpha (Theta - Theta^n)/dt + sum_in F (Theta_P - Theta_up)/V]
  //     = div(k_Theta grad Theta) + (-p_s I + tau_kc):grad u - gamma_Theta + phi_gs,
  // conduction implicit, dissipation and phi_gs linearised implicitly (Newton in Theta),
  // production lagged, the Johnson-Jackson wall flux lagged.
  const auto& Pp = scene_.particles;
  const auto& reg = scene_.numerics.regularisation;
  const double rho = Pp.density_kgm3, d = Pp.diameter_m, e = Pp.restitution;
  const int n = mesh_.num_cells();
  std::vector<Eigen::Triplet<double>> T;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  std::vector<double> kth(n);
  for (int c = 0; c < n; ++c) {
    const double a = std::max(f_.alpha_s[c], 0.0);
    const Cell& k = cell_[c];
    const double th = std::max(f_.theta[c], reg.theta_min_m2s2);
    kth[c] = a > 0 ? ktgf::k_theta(a, rho, d, e, k.g0, th) : 0.0;
    const double V = mesh_.area(c);
    const double m = 1.5 * rho * std::max(a, reg.alpha_momentum_floor) * V / dt;
    const double dxx = grad_usx_[c].x(), dyy = grad_usy_[c].y();
    const double dxy = 0.5 * (grad_usx_[c].y() + grad_usy_[c].x());
    const double trD = dxx + dyy, DD = dxx * dxx + dyy * dyy + 2 * dxy * dxy;
    const double prod = -k.p_kin * trD + a * k.mu_kc * (2 * DD - 2.0 / 3.0 * trD * trD) + a * k.lam * trD * trD;
    const double gam = ktgf::gamma_theta(a, rho, d, e, k.g0, th, trD);
    const double gam_slope = 3.0 * (1 - e * e) * a * a * rho * k.g0 *
                             (6.0 / d * std::sqrt(th / kPi) - trD);  // d gamma / d Theta
    const double diag = m + V * std::max(gam_slope, 0.0) + 3.0 * k.K * V;
    T.emplace_back(c, c, diag);
    rhs[c] += m * old.theta[c] + V * (prod - gam + std::max(gam_slope, 0.0) * th);
  }
  for (const Face& fc : mesh_.faces()) {
    const int P = fc.owner, N = fc.neighbour;
    if (N < 0) {
      // Johnson-Jackson granular-energy wall flux (into the bed), lagged.
      double slip = 0.0;
      const WallResponse wr = wall_response(fc, slip);
      rhs[P] += wr.theta_flux * fc.length;
      T.emplace_back(P, P, 0.0);
      continue;
    }
    const double kf = harmonic(kth[P], kth[N]) * fc.length / fc.dist;
    T.emplace_back(P, P, kf);
    T.emplace_back(P, N, -kf);
    T.emplace_back(N, N, kf);
    T.emplace_back(N, P, -kf);
    // convection with the solids volume flux (centred velocity estimate, upwind)
    const double U = (fc.weight * Eigen::Vector2d(f_.us_x[P], f_.us_y[P]) +
                      (1 - fc.weight) * Eigen::Vector2d(f_.us_x[N], f_.us_y[N])).dot(fc.normal) * fc.length;
    const double F = 1.5 * rho * (U >= 0 ? f_.alpha_s[P] : f_.alpha_s[N]) * U;
    if (F > 0) {
      T.emplace_back(N, N, F);
      T.emplace_back(N, P, -F);
    } else {
      T.emplace_back(P, P, -F);
      T.emplace_back(P, N, F);
    }
  }
  Eigen::SparseMatrix<double> M(n, n);
  M.setFromTriplets(T.begin(), T.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(M);
  Eigen::VectorXd th = lu.solve(rhs);
  for (int c = 0; c < n; ++c) f_.theta[c] = std::max(th[c], reg.theta_min_m2s2);
}

void TwoFluidSolver::resolve_alpha(double dt, const FlowField& old, const Eigen::VectorXd& x) {
  // The coupled solve linearises alpha_up * U (Newton), which is not positivity preserving.
  // Re-solve the solids continuity alone with the new face velocity fluxes U (evaluated from
  // the coupled solution, which carries the implicit solids-pressure response) and implicit
  // first-order upwind alpha: an M-matrix whose columns sum to V/dt, so alpha >= 0 and the solids
  // volume is conserved to round-off. At convergence it agrees with the coupled solution.
  const int n = mesh_.num_cells();
  std::vector<Eigen::Triplet<double>> T;
  T.reserve(5 * n);
  Eigen::VectorXd rhs(n);
  for (int c = 0; c < n; ++c) {
    T.emplace_back(c, c, mesh_.area(c) / dt);
    rhs[c] = mesh_.area(c) / dt * old.alpha_s[c];
  }
  for (int fi = 0; fi < mesh_.num_faces(); ++fi) {
    const Face& fc = mesh_.face(fi);
    if (fc.neighbour < 0) continue;
    // U = U_rest + U_ps(alpha): the solids-pressure part (entries 6 and 7 of the form, the
    // compact p_s difference, linear in alpha_P and alpha_N) stays implicit in alpha, as in the
    // coupled system; otherwise the re-solve would treat dp_s/dalpha explicitly and ping-pong.
    const LinForm& L = face_Us_[fi];
    const int P = fc.owner, N = fc.neighbour;
    const double U = L.eval(x);
    const double cP = L.coef[6], cN = L.coef[7];  // columns alpha_P, alpha_N
    const double U_rest = U - cP * x[idx(P, kAlpha)] - cN * x[idx(N, kAlpha)];
    const int up = U >= 0 ? P : N;
    const double a_up = std::max(x[idx(up, kAlpha)], 0.0);
    // advective part: implicit upwind alpha with the lagged U_rest
    if (U_rest >= 0) {
      T.emplace_back(P, P, U_rest);
      T.emplace_back(N, P, -U_rest);
    } else {
      T.emplace_back(N, N, -U_rest);
      T.emplace_back(P, N, U_rest);
    }
    // solids-pressure part: a_up* (cP alpha_P + cN alpha_N), cP >= 0 >= cN (a diffusion of alpha)
    T.emplace_back(P, P, a_up * cP);
    T.emplace_back(P, N, a_up * cN);
    T.emplace_back(N, P, -a_up * cP);
    T.emplace_back(N, N, -a_up * cN);
  }
  Eigen::SparseMatrix<double> M(n, n);
  M.setFromTriplets(T.begin(), T.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(M);
  const Eigen::VectorXd a = lu.solve(rhs);
  for (int c = 0; c < n; ++c) f_.alpha_s[c] = a[c];
}

std::string TwoFluidSolver::check_field(const FlowField& f) const {
  const double amax = scene_.particles.alpha_max;
  char buf[256];
  for (int c = 0; c < f.size(); ++c) {
    const double vals[] = {f.alpha_s[c], f.us_x[c], f.us_y[c], f.ug_x[c], f.ug_y[c], f.p[c], f.theta[c]};
    const char* names[] = {"alpha_s", "u_s,x", "u_s,y", "u_g,x", "u_g,y", "p", "Theta"};
    for (int k = 0; k < 7; ++k) {
      if (!std::isfinite(vals[k])) {
        std::snprintf(buf, sizeof buf, "t = %.6g s: %s is not finite in cell %d at (x, y) = (%.4g, %.4g) m",
                      time_, names[k], c, mesh_.centroid(c).x(), mesh_.centroid(c).y());
        return buf;
      }
    }
    if (f.alpha_s[c] >= amax || f.alpha_s[c] < -1e-9) {
      std::snprintf(buf, sizeof buf,
                    "t = %.6g s: alpha_s = %.6g out of [0, alpha_max = %.4g) in cell %d at (x, y) = (%.4g, %.4g) m",
                    time_, f.alpha_s[c], amax, c, mesh_.centroid(c).x(), mesh_.centroid(c).y());
      return buf;
    }
  }
  return "";
}

StepReport TwoFluidSolver::advance(double dt) {
  StepReport rep;
  const FlowField old = f_;
  const int n = mesh_.num_cells();
  const auto& num = scene_.numerics;
  const double u_ref = std::max(std::abs(wall_speed()), 1e-2);
  std::vector<Eigen::Triplet<double>> T;
  Eigen::VectorXd b;
  for (int it = 1; it <= num.max_nonlinear_iterations; ++it) {
    double t0 = now_s();
    update_closures(dt, /*update_theta=*/it == 1);
    double t1 = now_s();
    times_.closures += t1 - t0;
    assemble(dt, old, T, b);
    A_.resize(kNv * n, kNv * n);
    A_.setFromTriplets(T.begin(), T.end());
    double t2 = now_s();
    times_.assembly += t2 - t1;
    if (!pattern_ready_) {
      lu_.analyzePattern(A_);
      pattern_ready_ = true;
    }
    lu_.factorize(A_);
    double t3 = now_s();
    times_.factorisation += t3 - t2;
    if (lu_.info() != Eigen::Success || !b.allFinite()) {
      f_ = old;
      rep.ok = false;
      rep.reason = "t = " + std::to_string(time_) + " s: the coupled linear system is singular (" + lu_.lastErrorMessage() + ")";
      return rep;
    }
    Eigen::VectorXd x = lu_.solve(b);
    times_.solve += now_s() - t3;
    ++times_.iterations;
    double da = 0, du = 0;
    int worst_cell = 0;
    for (int c = 0; c < n; ++c) {
      if (std::abs(x[idx(c, kAlpha)] - f_.alpha_s[c]) > da) worst_cell = c;
      da = std::max(da, std::abs(x[idx(c, kAlpha)] - f_.alpha_s[c]));
      // velocity change weighted by the solids fraction: massless solids in the freeboard do
      // not decide convergence
      const double wa = std::min(1.0, std::max(f_.alpha_s[c], 0.0) / (0.5 * scene_.particles.alpha_max));
      du = std::max({du, wa * std::abs(x[idx(c, kUsx)] - f_.us_x[c]), wa * std::abs(x[idx(c, kUsy)] - f_.us_y[c])});
      f_.alpha_s[c] = x[idx(c, kAlpha)];
      f_.us_x[c] = x[idx(c, kUsx)];
      f_.us_y[c] = x[idx(c, kUsy)];
      f_.ug_x[c] = x[idx(c, kUgx)];
      f_.ug_y[c] = x[idx(c, kUgy)];
      f_.p[c] = x[idx(c, kP)];
    }
    resolve_alpha(dt, old, x);
    if (scene_.models.granular_temperature.model == "transport") {
      double t4 = now_s();
      solve_theta_transport(dt, old);
      times_.theta += now_s() - t4;
    }
    if (std::getenv("DRUMCAL_DEBUG_ITER")) {
      double csmax = 0, mumax = 0, thmax = 0, Kmax = 0;
      for (const Cell& k : cell_) { csmax = std::max(csmax, k.c_s); mumax = std::max(mumax, k.mu); thmax = std::max(thmax, k.theta); Kmax = std::max(Kmax, k.K); }
      std::fprintf(stderr, "  worst cell %d ring %d sector %d alpha %.4g\n", worst_cell, mesh_.ring_of(worst_cell), mesh_.sector_of(worst_cell), f_.alpha_s[worst_cell]);
      std::fprintf(stderr, "  it %d da %.3e du %.3e amin %.3e amax %.5f |us|max %.3e |ug|max %.3e pmax %.3e pmin %.3e c_s %.3e mu %.3e th %.3e K %.3e\n", it, da, du,
                   f_.alpha_s.minCoeff(), f_.alpha_s.maxCoeff(), f_.us_x.cwiseAbs().maxCoeff() + f_.us_y.cwiseAbs().maxCoeff(),
                   f_.ug_x.cwiseAbs().maxCoeff() + f_.ug_y.cwiseAbs().maxCoeff(), f_.p.maxCoeff(), f_.p.minCoeff(), csmax, mumax, thmax, Kmax);
    }
    {
      const std::string bad_it = check_field(f_);
      if (!bad_it.empty() && bad_it.find("not finite") != std::string::npos) {
        f_ = old;
        rep.ok = false;
        rep.reason = bad_it + " (Picard iteration " + std::to_string(it) + ")";
        return rep;
      }
    }
    rep.iterations = it;
    rep.change = std::max(da / scene_.particles.alpha_max, du / u_ref);
    if (!std::isfinite(rep.change)) break;
    if (rep.change < num.nonlinear_tol) {
      rep.converged = true;
      break;
    }
    if (it > 3 && rep.change > 1.0) break;  // diverging: give up early, the caller halves dt
  }
  if (!rep.converged && !(rep.change < 10.0 * num.nonlinear_tol)) {
    // Not converged: reject the step (field restored, time not advanced); the caller retries
    // with a smaller step.
    f_ = old;
    return rep;
  }
  const std::string bad = check_field(f_);
  if (!bad.empty()) {
    rep.ok = false;
    rep.reason = bad;
    f_ = old;
    return rep;
  }
  time_ += dt;
  return rep;
}

}  // namespace drumcal
