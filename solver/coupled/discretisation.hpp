#pragma once
/// \file discretisation.hpp
/// The immutable part of the coupled step: the mesh, the models resolved once from the Scene
/// (enums and model objects, no strings in the hot path), the least-squares gradient weights and
/// the physical constants. A state vector (see residual.hpp) is all that changes between calls.
///
/// Scope of this first slice (docs/coupled-step.md): the solids phase only, unknowns alpha_s,
/// u_s,x, u_s,y per cell; the pressure that closes it is the solids pressure p_s(alpha_s, Theta)
/// (Eq. 17 + the plastic packing pressure + the frictional model's p_fr), a closure of the
/// unknowns. Theta is the algebraic (local-equilibrium) form. Not in F yet: the gas phase (u_g and
/// the shared pressure p, the drag), the transported Theta of Eq. 13.
#include <Eigen/Dense>
#include <memory>
#include <vector>

#include "boundary/wall_model.hpp"
#include "closures/frictional_viscosity.hpp"
#include "mesh/drum_mesh.hpp"
#include "scene/scene.hpp"

namespace drumcal::coupled {

enum class WallKind { NoSlip, FreeSlip, JohnsonJackson };
/// Which stress is N_f of Eq. 26 (boundary/wall_normal_stress.hpp): p_fr for the
/// johnson_jackson frictional model, the granular pressure for every other model.
enum class WallNormalStress { GranularPressure, FrictionalPressure };

/// Options a scene does not carry. Defaults are the scene's physics; tests switch terms off to
/// reach problems with known answers (Stokes flow without gravity, a held core).
struct DiscretisationOptions {
  Eigen::Vector2d gravity{0.0, -kGravity};  ///< body force per unit mass [m s-2]
  bool inertia = true;                      ///< solids momentum convection and acceleration
  /// Brinkman sink -beta u_s per cell [kg m-3 s-1] (an immersed body at rest); empty = none.
  std::vector<double> momentum_sink;
  /// Wall homotopy s in [0, 1]: the wall face's force is (1 - s) x the no-slip wall's + s x the
  /// scene's wall's. 1 (default) is the scene's wall; 0 is the no-slip wall. A continuation
  /// device (coupled::continue_in_parameter walks s from 0 to 1 from a no-slip steady state);
  /// F at s = 1 is the scene's F, so the state it ends on is the scene's steady state.
  double wall_homotopy = 1.0;
};

/// One interior neighbour in a cell's least-squares gradient: grad phi_P = sum_k w_k (phi_k - phi_P).
struct LsqTerm {
  int cell;
  Eigen::Vector2d weight;
};

class Discretisation {
 public:
  /// Resolves the scene's models. Throws InputError naming the key for a scene feature the
  /// coupled residual does not cover (models.granular_temperature.model = "transport").
  Discretisation(const Scene& scene, DrumMesh mesh, DiscretisationOptions options = {});

  const Scene& scene() const { return scene_; }
  const DrumMesh& mesh() const { return mesh_; }
  const DiscretisationOptions& options() const { return opt_; }
  int num_cells() const { return mesh_.num_cells(); }

  const FrictionalViscosity& friction() const { return *friction_; }
  const WallModel& wall() const { return *wall_; }
  WallKind wall_kind() const { return wall_kind_; }
  WallNormalStress wall_normal_stress() const { return n_f_; }
  /// Least-squares gradient weights of cell c over its interior neighbours: exact for a linear
  /// field on any stencil, so a rigid rotation has exactly zero strain rate (the Gauss gradient
  /// with interpolated face values is not, on this grid).
  const std::vector<LsqTerm>& lsq(int c) const { return lsq_[c]; }
  /// Cells whose unknowns enter cell c's residual (c itself, its neighbours and theirs).
  const std::vector<int>& stencil(int c) const { return stencil_[c]; }
  double sink(int c) const { return opt_.momentum_sink.empty() ? 0.0 : opt_.momentum_sink[c]; }
  /// Velocity of the wall (rigid rotation at the scene's omega) at x [m s-1].
  Eigen::Vector2d wall_velocity(const Eigen::Vector2d& x) const;
  /// Velocity scale U_ref = omega R + sqrt(g d_s) [m s-1] of the residual and unknown scaling.
  double velocity_scale() const { return u_ref_; }

 private:
  Scene scene_;
  DrumMesh mesh_;
  DiscretisationOptions opt_;
  std::unique_ptr<FrictionalViscosity> friction_;
  std::unique_ptr<WallModel> wall_;
  WallKind wall_kind_ = WallKind::JohnsonJackson;
  WallNormalStress n_f_ = WallNormalStress::GranularPressure;
  std::vector<std::vector<LsqTerm>> lsq_;
  std::vector<std::vector<int>> stencil_;
  double u_ref_ = 1.0;
};

}  // namespace drumcal::coupled
