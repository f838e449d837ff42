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
///   mu_i             mu_fr = mu(I) p_s / (alpha_s |gamma_dot|)        Jop, Forterre & Pouliquen,
///                    mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I)      Nature 441 (2006)
///                    I = |gamma_dot| d_s / sqrt(p_s / rho_s),  |gamma_dot| = 2 sqrt(I2D)
///                    below I_1^N the Barker & Gray (J. Fluid Mech. 828, 2017) partial
///                    regularisation mu(I) = sqrt(alpha_BG / ln(A_- / I)) (see mu_i_barker_gray).
///
/// mu_i's 1/alpha_s: the solids stress of Eq. (7) is alpha_s mu_s [grad v + grad v^T], so in simple
/// shear the frictional shear stress is alpha_s mu_fr |gamma_dot|. Dividing by alpha_s makes it
/// mu(I) p_s, the rheology's own law tau = mu(I) P (Jop et al. 2006). Its pressure is p_s,
/// the granular pressure the proposed model uses (Eq. 17 plus the plastic packing pressure), and it
/// acts at every alpha_s like the proposed model.
/// |gamma_dot| = 2 sqrt(I2D) is sqrt(2 D':D') (I2D = D':D'/2, the deviator's second invariant), the
/// shear rate du/dy of a simple shear u = (du/dy) y, and Jop's |gamma_dot| = sqrt(gamma_ij gamma_ij / 2)
/// with gamma_ij = 2 D_ij.
///
/// p_s is the KTGF granular pressure of Eq. (17) in every model (physics notes, section 3).
/// Schaeffer and Johnson-Jackson act only above the frictional onset alpha_min (study, after
/// Eq. 20); the proposed model acts at every alpha_s ("frictional viscosity of solid phase should
/// always exist", study 3.1).
///
/// Regularisations (numerics.regularisation): I2D is floored at i2d_floor_s2 in Eqs. 19 and 24,
/// mu_fr is capped at mu_fr_max_pas in every model, and the divergent denominator of Eq. 23 is
/// continued linearly above g0_alpha_ratio * alpha_max (the same packing ratio as g0). mu_i uses
/// the same i2d_floor_s2 in a smooth form, |gamma_dot| = 2 sqrt(I2D + i2d_floor_s2) (differentiable
/// at I2D = 0, for Newton), and, with mu_i_barker_gray, the Barker-Gray form below I_1^N.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/registry.hpp"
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
  double d_s = 3e-3;       ///< particles.diameter_m (mu_i's inertial number)
  double rho_s = 2500.0;   ///< particles.density_kgm3 (mu_i's inertial number)
  /// Width w of the cap of mu_fr at mu_fr_max_pas (closures/smooth_bounds.hpp smooth_cap):
  /// 0 = the sharp min (the segregated step); the coupled step sets coupled_cap_width.
  double mu_cap_width = 0.0;
};

/// Factory: frictional_viscosities() (every model listed explicitly).
std::unique_ptr<FrictionalViscosity> make_frictional_viscosity(const std::string& name,
                                                               const FrictionalParameters& p);
std::vector<std::string> frictional_viscosity_names();
using FrictionalViscosityMaker =
    std::function<std::unique_ptr<FrictionalViscosity>(const FrictionalParameters&)>;
/// Every frictional viscosity model, by name and alias.
const Registry<FrictionalViscosityMaker>& frictional_viscosities();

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
/// capped at mu_max (smooth_cap of width cap_width; 0 = the sharp min).
double coulomb_frictional_viscosity(double p, double sin_beta, double i2d, double i2d_floor,
                                    double mu_max, double cap_width = 0.0);

// ---- mu(I) rheology (models.friction.model = "mu_i") -------------------------------------------

/// Shear rate |gamma_dot| = 2 sqrt(I2D + i2d_floor) [s-1]: the simple-shear rate du/dy for
/// i2d_floor = 0, smooth (and > 0) at I2D = 0 for i2d_floor > 0
/// (numerics.regularisation.i2d_floor_s2).
double mu_i_shear_rate(double i2d, double i2d_floor);

/// Inertial number I = |gamma_dot| d_s / sqrt(p / rho_s) (GDR MiDi 2004; Jop et al. 2006) [-];
/// +inf for p <= 0 and |gamma_dot| > 0.
double inertial_number(double shear_rate, double d_s, double p, double rho_s);

struct MuIValue {
  double mu;      ///< friction coefficient mu(I) [-]
  double dmu_dI;  ///< d mu / d I [-]
};

/// Jop, Forterre & Pouliquen (2006): mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I), with
/// its derivative (mu_2 - mu_s) I_0 / (I_0 + I)^2. mu(0) = mu_s, mu(inf) = mu_2.
MuIValue mu_i_jop(double I, double mu_s, double mu_2, double I_0);

/// The two-dimensional well-posedness function of a mu(I) curve (Barker et al., J. Fluid Mech.
/// 779, 2015; Barker & Gray 2017): C = 4 nu^2 - 4 nu + mu^2 (1 - nu/2)^2 with
/// nu = I mu'(I) / mu(I). The incompressible mu(I) equations are well posed where C < 0.
double mu_i_well_posedness(double mu, double nu);

/// The junction of the Barker-Gray partial regularisation: I_1^N, the smallest inertial number
/// above which Jop's curve is well posed (C changes sign from > 0 to < 0), and
/// A_- = I_1^N exp(alpha_BG / mu(I_1^N)^2), which makes the low-I branch meet Jop's curve there
/// (Barker & Gray 2017, section 6, with their mu_infinity term zero). Found by bisection in ln I on
/// [1e-12, I_mid], I_mid where Jop's mu is tan((atan mu_s + atan mu_2) / 2). Throws
/// std::invalid_argument when Jop's curve is ill posed at I_mid (mu_2 - mu_s too small for a
/// well-posed range).
struct BarkerGrayJunction {
  double I_1;       ///< I_1^N [-]
  double A_minus;   ///< A_- [-]
};
BarkerGrayJunction barker_gray_junction(double mu_s, double mu_2, double I_0, double alpha_bg);

/// Barker & Gray (2017) partially regularised mu(I): Jop's curve for I >= I_1^N and
/// sqrt(alpha_BG / ln(A_- / I)) below it (continuous at I_1^N; well posed there for alpha_BG < 2,
/// since on this branch nu = mu^2 / (2 alpha_BG)); tends to 0 as I -> 0, logarithmically slowly.
MuIValue mu_i_barker_gray(double I, double mu_s, double mu_2, double I_0, double alpha_bg,
                          const BarkerGrayJunction& j);

/// mu_fr of the mu(I) rheology [Pa s]: mu(I) p / (alpha_s |gamma_dot|), |gamma_dot| and I from
/// mu_i_shear_rate and inertial_number, capped at mu_max (smooth_cap of width cap_width; 0 = the
/// sharp min); 0 where alpha_s <= 0 or p <= 0. `barker_gray` null: Jop's curve; else the
/// regularised one.
double mu_i_frictional_viscosity(double alpha_s, double p, double i2d, double d_s, double rho_s,
                                 double mu_s, double mu_2, double I_0, double i2d_floor,
                                 double mu_max, const BarkerGrayJunction* barker_gray,
                                 double alpha_bg, double cap_width = 0.0);

}  // namespace drumcal
