#pragma once
/// \file two_fluid_solver.hpp
/// The study's 2-D two-fluid KTGF model (Eqs. 1-18) on the drum grid, advanced by implicit
/// (backward Euler) steps. Gas and solids share the pressure p (Eqs. 4-5).
///
/// Discretisation (finite volumes, collocated, orthogonal polar grid, drum_mesh.hpp):
///  - unknowns per cell: alpha_s, u_s (x, y), u_g (x, y), p, and Theta (transport form);
///  - each Picard iteration solves ONE coupled sparse linear system for (alpha_s, u_s, u_g, p)
///    with Eigen's SparseLU, with closures (viscosities, drag K_sg, dp_s/dalpha, Theta) frozen
///    at the previous iterate. Everything stiff is implicit in that system: viscous and
///    frictional stresses (normal-gradient part), drag coupling (both phases in one system, no
///    partial elimination needed), gravity, pressure, and the solids-pressure response
///    p_s(alpha) ~ p_s* + dp_s/dalpha (alpha - alpha*), which enters the momentum equations and,
///    through Rhie-Chow momentum interpolation of the face fluxes, the solids continuity as an
///    implicit diffusion of alpha with coefficient D_s dp_s/dalpha (the "solids-pressure
///    correction" of established codes). The transpose and bulk-viscosity parts of the stress
///    are lagged (deferred correction).
///  - face volume fluxes F = alpha_up U (solids) and (1 - alpha)_up U_g (gas), first-order upwind,
///    Newton-linearised in the product; every face flux appears with opposite signs in its two
///    cells and the wall is impermeable, so the solids volume is conserved to round-off by the
///    linear solve itself (no clipping, no correction step).
///  - Theta: algebraic (local equilibrium, ktgf::theta_algebraic) or transport (Eq. 13, its own
///    linear system per iteration with the dissipation linearised implicitly).
///  - mixture continuity sum_f (F_s + F_g) = 0; the pressure is pinned to 0 in the centre cell
///    (the rows sum to zero identically, so one is redundant and the pin is exact).
///
/// Why Eigen SparseLU and not a SUNDIALS integrator here: each step is a large-step implicit
/// solve whose Jacobian structure we own; a direct factorisation of the coupled system (4-20k
/// unknowns) is robust for the drag/viscous/packing stiffness and costs milliseconds. SUNDIALS
/// KINSOL serves the steady mode (issue 4), where Newton-Krylov on the same residual pays.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Sparse>

#include "boundary/wall_model.hpp"
#include "closures/drag.hpp"
#include "closures/frictional_viscosity.hpp"
#include "core/flow_field.hpp"
#include "mesh/drum_mesh.hpp"
#include "scene/scene.hpp"

namespace drumcal {

struct StepReport {
  bool ok = true;
  std::string reason;    ///< why the step failed: time, cell, quantity
  int iterations = 0;    ///< Picard iterations used
  double change = 0.0;   ///< last relative change
  bool converged = false;
};

/// Time spent per phase [s], accumulated over the run (for the benchmark).
struct PhaseTimes {
  double closures = 0, assembly = 0, factorisation = 0, solve = 0, theta = 0;
  long iterations = 0;
};

class TwoFluidSolver {
 public:
  explicit TwoFluidSolver(const Scene& scene);
  /// As above on an explicitly given mesh (verification tests).
  TwoFluidSolver(const Scene& scene, DrumMesh mesh);

  const DrumMesh& mesh() const { return mesh_; }
  const Scene& scene() const { return scene_; }
  FlowField& field() { return f_; }
  const FlowField& field() const { return f_; }
  double time() const { return time_; }
  void set_time(double t) { time_ = t; }

  /// Flat bed at particles.alpha_init filling drum.fill_fraction of the cross-section, at rest.
  void initialise_flat_bed();
  /// Flat bed at rest in equilibrium with its weight (same solids mass as initialise_flat_bed).
  void initialise_lithostatic_bed();
  /// Sets velocities to rigid rotation omega x r (both phases).
  void set_rigid_rotation();

  /// One backward-Euler step of size dt from the current field. On failure the field is left
  /// as it was before the step.
  StepReport advance(double dt);

  /// Total solids volume per unit depth, sum alpha_s V [m2].
  double solids_volume() const;
  /// Closures at the current field (p_s, mu_s, Theta for the algebraic form) without a step.
  void refresh_closures();
  const PhaseTimes& phase_times() const { return times_; }
  double wall_speed() const { return scene_.operation.omega() * mesh_.radius(); }

 private:
  /// A linear form sum_k coef_k x[col_k] + c over the coupled unknowns (a face flux).
  struct LinForm {
    int n = 0;
    int col[12];
    double coef[12];
    double c = 0.0;
    void add(int column, double value) {
      col[n] = column;
      coef[n] = value;
      ++n;
    }
    double eval(const Eigen::VectorXd& x) const {
      double s = c;
      for (int k = 0; k < n; ++k) s += coef[k] * x[col[k]];
      return s;
    }
  };
  struct Cell {
    double g0, dg0, p_s, c_s, p_kin, p_fr, mu, mu_kc, lam, K, theta, a_s, a_g;
  };
  /// update_theta: recompute the algebraic Theta (once per step: it is lagged by one step so that
  /// the Theta -> p_s -> velocity -> strain feedback cannot run away within the Picard iterations).
  void compute_closures(double dt, bool update_theta);
  /// Gradients of the current field, closures, then the solids-pressure gradient.
  void update_closures(double dt, bool update_theta);
  /// The wall model at a wall face for the current field; slip = solids slip along the tangent.
  WallResponse wall_response(const Face& fc, double& slip) const;
  void assemble(double dt, const FlowField& old, std::vector<Eigen::Triplet<double>>& T,
                Eigen::VectorXd& b);
  void solve_theta_transport(double dt, const FlowField& old);
  void gradients(const Eigen::VectorXd& q, std::vector<Eigen::Vector2d>& g, int kind) const;
  void solids_pressure_gradient();
  void resolve_alpha(double dt, const FlowField& old, const Eigen::VectorXd& x);
  Eigen::Vector2d wall_velocity(const Eigen::Vector2d& x) const;
  std::string check_field(const FlowField& f) const;

  Scene scene_;
  DrumMesh mesh_;
  FlowField f_;
  double time_ = 0.0;
  std::unique_ptr<FrictionalViscosity> friction_;
  std::unique_ptr<WallModel> wall_;
  std::unique_ptr<DragModel> drag_;
  std::vector<Cell> cell_;
  std::vector<Eigen::Vector2d> grad_p_, grad_ps_, grad_usx_, grad_usy_, grad_ugx_, grad_ugy_;
  Eigen::SparseMatrix<double> A_;
  Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::AMDOrdering<int>> lu_;
  bool pattern_ready_ = false;
  PhaseTimes times_;
  std::vector<LinForm> face_Us_;  ///< solids face velocity flux forms of the last assembly
};

}  // namespace drumcal
