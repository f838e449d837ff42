#pragma once
/// \file two_fluid_solver.hpp
/// The study's 2-D two-fluid KTGF model (Eqs. 1-18) on the drum grid, advanced by implicit
/// (backward Euler) steps. Gas and solids share the pressure p (Eqs. 4-5).
///
/// Discretisation (finite volumes, collocated, orthogonal polar grid, drum_mesh.hpp) and the
/// step, a segregated pressure-based scheme in the form of OpenFOAM's twoPhaseEulerFoam
/// (implicit phase pressure, face-based forces) with outer correctors:
///  1. closures at the current iterate (Theta lagged by one step in the algebraic form);
///  2. momentum predictor per phase, one sparse system for both velocity components (the wall
///     and the normal-stress terms couple them): inertia, implicit own-phase drag K u_k with the
///     other phase's velocity lagged, implicit first-order upwind convection (or linear upwind by
///     deferred correction, numerics.convection_scheme), implicit viscous and
///     frictional stress (normal-gradient part; tangential parts of the transpose/bulk terms
///     lagged), the wall condition linearised implicitly, and the pressure, solids-pressure and
///     gravity forces as face forces reconstructed to the cells;
///  3. momentum interpolation: face fluxes interp(HbyA).n + rAU_f F_f with the face forces
///     F_f = -alpha_f dp/dn - dp_s/dn + alpha_f rho g.n computed on the face (a bed at rest is
///     then in exact discrete equilibrium) and rAU_f = 1 / interp(A) (the bed side of a surface
///     face dominates; interpolating rAU itself would give a massless freeboard cell's huge
///     response to the bed's pressure jump);
///  4. pressure: mixture continuity sum_f (alpha_s,f U_s,f + alpha_g,f U_g,f) A_f = 0, a symmetric
///     positive Laplacian (SimplicialLDLT), pinned to 0 in the centre cell;
///  5. solids continuity with the solids pressure implicit: p_s^{new} = p_s + c_s d(alpha), so the
///     face flux gains -rAU_f c_s,f d(alpha)/dn, a diffusion of alpha; the rest of the flux is
///     advected with implicit first-order upwind alpha. The matrix is an M-matrix whose columns
///     sum to V/dt: alpha_s >= 0 and the solids volume is conserved to round-off;
///  6. cell velocities from the face fluxes (fvc::reconstruct), Theta transport if selected.
/// The outer correctors repeat 1-6 until the relative change is below numerics.nonlinear_tol or
/// numerics.max_nonlinear_iterations is reached (the step is kept, as in PIMPLE, unless the
/// iterates grow or a field leaves its bounds: then it is rejected and the caller halves dt).
///
/// Why Eigen's sparse direct solvers and not a SUNDIALS integrator for the step: the segregated
/// systems are small (2n and n unknowns) and a direct factorisation costs well under a
/// millisecond at the study's grid; SUNDIALS KINSOL serves the steady mode (issue 4).
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Sparse>

#include "boundary/wall_model.hpp"
#include "closures/ktgf.hpp"
#include "closures/drag.hpp"
#include "closures/frictional_viscosity.hpp"
#include "core/flow_field.hpp"
#include "boundary/wall_normal_stress.hpp"
#include "mesh/drum_mesh.hpp"
#include "scene/choices.hpp"
#include "scene/scene.hpp"

namespace drumcal {

struct StepReport {
  bool ok = true;
  std::string reason;    ///< why the step failed: time, cell, quantity
  int iterations = 0;    ///< outer corrector iterations used
  double change = 0.0;   ///< last relative change
  int worst_cell = -1;   ///< cell of the largest change of the last iteration
  std::string worst_quantity;  ///< "alpha_s" or "u_s" (which change was the larger, relatively)
  double worst_x = 0.0, worst_y = 0.0;  ///< centroid of worst_cell [m]
  bool converged = false;
};

/// numerics.regularisation.massless_solids_follow_neighbours: every cell with alpha_s below
/// `floor` takes the mean solids velocity of its face neighbours at or above it, or the gas
/// velocity when none is (MFiX's dilute cells, source_u_s.f). Neighbours are read before any
/// cell is changed, so the result does not depend on the cell order. Cells with mass are untouched.
void massless_solids_follow_neighbours(const DrumMesh& mesh, double floor, FlowField& f);

/// Time spent per phase [s], accumulated over the run (for the benchmark).
struct PhaseTimes {
  double closures = 0, assembly = 0, factorisation = 0, solve = 0, theta = 0;
  double momentum = 0, pressure = 0, alpha = 0;  ///< wall time of each sub-step (assembly + solve)
  long iterations = 0;
};

class TwoFluidSolver {
 public:
  explicit TwoFluidSolver(const Scene& scene);
  ~TwoFluidSolver();
  TwoFluidSolver(TwoFluidSolver&&) noexcept;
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
  /// Face phase fluxes U_f.n A_f [m2/s] (owner -> neighbour): with the cell fields, the state the
  /// next step starts from (the steady solver's map x -> G(x) carries them).
  const std::vector<double>& solids_flux() const { return phi_s_; }
  const std::vector<double>& gas_flux() const { return phi_g_; }
  void set_fluxes(const std::vector<double>& solids, const std::vector<double>& gas) {
    phi_s_ = solids;
    phi_g_ = gas;
  }
  double wall_speed() const { return scene_.operation.omega() * mesh_.radius(); }
  /// Strength beta of the stabilisation of the lagged stress parts (see predict_momentum).
  void set_stress_stabilisation(double beta) { num_stab_ = beta; }
  /// Brinkman penalisation: an implicit momentum sink -beta_c u per unit volume in cell c for both
  /// phases [kg m-3 s-1]; empty (the default) adds nothing. A large beta holds a region at rest, an
  /// immersed body at rest such as the inner cylinder of the Couette verification test.
  void set_momentum_sink(std::vector<double> beta) {
    if (!beta.empty() && beta.size() != static_cast<size_t>(mesh_.num_cells()))
      throw std::invalid_argument("set_momentum_sink: " + std::to_string(beta.size()) + " values for " +
                                  std::to_string(mesh_.num_cells()) + " cells");
    sink_ = std::move(beta);
  }

 private:
  struct Cell {
    double g0, dg0, p_s, c_s, p_kin, p_fr, mu, mu_kc, lam, K, theta;
  };
  /// update_theta: recompute the algebraic Theta (once per step: it is lagged by one step so that
  /// the Theta -> p_s -> velocity -> strain feedback cannot run away within the outer iterations).
  void compute_closures(bool update_theta);
  /// Velocity gradients of the current field, the closures, then the face alpha_s.
  void update_closures(bool update_theta);
  /// The wall model at a wall face for the current field; slip = solids slip along the tangent.
  WallResponse wall_response(const Face& fc, double& slip) const;
  /// Solids slip at the wall face minus the slip at the wall cell's centre (tangential, m/s).
  double wall_slip_offset(const Face& fc) const;
  /// Momentum predictor of one phase (solids = true) for both components; returns HbyA and
  /// the per-unit-volume diagonal A (so rAU = 1/A) per cell.
  void predict_momentum(bool solids, double dt, const FlowField& old, std::vector<Eigen::Vector2d>& HbyA,
                        std::vector<double>& Adiag);
  /// Face forces per unit volume along the face normal (interior faces; 0 at the wall).
  void face_forces(bool solids, std::vector<double>& F) const;
  /// Cell vectors whose face-normal components fit v_f (least squares over the cell's faces).
  std::vector<Eigen::Vector2d> reconstruct(const std::vector<double>& v) const;
  void solve_pressure(const std::vector<double>& phi0_s, const std::vector<double>& phi0_g,
                      const std::vector<double>& Dsp, const std::vector<double>& Dgp);
  /// Granular pressure, Eq. (17) + the plastic packing pressure (ktgf::plastic_pressure), and
  /// its slope d/dalpha at fixed theta; g0 = the regularised Eq. (18) at a. [Pa]
  ktgf::ValueSlope granular_pressure(double a, const ktgf::ValueSlope& g0, double theta) const;
  /// p_s and dp_s/dalpha of cell c at alpha, with the cell's current Theta.
  ktgf::ValueSlope solids_pressure_at(int c, double alpha) const;
  bool solve_alpha(double dt, const FlowField& old, const std::vector<double>& Dsps);
  void solve_theta_transport(double dt, const FlowField& old);
  void gradients(const Eigen::VectorXd& q, std::vector<Eigen::Vector2d>& g, int kind) const;
  Eigen::Vector2d wall_velocity(const Eigen::Vector2d& x) const;
  std::string check_field(const FlowField& f) const;

  Scene scene_;
  DrumMesh mesh_;
  double num_stab_ = 0.0;  ///< numerics.stress_stabilisation (or steady_stress_stabilisation in the steady map)
  std::vector<double> sink_;  ///< Brinkman penalisation per cell [kg m-3 s-1] (set_momentum_sink); empty: none
  FlowField f_;
  double time_ = 0.0;
  std::unique_ptr<FrictionalViscosity> friction_;
  std::unique_ptr<WallModel> wall_;
  std::unique_ptr<DragModel> drag_;
  // The scene's named choices, resolved once at construction (the step compares no names).
  GranularTemperatureForm theta_form_ = GranularTemperatureForm::kAlgebraic;
  ConvectionScheme convection_ = ConvectionScheme::kUpwind;
  bool solids_no_slip_ = false;  ///< wall.solids imposes no slip
  NormalStressSource wall_n_f_ = NormalStressSource::kGranularPressure;  ///< N_f of Eq. 26
  std::vector<Cell> cell_;
  std::vector<Eigen::Vector2d> grad_usx_, grad_usy_, grad_ugx_, grad_ugy_;
  std::vector<Eigen::Vector2d> lgrad_usx_, lgrad_usy_;  ///< Barth-Jespersen limited solids velocity gradients
  struct LinearSolvers;
  std::unique_ptr<LinearSolvers> ls_;
  PhaseTimes times_;
  std::vector<double> phi_s_, phi_g_;   ///< face phase velocity fluxes U_f.n A_f [m2/s] (owner -> neighbour)
  std::vector<double> alpha_face_;      ///< face alpha_s of the mixture continuity (linear interpolation)
  std::vector<Eigen::Matrix2d> recon_;  ///< per cell (sum_f n n^T A_f)^-1 for reconstruct()
};

}  // namespace drumcal
