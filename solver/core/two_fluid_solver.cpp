#include "core/two_fluid_solver.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <utility>

#include "boundary/wall_normal_stress.hpp"
#include "closures/ktgf.hpp"
#include "linear/klu_refactor_lu.hpp"

namespace drumcal {

/// The factorisations of the segregated systems, kept across steps: their sparsity patterns are
/// fixed (every face adds all its entries, zero or not), so the symbolic analysis runs once.
/// SuiteSparse KLU (AMD + block triangular form, built for small, very sparse unsymmetric
/// matrices) factorises these systems 4-6 times faster than Eigen's SparseLU (measured: 1262
/// unknowns 1.0 ms vs 6.8 ms), and refactorises them with the stored pivot order
/// (linear/klu_refactor_lu.hpp, 1.5x less wall time per run); the pressure Laplacian is
/// symmetric positive: SimplicialLDLT.
namespace {
/// Assembles a sparse matrix whose pattern and order of contributions are the same at every call:
/// the first call builds it from triplets and records where each contribution lands, later calls
/// add straight into the stored values (no triplet sort; the assembly was a third of the step).
class FixedPatternAssembler {
 public:
  void begin(int rows, int cols) {
    if (!ready_) {
      T_.clear();
      M_.resize(rows, cols);
    } else {
      std::fill(M_.valuePtr(), M_.valuePtr() + M_.nonZeros(), 0.0);
      next_ = 0;
    }
  }
  void add(int r, int c, double v) {
    if (!ready_) T_.emplace_back(r, c, v);
    else M_.valuePtr()[pos_[next_++]] += v;
  }
  /// The assembled matrix; false if the contributions did not follow the recorded pattern.
  bool finish() {
    if (!ready_) {
      M_.setFromTriplets(T_.begin(), T_.end());
      M_.makeCompressed();
      pos_.resize(T_.size());
      for (size_t k = 0; k < T_.size(); ++k)
        pos_[k] = &M_.coeffRef(T_[k].row(), T_[k].col()) - M_.valuePtr();
      T_.clear();
      T_.shrink_to_fit();
      ready_ = true;
      return true;
    }
    return next_ == pos_.size();
  }
  const Eigen::SparseMatrix<double>& matrix() const { return M_; }

 private:
  bool ready_ = false;
  size_t next_ = 0;
  std::vector<Eigen::Triplet<double>> T_;
  std::vector<std::ptrdiff_t> pos_;
  Eigen::SparseMatrix<double> M_;
};
}  // namespace

struct TwoFluidSolver::LinearSolvers {
  FixedPatternAssembler mom_asm[2], alpha_asm, p_asm;
  KluRefactorLU mom[2], alpha;  // KLU, refactorised with the stored pivot order (linear/klu_refactor_lu.hpp)
  bool p_ready = false;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> p;
};

namespace {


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

/// Barth-Jespersen limited gradient (Barth & Jespersen, AIAA paper 89-0366, 1989): g scaled by
/// the largest psi in [0, 1] for which the reconstruction q_P + psi g.(x_f - x_P) at every
/// interior face of P stays within the min and max of q over P and its face neighbours. A field
/// that is linear on the grid is not limited (psi = 1); at an extremum psi -> 0 (first order).
/// Wall faces carry no convective flux and are left out.
std::vector<Eigen::Vector2d> barth_jespersen(const DrumMesh& mesh, const Eigen::VectorXd& q,
                                             const std::vector<Eigen::Vector2d>& g) {
  const int n = mesh.num_cells();
  std::vector<double> lo(q.data(), q.data() + n), hi(lo);
  for (const Face& fc : mesh.faces()) {
    if (fc.neighbour < 0) continue;
    const int P = fc.owner, N = fc.neighbour;
    lo[P] = std::min(lo[P], q[N]);
    hi[P] = std::max(hi[P], q[N]);
    lo[N] = std::min(lo[N], q[P]);
    hi[N] = std::max(hi[N], q[P]);
  }
  std::vector<double> psi(n, 1.0);
  auto limit = [&](int c, const Eigen::Vector2d& xf) {
    const double dq = g[c].dot(xf - mesh.centroid(c));
    if (dq > 0) psi[c] = std::min(psi[c], (hi[c] - q[c]) / dq);
    else if (dq < 0) psi[c] = std::min(psi[c], (lo[c] - q[c]) / dq);
  };
  for (const Face& fc : mesh.faces()) {
    if (fc.neighbour < 0) continue;
    limit(fc.owner, fc.centre);
    limit(fc.neighbour, fc.centre);
  }
  std::vector<Eigen::Vector2d> out(n);
  for (int c = 0; c < n; ++c) out[c] = std::max(psi[c], 0.0) * g[c];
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

/// The face volume fluxes of both phases: none through a boundary face (the drum wall is
/// impermeable); interior(fi, face, owner, neighbour) -> {phi_s, phi_g} through an interior face.
template <class InteriorFlux>
void set_face_fluxes(const DrumMesh& mesh, std::vector<double>& phi_s, std::vector<double>& phi_g,
                     InteriorFlux interior) {
  for (int fi = 0; fi < mesh.num_faces(); ++fi) {
    const Face& fc = mesh.face(fi);
    if (fc.neighbour < 0) {
      phi_s[fi] = phi_g[fi] = 0.0;
      continue;
    }
    const std::pair<double, double> phi = interior(fi, fc, fc.owner, fc.neighbour);
    phi_s[fi] = phi.first;
    phi_g[fi] = phi.second;
  }
}

}  // namespace

TwoFluidSolver::TwoFluidSolver(const Scene& scene)
    : TwoFluidSolver(scene, DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m)) {}

TwoFluidSolver::~TwoFluidSolver() = default;
TwoFluidSolver::TwoFluidSolver(TwoFluidSolver&&) noexcept = default;

TwoFluidSolver::TwoFluidSolver(const Scene& scene, DrumMesh mesh)
    : scene_(scene), mesh_(std::move(mesh)), ls_(std::make_unique<LinearSolvers>()) {
  friction_ = make_frictional_viscosity(scene_.models.friction.model,
                                        {scene_.particles.alpha_max, scene_.models.friction,
                                         scene_.numerics.regularisation, scene_.particles.diameter_m,
                                         scene_.particles.density_kgm3});
  wall_ = make_wall_model(scene_.wall.solids, {scene_.particles.alpha_max,
                                               scene_.particles.density_kgm3, scene_.wall,
                                               scene_.numerics.regularisation});
  drag_ = make_drag_model(scene_.models.drag.model);
  theta_form_ = granular_temperature_forms().get(scene_.models.granular_temperature.model);
  convection_ = convection_schemes().get(scene_.numerics.convection_scheme);
  solids_no_slip_ = wall_->imposes_no_slip();
  wall_n_f_ = wall_normal_stress_source(scene_.models.friction.model);
  num_stab_ = scene_.numerics.stress_stabilisation;
  const int n = mesh_.num_cells();
  f_.resize(n);
  f_.theta.setConstant(scene_.numerics.regularisation.theta_min_m2s2);
  cell_.resize(n);
  for (auto* g : {&grad_usx_, &grad_usy_, &grad_ugx_, &grad_ugy_})
    g->assign(n, Eigen::Vector2d::Zero());
  phi_s_.assign(mesh_.num_faces(), 0.0);
  phi_g_.assign(mesh_.num_faces(), 0.0);
  alpha_face_.assign(mesh_.num_faces(), 0.0);
  recon_.resize(n);
  for (int c = 0; c < n; ++c) {
    Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
    for (int fi : mesh_.cell_faces(c)) {
      const Face& fc = mesh_.face(fi);
      M += fc.length * fc.normal * fc.normal.transpose();
    }
    recon_[c] = M.inverse();
  }
  for (KluRefactorLU* lu : {&ls_->mom[0], &ls_->mom[1], &ls_->alpha}) lu->set_refactorise(scene_.numerics.lu_refactorisation);
}

Eigen::Vector2d TwoFluidSolver::wall_velocity(const Eigen::Vector2d& x) const {
  const double w = scene_.operation.omega();
  return {-w * x.y(), w * x.x()};
}

double TwoFluidSolver::wall_slip_offset(const Face& fc) const {
  // The Johnson-Jackson slip is the solids velocity AT the wall relative to the wall (Eq. 26):
  // the cell value extrapolated to the face with the cell's limited gradient (lagged), not the
  // cell-centre value, whose slip is off by omega h / 2 in rigid rotation (first order in h).
  const int P = fc.owner;
  if (!scene_.numerics.wall_slip_extrapolation || lgrad_usx_.empty()) return 0.0;
  const Eigen::Vector2d r = fc.centre - mesh_.centroid(P), t(-fc.normal.y(), fc.normal.x());
  return Eigen::Vector2d(lgrad_usx_[P].dot(r), lgrad_usy_[P].dot(r)).dot(t);
}

WallResponse TwoFluidSolver::wall_response(const Face& fc, double& slip) const {
  const int P = fc.owner;
  const Cell& k = cell_[P];
  const Eigen::Vector2d uw = wall_velocity(fc.centre);
  const Eigen::Vector2d t(-fc.normal.y(), fc.normal.x());  // direction of counter-clockwise motion
  slip = Eigen::Vector2d(f_.us_x[P] - uw.x(), f_.us_y[P] - uw.y()).dot(t) + wall_slip_offset(fc);
  const double n_f = wall_normal_stress(wall_n_f_, k.p_kin, k.p_fr);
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
      (granular_pressure(a, g0, th).value < load ? lo : hi) = a;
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
/// kind 2/3: solids velocity x/y (wall velocity for no-slip; otherwise the cell value, or with
/// numerics.wall_slip_extrapolation the value extrapolated with the previous gradient);
/// kind 4/5: gas velocity x/y (no-slip: wall velocity).
void TwoFluidSolver::gradients(const Eigen::VectorXd& q, std::vector<Eigen::Vector2d>& g,
                               int kind) const {
  g = gauss_gradient(mesh_, [&](const Face& fc) {
    const int P = fc.owner, N = fc.neighbour;
    if (N >= 0) return fc.weight * q[P] + (1 - fc.weight) * q[N];
    const bool solids_velocity = kind == 2 || kind == 3;
    if (solids_velocity && solids_no_slip_) return wall_velocity(fc.centre)[kind - 2];
    // pressures, and the solids velocity at a slip wall with numerics.wall_slip_extrapolation (a
    // zero normal gradient biases the wall ring's strain by omega in rigid rotation): the cell
    // value extrapolated with the previous gradient
    if (kind == 1 || (solids_velocity && scene_.numerics.wall_slip_extrapolation))
      return q[P] + g[P].dot(fc.centre - mesh_.centroid(P));
    if (kind == 4 || kind == 5) return wall_velocity(fc.centre)[kind - 4];
    return q[P];
  });
}

void TwoFluidSolver::update_closures(bool update_theta) {
  gradients(f_.us_x, grad_usx_, 2);
  gradients(f_.us_y, grad_usy_, 3);
  if (convection_ == ConvectionScheme::kLinearUpwind || scene_.numerics.wall_slip_extrapolation) {
    lgrad_usx_ = barth_jespersen(mesh_, f_.us_x, grad_usx_);
    lgrad_usy_ = barth_jespersen(mesh_, f_.us_y, grad_usy_);
  }
  gradients(f_.ug_x, grad_ugx_, 4);
  gradients(f_.ug_y, grad_ugy_, 5);
  compute_closures(update_theta);
  // face alpha_s of the mixture continuity and the face forces (linear interpolation)
  for (int fi = 0; fi < mesh_.num_faces(); ++fi) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner, N = fc.neighbour;
    alpha_face_[fi] = N < 0 ? std::max(f_.alpha_s[P], 0.0)
                            : std::max(fc.weight * f_.alpha_s[P] + (1 - fc.weight) * f_.alpha_s[N], 0.0);
  }
}

void TwoFluidSolver::refresh_closures() {
  update_closures(true);
  // face fluxes consistent with the cell velocities (initial or warm-start fields)
  set_face_fluxes(mesh_, phi_s_, phi_g_, [&](int, const Face& fc, int P, int N) {
    const double w = fc.weight;
    return std::pair<double, double>{
        (w * Eigen::Vector2d(f_.us_x[P], f_.us_y[P]) + (1 - w) * Eigen::Vector2d(f_.us_x[N], f_.us_y[N]))
                .dot(fc.normal) * fc.length,
        (w * Eigen::Vector2d(f_.ug_x[P], f_.ug_y[P]) + (1 - w) * Eigen::Vector2d(f_.ug_x[N], f_.ug_y[N]))
                .dot(fc.normal) * fc.length};
  });
}

void TwoFluidSolver::compute_closures(bool update_theta) {
  const FlowField& f = f_;
  const auto& P = scene_.particles;
  const auto& reg = scene_.numerics.regularisation;
  const double rho = P.density_kgm3, d = P.diameter_m, e = P.restitution, amax = P.alpha_max;
  const double rho_g = scene_.gas.density_kgm3, mu_g = scene_.gas.viscosity_pas;
  const bool algebraic = theta_form_ == GranularTemperatureForm::kAlgebraic;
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
      // Dilute cells (alpha_s below numerics.regularisation.theta_dilute_alpha) carry no
      // fluctuation energy: there the local balance degenerates (dissipation ~ alpha^2, production
      // ~ alpha: the freeboard reached Theta ~ 1 m2/s2 and its p_s blew particles off the bed),
      // as MFiX also cuts Theta off below its dilute threshold.
      const double th_eq =
          a > reg.theta_dilute_alpha
              ? ktgf::theta_dilute_cutoff(
                    a, reg.theta_dilute_alpha, reg.theta_dilute_blend,
                    ktgf::theta_floored(ktgf::theta_algebraic(a, rho, d, e, k.g0, k.K, DD, trD), reg.theta_min_m2s2),
                    reg.theta_min_m2s2)
              : reg.theta_min_m2s2;
      // Geometric under-relaxation within the Picard iterations (the fixed point is unchanged).
      theta = std::sqrt(theta * th_eq);
      // Cap numerics.regularisation.theta_max_m2s2: spurious strain rates in the thin cells of
      // the innermost ring, where the surface crosses them, drove the local balance to
      // Theta ~ 1e2 m2/s2 (p_s ~ 1e5 Pa in a nearly empty cell) within 0.2 s at 5 mm.
      theta = std::min(theta, reg.theta_max_m2s2);
    }
    k.theta = theta;
    const ktgf::ValueSlope pk = granular_pressure(a, g0, theta);
    const double p_kin = pk.value, c_kin = pk.slope;
    const FrictionalStress fr = friction_->evaluate({a, p_kin, i2d_planar(dxx, dyy, dxy)});
    k.p_s = p_kin + fr.p_fr;
    k.c_s = c_kin + fr.dp_fr_dalpha;
    k.p_kin = p_kin;
    k.p_fr = fr.p_fr;
    k.mu = ktgf::mu_s_collisional(a, rho, d, e, k.g0, theta) +
           ktgf::mu_s_kinetic(a, rho, d, e, k.g0, theta) + fr.mu_fr;
    k.mu_kc = k.mu - fr.mu_fr;
    k.lam = ktgf::lambda_s(a, rho, d, e, k.g0, theta);
  }
  for (int c = 0; c < n; ++c) {
    f_.p_s[c] = cell_[c].p_s;
    f_.mu_s[c] = cell_[c].mu;
    if (algebraic) f_.theta[c] = cell_[c].theta;
  }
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
  for (int c = 0; c < f.size(); ++c) {
    // Speed bound (after the finiteness and alpha checks of every cell): ten times the wall speed plus the free-fall speed across the drum. No flow
    // of this drum comes near it; a run that does has run away (it would otherwise end "ok").
    const double u_bound = 10.0 * (std::abs(wall_speed()) + std::sqrt(2.0 * kGravity * 2.0 * mesh_.radius()));
    // (solids only where they have mass: below alpha_momentum_floor the massless solids of the
    // freeboard free-fall without bound and carry no flux)
    const double us = f.alpha_s[c] >= scene_.numerics.regularisation.alpha_momentum_floor
                          ? std::hypot(f.us_x[c], f.us_y[c]) : 0.0;
    const double ug = std::hypot(f.ug_x[c], f.ug_y[c]);
    if (us > u_bound || ug > u_bound) {
      std::snprintf(buf, sizeof buf,
                    "t = %.6g s: |%s| = %.4g m/s exceeds the bound %.3g m/s (10 (omega R + sqrt(2 g D))) in cell %d at "
                    "(x, y) = (%.4g, %.4g) m",
                    time_, us > u_bound ? "u_s" : "u_g", std::max(us, ug), u_bound, c, mesh_.centroid(c).x(),
                    mesh_.centroid(c).y());
      return buf;
    }
  }
  return "";
}

void massless_solids_follow_neighbours(const DrumMesh& mesh, double floor, FlowField& f) {
  const Eigen::VectorXd ux = f.us_x, uy = f.us_y;  // only the solids velocity changes
  for (int c = 0; c < mesh.num_cells(); ++c) {
    if (f.alpha_s[c] >= floor) continue;
    double sx = 0.0, sy = 0.0;
    int m = 0;
    for (int N : mesh.neighbours(c)) {
      if (f.alpha_s[N] < floor) continue;
      sx += ux[N];
      sy += uy[N];
      ++m;
    }
    f.us_x[c] = m > 0 ? sx / m : f.ug_x[c];
    f.us_y[c] = m > 0 ? sy / m : f.ug_y[c];
  }
}

std::vector<Eigen::Vector2d> TwoFluidSolver::reconstruct(const std::vector<double>& v) const {
  // fvc::reconstruct: u_P = (sum_f n n^T A_f)^-1 sum_f n A_f v_f over all faces of the cell (the
  // owner-to-neighbour normal and value flip together for the neighbour, so n v is the same).
  const int n = mesh_.num_cells();
  std::vector<Eigen::Vector2d> out(n, Eigen::Vector2d::Zero());
  for (int c = 0; c < n; ++c) {
    Eigen::Vector2d s = Eigen::Vector2d::Zero();
    for (int fi : mesh_.cell_faces(c)) {
      const Face& fc = mesh_.face(fi);
      s += fc.normal * (fc.length * v[fi]);
    }
    out[c] = recon_[c] * s;
  }
  return out;
}

void TwoFluidSolver::face_forces(bool solids, std::vector<double>& F) const {
  // Per unit volume, along the owner-to-neighbour normal:
  //   solids: -alpha_f dp/dn - dp_s/dn + alpha_f rho_s g.n      (Eq. 5)
  //   gas:    -(1 - alpha_f) dp/dn + (1 - alpha_f) rho_g g.n     (Eq. 4)
  const double rho = solids ? scene_.particles.density_kgm3 : scene_.gas.density_kgm3;
  F.assign(mesh_.num_faces(), 0.0);
  for (int fi = 0; fi < mesh_.num_faces(); ++fi) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner, N = fc.neighbour;
    if (N < 0) continue;
    const double a = solids ? alpha_face_[fi] : 1.0 - alpha_face_[fi];
    const double gn = -kGravity * fc.normal.y();
    double v = -a * (f_.p[N] - f_.p[P]) / fc.dist + a * rho * gn;
    if (solids) v -= (cell_[N].p_s - cell_[P].p_s) / fc.dist;
    F[fi] = v;
  }
}

// Over 120 lines: one face loop assembles every term of Eq. 6/7 for a phase; it is split when the step is rebuilt on the coupled residual (solver/coupled/).
void TwoFluidSolver::predict_momentum(bool solids, double dt, const FlowField& old,
                                      std::vector<Eigen::Vector2d>& HbyA, std::vector<double>& Adiag) {
  const double t0 = now_s();
  const int n = mesh_.num_cells();
  const auto& reg = scene_.numerics.regularisation;
  const double rho = solids ? scene_.particles.density_kgm3 : scene_.gas.density_kgm3;
  const double mu_g = scene_.gas.viscosity_pas;
  Eigen::VectorXd& ux = solids ? f_.us_x : f_.ug_x;
  Eigen::VectorXd& uy = solids ? f_.us_y : f_.ug_y;
  const Eigen::VectorXd& ox = solids ? old.us_x : old.ug_x;
  const Eigen::VectorXd& oy = solids ? old.us_y : old.ug_y;
  const Eigen::VectorXd& vx = solids ? f_.ug_x : f_.us_x;  // drag partner (lagged)
  const Eigen::VectorXd& vy = solids ? f_.ug_y : f_.us_y;
  const std::vector<double>& phi = solids ? phi_s_ : phi_g_;
  const std::vector<Eigen::Vector2d>& gx = solids ? grad_usx_ : grad_ugx_;
  const std::vector<Eigen::Vector2d>& gy = solids ? grad_usy_ : grad_ugy_;
  auto frac = [&](int c) { return solids ? std::max(f_.alpha_s[c], 0.0) : 1.0 - std::max(f_.alpha_s[c], 0.0); };

  // Face forces enter the cells as reconstructed face VELOCITY increments rAU_f F_f (as in
  // OpenFOAM's twoPhaseEulerFoam), not as reconstructed forces: a nearly empty surface cell
  // would otherwise receive half the bed's solids-pressure jump per unit volume with its
  // vanishing inertia and be shot out of the bed. Here rAU_f = 1 / interp(Ap), Ap = inertia +
  // drag per unit volume (the viscous part of the diagonal is not known before assembly).
  std::vector<double> F, vf(mesh_.num_faces(), 0.0), Ap(n);
  face_forces(solids, F);
  auto sink = [&](int c) { return sink_.empty() ? 0.0 : sink_[c]; };  // Brinkman penalisation
  for (int c = 0; c < n; ++c)
    Ap[c] = rho * std::max(frac(c), reg.alpha_momentum_floor) / dt + cell_[c].K + sink(c);
  for (int fi = 0; fi < mesh_.num_faces(); ++fi) {
    const Face& fc = mesh_.face(fi);
    if (fc.neighbour < 0) continue;
    vf[fi] = F[fi] / (fc.weight * Ap[fc.owner] + (1 - fc.weight) * Ap[fc.neighbour]);
  }
  const std::vector<Eigen::Vector2d> R = reconstruct(vf);

  // Limited velocity gradients (linear upwind only): the solids' from update_closures, the gas's here.
  const bool linear_upwind = convection_ == ConvectionScheme::kLinearUpwind;
  std::vector<Eigen::Vector2d> gas_lgx, gas_lgy;
  if (linear_upwind && !solids) {
    gas_lgx = barth_jespersen(mesh_, ux, gx);
    gas_lgy = barth_jespersen(mesh_, uy, gy);
  }
  const std::vector<Eigen::Vector2d>& lgx = solids ? lgrad_usx_ : gas_lgx;
  const std::vector<Eigen::Vector2d>& lgy = solids ? lgrad_usy_ : gas_lgy;

  FixedPatternAssembler& as = ls_->mom_asm[solids ? 0 : 1];
  as.begin(2 * n, 2 * n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(2 * n);
  auto add = [&](int r, int c, double v) { as.add(r, c, v); };
  for (int c = 0; c < n; ++c) {
    const double V = mesh_.area(c);
    const double m = rho * std::max(frac(c), reg.alpha_momentum_floor) * V / dt;
    const double KV = cell_[c].K * V, SV = sink(c) * V;
    for (int d = 0; d < 2; ++d) {
      add(2 * c + d, 2 * c + d, m + KV + SV);
      b[2 * c + d] += m * (d == 0 ? ox[c] : oy[c]) + KV * (d == 0 ? vx[c] : vy[c]) + V * Ap[c] * R[c][d];
    }
  }
  for (int fi = 0; fi < mesh_.num_faces(); ++fi) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner, N = fc.neighbour;
    if (N < 0) continue;
    const double w = fc.weight, A = fc.length, dist = fc.dist;
    const Eigen::Vector2d nA = fc.normal * A;
    Eigen::Matrix2d G;  // face velocity gradient G_ij = d u_i / d x_j (lagged)
    G.row(0) = w * gx[P].transpose() + (1 - w) * gx[N].transpose();
    G.row(1) = w * gy[P].transpose() + (1 - w) * gy[N].transpose();
    double mu_f, cn;  // shear coefficient and the extra implicit normal-normal coefficient
    double stab_mu = 0.0;  // scale of the lagged stress parts: mu_f + |bulk_f|
    Eigen::Vector2d lag;
    if (solids) {
      const double aP = std::max(f_.alpha_s[P], 0.0), aN = std::max(f_.alpha_s[N], 0.0);
      mu_f = harmonic(aP * cell_[P].mu, aN * cell_[N].mu);
      // Bulk coefficient alpha (lambda - 2/3 mu) from the same harmonic means as mu_f so that
      // mu_f + bulk_f = mu_f / 3 + harm(alpha lambda) >= 0. Transpose and bulk parts of Eq. 7 in
      // face coordinates (n, t): normal (mu_f + bulk_f) du_n/dn implicit; bulk_f du_t/dt and
      // mu_f du_n/dt lagged.
      const double bulk_f = harmonic(aP * cell_[P].lam, aN * cell_[N].lam) - 2.0 / 3.0 * mu_f;
      cn = (mu_f + bulk_f) * A / dist;
      stab_mu = mu_f + std::abs(bulk_f);
      const Eigen::Vector2d tf(-fc.normal.y(), fc.normal.x());
      lag = (bulk_f * tf.dot(G * tf)) * nA + (mu_f * fc.normal.dot(G * tf)) * A * tf;
    } else {
      const double ag = 1.0 - std::max(alpha_face_[fi], 0.0);
      mu_f = ag * mu_g;
      cn = 0.0;
      lag = mu_f * (G.transpose() * fc.normal * A) - 2.0 / 3.0 * mu_f * G.trace() * nA;
    }
    // Stabilisation of the lagged stress parts (numerics.stress_stabilisation = beta): an extra
    // implicit face Laplacian beta (mu_f + |bulk_f|) A / dist (u_P - u_N), minus the same on the
    // lagged iterate (both-sides diffusion). It damps the per-step oscillation of the lagged
    // frictional stresses in the packed bed, whose explicit limit rho alpha dx^2 / mu is ~4e-4 s at
    // 10 mm for mu = k p_s. It nearly cancels at a fixed point of the step. Measured on a full
    // packed drum in rotation (10 mm, test SteadyVerification.NoSlip...): beta = 4 moves the
    // steady state by 5e-5 omega R, 1 % of the grid's own error there (5.7e-3), whatever the
    // outer iterations' tolerance. Likely (not checked) because the lagged iterate is the
    // corrected (reconstructed) velocity and the implicit side the predicted one.
    const double cstab = num_stab_ * stab_mu * A / dist;
    const double cs = mu_f * A / dist + cstab;
    for (int d = 0; d < 2; ++d) {
      const int rP = 2 * P + d, rN = 2 * N + d;
      add(rP, rP, cs);
      add(rP, rN, -cs);
      add(rN, rN, cs);
      add(rN, rP, -cs);
      const double ul = cstab * ((d == 0 ? ux[P] : uy[P]) - (d == 0 ? ux[N] : uy[N]));
      b[rP] += lag[d] + ul;
      b[rN] -= lag[d] + ul;
      for (int e = 0; e < 2 && solids; ++e) {  // (all entries, zero or not: fixed pattern)
        const double c2 = cn * fc.normal[d] * fc.normal[e];
        add(rP, 2 * P + e, c2);
        add(rP, 2 * N + e, -c2);
        add(rN, 2 * N + e, c2);
        add(rN, 2 * P + e, -c2);
      }
    }
    // Convection, non-conservative upwind with the lagged mass flux m_f (P -> N): cell P gains
    // m_f (u_f - u_P), cell N loses m_f (u_f - u_N). First order, u_f = u_upwind: implicit (the
    // inflow into a cell adds m_in (u_cell - u_upwind)). Linear upwind (convection_scheme):
    // u_f = u_up + psi grad(u)_up.(x_f - x_up), the correction to upwind deferred to the right-hand
    // side with the current iterate's limited gradients (it converges with the outer iterations).
    const int up = phi[fi] >= 0 ? P : N;
    const double mf = rho * frac(up) * phi[fi];
    const double inN = std::max(mf, 0.0), inP = std::max(-mf, 0.0);
    for (int d = 0; d < 2; ++d) {
      add(2 * N + d, 2 * N + d, inN);
      add(2 * N + d, 2 * P + d, -inN);
      add(2 * P + d, 2 * P + d, inP);
      add(2 * P + d, 2 * N + d, -inP);
    }
    if (linear_upwind) {
      const Eigen::Vector2d r = fc.centre - mesh_.centroid(up);
      const double dx = lgx[up].dot(r), dy = lgy[up].dot(r);
      b[2 * P] -= mf * dx;
      b[2 * P + 1] -= mf * dy;
      b[2 * N] += mf * dx;
      b[2 * N + 1] += mf * dy;
    }
  }
  for (int fi : mesh_.wall_faces()) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner;
    const double A = fc.length;
    const Eigen::Vector2d nrm = fc.normal, t(-nrm.y(), nrm.x());
    const Eigen::Vector2d uw = wall_velocity(fc.centre);
    if (!solids) {
      // gas: no-slip on the moving wall
      const double cg = (1.0 - std::max(f_.alpha_s[P], 0.0)) * mu_g * A / fc.dist;
      for (int d = 0; d < 2; ++d) {
        add(2 * P + d, 2 * P + d, cg);
        b[2 * P + d] += cg * uw[d];
      }
      continue;
    }
    const double cs = std::max(f_.alpha_s[P], 0.0) * cell_[P].mu * A / fc.dist;
    double slip0 = 0.0;
    const WallResponse wr = wall_response(fc, slip0);
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) {
        double coef;
        if (wr.no_slip) coef = (i == j) ? cs : 0.0;
        // normal component u.n -> 0 through the normal viscous stress; tangential: tau(slip)
        // linearised, tau ~ tau* + dtau/dslip (slip - slip*), dtau/dslip <= 0
        else coef = cs * nrm[i] * nrm[j] - wr.dtau_dslip * A * t[i] * t[j];
        add(2 * P + i, 2 * P + j, coef);
      }
      if (wr.no_slip) b[2 * P + i] += cs * uw[i];
      else b[2 * P + i] += (wr.tau - wr.dtau_dslip * (slip0 + uw.dot(t) - wall_slip_offset(fc))) * A * t[i];
    }
    if (wr.no_slip) {
      // The rest of the viscous traction of Eq. 7 at a no-slip wall, lagged as on the interior
      // faces: the implicit term cs (u_w - u_P) carries mu (grad u) n; the transpose and bulk
      // parts alpha [mu (grad u)^T n + (lambda - 2/3 mu) tr(grad u) n] come from the wall cell's
      // gradient (whose wall-face value is the wall velocity). Without them a wall turning with
      // the bed exerted mu omega on rigid rotation (the spin-up test's first-order 2 % offset).
      // (The gas wall keeps the Laplacian form: mu_g omega ~ 2e-5 Pa against solids stresses of
      // 1e2 Pa, and the drum results stay bit-identical.)
      const double aP = std::max(f_.alpha_s[P], 0.0);
      Eigen::Matrix2d G;
      G.row(0) = gx[P].transpose();
      G.row(1) = gy[P].transpose();
      const Eigen::Vector2d lag =
          aP * (cell_[P].mu * (G.transpose() * nrm) + (cell_[P].lam - 2.0 / 3.0 * cell_[P].mu) * G.trace() * nrm) * A;
      b[2 * P] += lag.x();
      b[2 * P + 1] += lag.y();
    }
  }
  const bool same_pattern = as.finish();
  const Eigen::SparseMatrix<double>& M = as.matrix();
  const double t1 = now_s();
  times_.assembly += t1 - t0;
  auto& lu = ls_->mom[solids ? 0 : 1];
  const bool factorised = same_pattern && lu.factorize(M);
  const double t2 = now_s();
  times_.factorisation += t2 - t1;
  if (!factorised) {
    HbyA.clear();
    return;
  }
  const Eigen::VectorXd u = lu.solve(b);
  if (u.size() != b.size()) {
    HbyA.clear();
    return;
  }
  times_.solve += now_s() - t2;
  HbyA.resize(n);
  Adiag.resize(n);
  for (int c = 0; c < n; ++c) {
    ux[c] = u[2 * c];
    uy[c] = u[2 * c + 1];
    Adiag[c] = 0.5 * (M.coeff(2 * c, 2 * c) + M.coeff(2 * c + 1, 2 * c + 1)) / mesh_.area(c);
    HbyA[c] = Eigen::Vector2d(u[2 * c], u[2 * c + 1]) - R[c] * (Ap[c] / Adiag[c]);
  }
  times_.momentum += now_s() - t0;
}

void TwoFluidSolver::solve_pressure(const std::vector<double>& phi0_s, const std::vector<double>& phi0_g,
                                    const std::vector<double>& Dsp, const std::vector<double>& Dgp) {
  const double t0 = now_s();
  const int n = mesh_.num_cells();
  FixedPatternAssembler& as = ls_->p_asm;
  as.begin(n, n);
  auto add = [&](int r, int c, double v) { as.add(r, c, v); };
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  double Lsum = 0.0;
  for (int fi = 0; fi < mesh_.num_faces(); ++fi) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner, N = fc.neighbour;
    if (N < 0) continue;
    const double a_s = alpha_face_[fi], a_g = 1.0 - a_s;
    const double L = (a_s * Dsp[fi] + a_g * Dgp[fi]) * fc.length / fc.dist;
    const double q = a_s * phi0_s[fi] + a_g * phi0_g[fi];
    add(P, P, L);
    add(P, N, -L);
    add(N, N, L);
    add(N, P, -L);
    rhs[P] -= q;
    rhs[N] += q;
    if (P == 0 || N == 0) Lsum += L;
  }
  // Pin: the rows sum to zero and so does the right-hand side (every face flux appears with
  // both signs), so adding Lsum p_0 to row 0 gives p_0 = 0 exactly and keeps the matrix SPD.
  add(0, 0, Lsum > 0 ? Lsum : 1.0);
  as.finish();  // (fixed pattern by construction)
  const Eigen::SparseMatrix<double>& M = as.matrix();
  const double t1 = now_s();
  times_.assembly += t1 - t0;
  auto& ldlt = ls_->p;
  if (!ls_->p_ready) {
    ldlt.analyzePattern(M);
    ls_->p_ready = true;
  }
  ldlt.factorize(M);
  const double t2 = now_s();
  times_.factorisation += t2 - t1;
  f_.p = ldlt.solve(rhs);
  times_.solve += now_s() - t2;
  set_face_fluxes(mesh_, phi_s_, phi_g_, [&](int fi, const Face& fc, int P, int N) {
    const double dpdn = (f_.p[N] - f_.p[P]) / fc.dist * fc.length;
    return std::pair<double, double>{phi0_s[fi] - Dsp[fi] * dpdn, phi0_g[fi] - Dgp[fi] * dpdn};
  });
  times_.pressure += now_s() - t0;
}

ktgf::ValueSlope TwoFluidSolver::granular_pressure(double a, const ktgf::ValueSlope& g0, double theta) const {
  const auto& P = scene_.particles;
  const auto& reg = scene_.numerics.regularisation;
  const ktgf::ValueSlope pl = ktgf::plastic_pressure(a, reg.plastic_pressure_pa, reg.plastic_onset, P.alpha_max,
                                                     reg.plastic_exponent);
  return {ktgf::solids_pressure(a, P.density_kgm3, P.restitution, g0.value, theta) + pl.value,
          ktgf::dsolids_pressure_dalpha(a, P.density_kgm3, P.restitution, g0.value, g0.slope, theta) + pl.slope};
}

ktgf::ValueSlope TwoFluidSolver::solids_pressure_at(int c, double alpha) const {
  // p_s(alpha) of cell c at its current Theta: granular pressure + the frictional model's pressure
  // (Eq. 23 for johnson_jackson); the slope is d/dalpha at fixed Theta.
  const auto& reg = scene_.numerics.regularisation;
  const double a = std::max(alpha, 0.0);
  const ktgf::ValueSlope pk =
      granular_pressure(a, ktgf::g0_ogawa_regularised(a, scene_.particles.alpha_max, reg.g0_alpha_ratio), cell_[c].theta);
  const FrictionalStress fr = friction_->evaluate({a, pk.value, reg.i2d_floor_s2});
  return {pk.value + fr.p_fr, pk.slope + fr.dp_fr_dalpha};
}

bool TwoFluidSolver::solve_alpha(double dt, const FlowField& old, const std::vector<double>& Dsps) {
  // Solids continuity (Eq. 2) with the solids pressure implicit and nonlinear. The face velocity
  // flux is phi_s = phi_rest - G (p_s,N - p_s,P), G = rAU_f A / d, with phi_rest the flux
  // without its solids-pressure part. Newton on p_s(alpha) (fixed Theta): at each iterate a_k,
  // p_s(a) ~ p_k + c_k (a - a_k); the constant part joins the advecting flux (implicit
  // first-order upwind alpha), the linear part -G aD (c_N a_N - c_P a_P) (aD = the denser side's
  // alpha, lagged) adds c_P G aD >= 0 on the diagonal and -c_N G aD <= 0 off it. Both parts keep
  // an M-matrix whose columns sum to V/dt: each Newton solve gives alpha >= 0 and conserves
  // sum alpha V to round-off; the Newton update is damped so that no cell reaches alpha_max (a
  // convex combination of two conservative, non-negative states is both). The packing limit is
  // thus kept by the implicit, diverging plastic pressure, not by clipping.
  const double t0 = now_s();
  const int n = mesh_.num_cells(), nf = mesh_.num_faces();
  const double amax = scene_.particles.alpha_max;
  // damping limit: x = 0.9 of the plastic range (p_pl = 81 P_pl there with n = 2): far beyond any
  // load the drum produces (~1e3 Pa), and p_s stays finite enough for the next predictor
  const double a_lim = amax - 0.1 * (amax - scene_.numerics.regularisation.plastic_onset);
  std::vector<double> G(nf, 0.0), aD(nf, 0.0), rest0(nf, 0.0), rest(nf, 0.0);
  for (int fi = 0; fi < nf; ++fi) {
    const Face& fc = mesh_.face(fi);
    const int P = fc.owner, N = fc.neighbour;
    if (N < 0) continue;
    G[fi] = Dsps[fi] * fc.length / fc.dist;
    aD[fi] = std::max({f_.alpha_s[P], f_.alpha_s[N], 0.0});
    rest0[fi] = phi_s_[fi] + G[fi] * (cell_[N].p_s - cell_[P].p_s);
  }
  Eigen::VectorXd a = f_.alpha_s;
  std::vector<ktgf::ValueSlope> ps(n);
  auto& lu = ls_->alpha;
  FixedPatternAssembler& as = ls_->alpha_asm;
  const int newton_max = 3;
  for (int k = 0; k < newton_max; ++k) {
    for (int c = 0; c < n; ++c) ps[c] = solids_pressure_at(c, a[c]);
    as.begin(n, n);
    Eigen::VectorXd rhs(n);
    for (int c = 0; c < n; ++c) {
      as.add(c, c, mesh_.area(c) / dt);
      rhs[c] = mesh_.area(c) / dt * old.alpha_s[c];
    }
    for (int fi = 0; fi < nf; ++fi) {
      const Face& fc = mesh_.face(fi);
      const int P = fc.owner, N = fc.neighbour;
      if (N < 0) continue;
      const double k0P = ps[P].value - ps[P].slope * a[P], k0N = ps[N].value - ps[N].slope * a[N];
      rest[fi] = rest0[fi] - G[fi] * (k0N - k0P);
      const double rp = std::max(rest[fi], 0.0), rn = std::min(rest[fi], 0.0);
      const double gP = G[fi] * aD[fi] * std::max(ps[P].slope, 0.0), gN = G[fi] * aD[fi] * std::max(ps[N].slope, 0.0);
      // all four entries every time (fixed pattern)
      as.add(P, P, rp + gP);
      as.add(P, N, rn - gN);
      as.add(N, N, -rn + gN);
      as.add(N, P, -rp - gP);
    }
    as.finish();
    const Eigen::SparseMatrix<double>& M = as.matrix();
    if (!lu.factorize(M)) return false;
    const Eigen::VectorXd a_new = lu.solve(rhs);
    if (a_new.size() != rhs.size()) return false;
    double lambda = 1.0, step = 0.0;
    for (int c = 0; c < n; ++c) {
      if (a_new[c] > a_lim && a_new[c] > a[c]) lambda = std::min(lambda, (a_lim - a[c]) / (a_new[c] - a[c]));
      step = std::max(step, std::abs(a_new[c] - a[c]));
    }
    lambda = std::max(lambda, 0.0);
    a += lambda * (a_new - a);
    if (step < 1e-2 * scene_.numerics.nonlinear_tol * amax) break;
  }
  for (int c = 0; c < n; ++c) ps[c] = solids_pressure_at(c, a[c]);
  for (int fi = 0; fi < nf; ++fi) {
    const Face& fc = mesh_.face(fi);
    if (fc.neighbour < 0) continue;
    // the solids velocity flux with the implicit solids pressure at the new alpha
    phi_s_[fi] = rest0[fi] - G[fi] * (ps[fc.neighbour].value - ps[fc.owner].value);
  }
  for (int c = 0; c < n; ++c) {
    cell_[c].p_s = ps[c].value;
    cell_[c].c_s = ps[c].slope;
    f_.alpha_s[c] = a[c];
  }
  times_.alpha += now_s() - t0;
  return true;
}

// Over 120 lines: the outer iteration of one segregated step in solution order; it is split when the step is rebuilt on the coupled residual (solver/coupled/).
StepReport TwoFluidSolver::advance(double dt) {
  StepReport rep;
  const FlowField old = f_;
  const std::vector<double> old_phi_s = phi_s_, old_phi_g = phi_g_;
  const int n = mesh_.num_cells(), nf = mesh_.num_faces();
  const auto& num = scene_.numerics;
  const double u_ref = std::max(std::abs(wall_speed()), 1e-2);
  auto restore = [&] {
    f_ = old;
    phi_s_ = old_phi_s;
    phi_g_ = old_phi_g;
  };
  std::vector<Eigen::Vector2d> HbyA_s, HbyA_g;
  std::vector<double> A_s, A_g, Dsp(nf, 0.0), Dgp(nf, 0.0), Dsps(nf, 0.0), phi0_s(nf, 0.0), phi0_g(nf, 0.0);
  std::vector<double> hs(nf, 0.0), hg(nf, 0.0), Fs, Fg;
  double first_change = 0.0;
  const double v_old = solids_volume();
  for (int it = 1; it <= num.max_nonlinear_iterations; ++it) {
    const Eigen::VectorXd a_prev = f_.alpha_s, ux_prev = f_.us_x, uy_prev = f_.us_y;
    const Eigen::VectorXd gx_prev = f_.ug_x, gy_prev = f_.ug_y, p_prev = f_.p;
    const std::vector<double> phis_prev = phi_s_, phig_prev = phi_g_;
    double t0 = now_s();
    update_closures(/*update_theta=*/it == 1);
    times_.closures += now_s() - t0;
    predict_momentum(true, dt, old, HbyA_s, A_s);
    if (!HbyA_s.empty()) predict_momentum(false, dt, old, HbyA_g, A_g);
    if (HbyA_s.empty() || HbyA_g.empty()) {
      rep.ok = false;
      rep.reason = "t = " + std::to_string(time_) + " s: the " + (HbyA_s.empty() ? "solids" : "gas") +
                   " momentum matrix is singular (outer iteration " + std::to_string(it) + ")";
      restore();
      return rep;
    }
    // Momentum interpolation of the face fluxes: interp(HbyA).n + rAU_f F_f per phase, the drag
    // partner lagged (in HbyA). (Partial elimination of the drag on the faces, the 2x2 solve of
    // both phases' balances, was tried: it let the dilute wall cells run away within 0.4 s at
    // dt = 1e-3 s; to be revisited for large pseudo-time steps.)
    face_forces(true, Fs);
    face_forces(false, Fg);
    for (int fi = 0; fi < nf; ++fi) {
      const Face& fc = mesh_.face(fi);
      const int P = fc.owner, N = fc.neighbour;
      if (N < 0) {
        hs[fi] = hg[fi] = phi0_s[fi] = phi0_g[fi] = Dsp[fi] = Dgp[fi] = Dsps[fi] = 0.0;
        continue;
      }
      const double w = fc.weight, A = fc.length;
      const double rs = 1.0 / (w * A_s[P] + (1 - w) * A_s[N]);
      const double rg = 1.0 / (w * A_g[P] + (1 - w) * A_g[N]);
      hs[fi] = (w * HbyA_s[P] + (1 - w) * HbyA_s[N]).dot(fc.normal) * A;
      hg[fi] = (w * HbyA_g[P] + (1 - w) * HbyA_g[N]).dot(fc.normal) * A;
      const double dpdn = (f_.p[N] - f_.p[P]) / fc.dist;
      const double a_s = alpha_face_[fi], a_g = 1.0 - a_s;
      // F without its pressure part
      phi0_s[fi] = hs[fi] + rs * (Fs[fi] + a_s * dpdn) * A;
      phi0_g[fi] = hg[fi] + rg * (Fg[fi] + a_g * dpdn) * A;
      Dsp[fi] = rs * a_s;  // d U_s / d(-dp/dn)
      Dgp[fi] = rg * a_g;  // d U_g / d(-dp/dn)
      Dsps[fi] = rs;       // d U_s / d(-dp_s/dn)
    }
    solve_pressure(phi0_s, phi0_g, Dsp, Dgp);
    if (!solve_alpha(dt, old, Dsps)) {
      rep.ok = false;
      rep.reason = "t = " + std::to_string(time_) + " s: the solids continuity matrix is singular (outer iteration " +
                   std::to_string(it) + ")";
      restore();
      return rep;
    }
    // cell velocities from the face fluxes: u = HbyA + reconstruct((phi - phiHbyA) / A)
    {
      std::vector<double> vs(nf, 0.0), vg(nf, 0.0);
      for (int fi = 0; fi < nf; ++fi) {
        const Face& fc = mesh_.face(fi);
        if (fc.neighbour < 0) {
          // impermeable wall: the wall's normal reaction cancels HbyA's normal component there
          // (the zero wall flux, as OpenFOAM's fixedFluxPressure condition does); a zero increment
          // left the wall ring with half the centripetal/normal support and a radial drift
          vs[fi] = -HbyA_s[fc.owner].dot(fc.normal);
          vg[fi] = -HbyA_g[fc.owner].dot(fc.normal);
          continue;
        }
        vs[fi] = (phi_s_[fi] - hs[fi]) / fc.length;
        vg[fi] = (phi_g_[fi] - hg[fi]) / fc.length;
      }
      const auto Rs = reconstruct(vs), Rg = reconstruct(vg);
      for (int c = 0; c < n; ++c) {
        f_.us_x[c] = HbyA_s[c].x() + Rs[c].x();
        f_.us_y[c] = HbyA_s[c].y() + Rs[c].y();
        f_.ug_x[c] = HbyA_g[c].x() + Rg[c].x();
        f_.ug_y[c] = HbyA_g[c].y() + Rg[c].y();
      }
      if (num.regularisation.massless_solids_follow_neighbours)
        drumcal::massless_solids_follow_neighbours(mesh_, num.regularisation.alpha_momentum_floor, f_);
    }
    const double omega = num.relaxation;
    if (it > 1 && omega < 1.0) {
      // Under-relaxation of the outer iterations (numerics.relaxation): a convex combination of
      // two iterates that both conserve the solids volume and are non-negative is both; it damps
      // the period-2 oscillation of the outer iterations seen in surface cells at 5 mm.
      auto blend = [omega](Eigen::VectorXd& x, const Eigen::VectorXd& x0) { x = x0 + omega * (x - x0); };
      blend(f_.alpha_s, a_prev);
      blend(f_.us_x, ux_prev);
      blend(f_.us_y, uy_prev);
      blend(f_.ug_x, gx_prev);
      blend(f_.ug_y, gy_prev);
      blend(f_.p, p_prev);
      for (int fi = 0; fi < nf; ++fi) {
        phi_s_[fi] = phis_prev[fi] + omega * (phi_s_[fi] - phis_prev[fi]);
        phi_g_[fi] = phig_prev[fi] + omega * (phi_g_[fi] - phig_prev[fi]);
      }
      for (int c = 0; c < n; ++c) cell_[c].p_s = solids_pressure_at(c, f_.alpha_s[c]).value;
    }
    if (theta_form_ == GranularTemperatureForm::kTransport) {
      const double t4 = now_s();
      solve_theta_transport(dt, old);
      times_.theta += now_s() - t4;
    }
    ++times_.iterations;
    rep.iterations = it;
    double da = 0.0, du = 0.0;
    int worst = 0, worst_u = 0;
    for (int c = 0; c < n; ++c) {
      const double d = std::abs(f_.alpha_s[c] - a_prev[c]);
      if (d > da) {
        da = d;
        worst = c;
      }
      // velocity change weighted by the solids fraction: massless solids in the freeboard do
      // not decide convergence
      const double wa = std::min(1.0, std::max(f_.alpha_s[c], 0.0) / (0.5 * scene_.particles.alpha_max));
      const double duc = std::max(wa * std::abs(f_.us_x[c] - ux_prev[c]), wa * std::abs(f_.us_y[c] - uy_prev[c]));
      if (duc > du) {
        du = duc;
        worst_u = c;
      }
    }
    rep.change = std::max(da / scene_.particles.alpha_max, du / u_ref);
    const bool alpha_worse = da / scene_.particles.alpha_max >= du / u_ref;
    rep.worst_cell = alpha_worse ? worst : worst_u;
    rep.worst_quantity = alpha_worse ? "alpha_s" : "u_s";
    rep.worst_x = mesh_.centroid(rep.worst_cell).x();
    rep.worst_y = mesh_.centroid(rep.worst_cell).y();
    if (it == 1) first_change = rep.change;
    static const bool debug_iterations = std::getenv("DRUMCAL_DEBUG_ITER") != nullptr;
    if (debug_iterations) {
      int cu = 0, cg = 0;
      const double us = std::sqrt((f_.us_x.array().square() + f_.us_y.array().square()).maxCoeff(&cu));
      const double ug = std::sqrt((f_.ug_x.array().square() + f_.ug_y.array().square()).maxCoeff(&cg));
      std::fprintf(stderr, "  t %.4f it %d da %.3e du %.3e worst %d (ring %d) amax %.5f |us|max %.3e at %d (ring %d, alpha %.3g) |ug|max %.3e at %d (ring %d) pmax %.3e\n",
                   time_, it, da, du, worst, mesh_.ring_of(worst), f_.alpha_s.maxCoeff(), us, cu, mesh_.ring_of(cu),
                   f_.alpha_s[cu], ug, cg, mesh_.ring_of(cg), f_.p.cwiseAbs().maxCoeff());
      const Cell& k = cell_[cu];
      std::fprintf(stderr, "     at %d: theta %.3e p_s %.3e c_s %.3e mu %.3e K %.3e | max theta %.3e\n", cu, k.theta, k.p_s,
                   k.c_s, k.mu, k.K, f_.theta.maxCoeff());
    }
    std::string bad = check_field(f_);
    if (bad.empty()) {
      // Conservation check: the alpha matrix conserves sum alpha V exactly in exact arithmetic;
      // when dp_s/dalpha is astronomically large (e.g. plastic_exponent = 100) round-off breaks it.
      const double v_new = solids_volume();
      if (std::abs(v_new - v_old) > 1e-10 * v_old) {
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "t = %.6g s: the solids volume changed by %.3g (relative) in one step: the alpha system is too "
                      "ill-conditioned (largest dp_s/dalpha %.3g Pa, cell %d)",
                      time_, (v_new - v_old) / v_old, cell_[worst].c_s, worst);
        bad = buf;
      }
    }
    if (!bad.empty()) {
      rep.ok = false;
      rep.reason = bad + " (outer iteration " + std::to_string(it) + ")";
      restore();
      return rep;
    }
    if (rep.change < num.nonlinear_tol) {
      rep.converged = true;
      break;
    }
    if (rep.change > 1e3 || (it > 2 && rep.change > std::max(1.0, 10.0 * first_change))) {
      // the outer iterations diverge: reject, the caller halves dt
      restore();
      return rep;
    }
  }
  for (int c = 0; c < n; ++c) f_.p_s[c] = cell_[c].p_s;
  time_ += dt;
  return rep;
}

}  // namespace drumcal
