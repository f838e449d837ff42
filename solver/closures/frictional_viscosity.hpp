#pragma once
/// \file frictional_viscosity.hpp
/// Frictional viscosity family (models.friction.model), study section 2.3.
///
///   none             mu_fr = 0, p_fr = 0                              (a real model, not a null)
///   schaeffer        mu_fr = p_s sin(beta) / (2 sqrt(I2D))            Eq. (19), alpha_s > alpha_min
///   johnson_jackson  p_fr = Fr (alpha-alpha_min)^n / (alpha_max-alpha)^p     Eq. (23)
///                    mu_fr = p_fr sin(beta) / (2 sqrt(I2D))           Eq. (24)
///   proposed         mu_fr = k(alpha_s) p_s                           Eq. (25)
///                    k = k_lo for alpha_s < alpha_split, k_hi above (two branches, study 3.1),
///                    or a tanh blend of half-width blend_width when blend_width > 0.
///
/// p_s is the KTGF granular pressure of Eq. (17) in every model (physics notes, section 3).
/// Schaeffer and Johnson-Jackson act only above the frictional onset alpha_min (study, after
/// Eq. 20); the proposed model acts at every alpha_s ("frictional viscosity of solid phase should
/// always exist", study 3.1).
///
/// Regularisations (numerics.regularisation): I2D is floored at i2d_floor_s2 in Eqs. 19 and 24,
/// mu_fr is capped at mu_fr_max_pas in every model, and the divergent denominator of Eq. 23 is
/// continued linearly above g0_alpha_ratio * alpha_max (the same packing ratio as g0).
#include <memory>
#include <string>
#include <vector>

#include "scene/scene.hpp"

namespace drumcal {

/// Second invariant of the deviator of the 2-D planar strain rate D (D_zz = 0) [s-2]:
/// I2D = 1/6 [(Dxx-Dyy)^2 + Dyy^2 + Dxx^2] + Dxy^2 (Fluent's definition).
double i2d_planar(double Dxx, double Dyy, double Dxy);

struct FrictionalInput {
  double alpha_s;  ///< solids fraction [-]
  double p_s;      ///< KTGF granular pressure, Eq. (17) [Pa]
  double i2d;      ///< second invariant of the strain-rate deviator [s-2]
};

struct FrictionalStress {
  double mu_fr = 0.0;         ///< frictional viscosity [Pa s]
  double p_fr = 0.0;          ///< frictional pressure added to p_s [Pa] (Eq. 21)
  double dp_fr_dalpha = 0.0;  ///< d p_fr / d alpha_s [Pa]
};

class FrictionalViscosity {
 public:
  virtual ~FrictionalViscosity() = default;
  virtual FrictionalStress evaluate(const FrictionalInput& in) const = 0;
  virtual std::string name() const = 0;
  /// Whether the model adds a frictional pressure p_fr (only johnson_jackson).
  virtual bool has_frictional_pressure() const { return false; }
};

/// Model constants, in SI, read from the scene at the door.
struct FrictionalParameters {
  double alpha_max;
  FrictionSpec spec;
  RegularisationSpec reg;
};

/// Factory (one small registry, every model listed explicitly).
std::unique_ptr<FrictionalViscosity> make_frictional_viscosity(const std::string& name,
                                                               const FrictionalParameters& p);
std::vector<std::string> frictional_viscosity_names();

/// The proposed model's two-branch coefficient k(alpha_s) [s] (Eq. 25, study 3.1).
double proposed_k(double alpha_s, double k_lo, double k_hi, double alpha_split, double blend_width);

/// Johnson-Jackson frictional pressure, Eq. (23), with the packing regularisation; returns
/// value and d/dalpha. Zero below alpha_min.
struct PfrValue {
  double p_fr;
  double dp_fr_dalpha;
};
PfrValue johnson_jackson_p_fr(double alpha_s, double alpha_min, double alpha_max, double fr_pa,
                              double n, double p, double packing_ratio);

/// Coulomb-type frictional viscosity of Eqs. (19) and (24): p sin(beta) / (2 sqrt(max(I2D,floor))),
/// capped at mu_max.
double coulomb_frictional_viscosity(double p, double sin_beta, double i2d, double i2d_floor,
                                    double mu_max);

}  // namespace drumcal
