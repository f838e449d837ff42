#pragma once
/// \file ktgf.hpp
/// Kinetic theory of granular flow (KTGF) closures of the reference study, as small pure
/// functions in SI units. Equation numbers are the study's (shared/reference, section 2.2).
///
/// Symbols: alpha = alpha_s [-], rho = rho_s [kg m-3], d = d_s [m], e = e_s [-],
/// theta = Theta_s [m2 s-2], g0 = radial distribution at contact [-].
/// Every function takes Theta already floored (see theta_floored); none floors silently.

namespace drumcal::ktgf {

/// A value and its derivative with respect to the named variable.
struct ValueSlope {
  double value;
  double slope;
};

/// Ogawa et al. radial distribution, Eq. (18): g0 = 1 / (1 - (alpha/alpha_max)^(1/3)).
/// Diverges at alpha_max; defined for 0 <= alpha < alpha_max.
double g0_ogawa(double alpha, double alpha_max);
/// d g0_ogawa / d alpha.
double dg0_ogawa_dalpha(double alpha, double alpha_max);

/// Regularisation `numerics.regularisation.g0_alpha_ratio` (r): Eq. (18) below
/// alpha_c = r alpha_max, continued linearly above it with matched value and slope, so g0 and
/// everything built on it are finite at and beyond alpha_max. r -> 1 recovers Eq. (18).
ValueSlope g0_ogawa_regularised(double alpha, double alpha_max, double ratio);

/// Granular temperature floor `numerics.regularisation.theta_min_m2s2`: max(theta, theta_min).
double theta_floored(double theta, double theta_min);

/// Regularisation `numerics.regularisation.theta_dilute_alpha` (a_d) and `theta_dilute_blend` (b)
/// of the algebraic Theta: dilute cells carry no fluctuation energy, Theta = theta_min for
/// alpha <= a_d, the local equilibrium theta_eq for alpha >= a_d (1 + b), and in between the
/// geometric blend ln Theta = ln theta_min + s (ln theta_eq - ln theta_min), s = smoothstep of
/// (alpha - a_d) / (b a_d). b = 0 is the sharp cut (a surface cell's Theta then jumps between its
/// floor and its equilibrium from one step to the next); a_d -> 0 recovers theta_eq for alpha > 0.
double theta_dilute_cutoff(double alpha, double a_d, double b, double theta_eq, double theta_min);

/// Regularisation `numerics.regularisation.plastic_*`: a plastic packing pressure
///   p_pl = P_pl (x / (1 - x))^n,  x = (alpha - alpha_pl) / (alpha_max - alpha_pl), for alpha > alpha_pl,
/// else 0; it diverges at alpha_max (continued linearly above x = 1 - 1e-6 to stay finite),
/// added to the granular pressure. Why: in the passive bed Theta falls to its floor, and Eq. (17)
/// can then carry the bed's weight (~1 kPa here) only with g0 ~ 3000, i.e. alpha within 0.1 % of
/// alpha_max, where dp_s/dalpha ~ 1e8 Pa and the bed's support depends on the Theta floor. A
/// Theta-independent pressure rising steeply above alpha_pl is what established codes add for
/// the same reason (MFiX's plastic P* = 1e25 (alpha_s - alpha*)^10, Fluent's packing limit); with
/// it the bed carries its weight at alpha ~ alpha_pl + 0.007 and p_s is the lithostatic load, as
/// in the study's model. P_pl = 0 recovers Eq. (17) alone. [Pa]
ValueSlope plastic_pressure(double alpha, double p_pl, double alpha_pl, double alpha_max, double n);

/// Solids pressure, Eq. (17): p_s = alpha rho theta + 2 alpha^2 rho g0 theta (1 + e). [Pa]
double solids_pressure(double alpha, double rho, double e, double g0, double theta);
/// d p_s / d alpha at fixed theta, with dg0 = d g0 / d alpha.
double dsolids_pressure_dalpha(double alpha, double rho, double e, double g0, double dg0,
                               double theta);

/// Collisional viscosity, Eq. (9): 4/5 alpha rho d g0 (1+e) sqrt(theta/pi). [Pa s]
double mu_s_collisional(double alpha, double rho, double d, double e, double g0, double theta);

/// Kinetic viscosity (Gidaspow), Eq. (10):
/// 10 rho d sqrt(theta pi) / (96 g0 (1+e)) [1 + 4/5 alpha g0 (1+e)]^2. [Pa s]
double mu_s_kinetic(double alpha, double rho, double d, double e, double g0, double theta);

/// Bulk viscosity (Lun et al.), Eq. (11): 4/3 alpha^2 rho d g0 (1+e) sqrt(theta/pi). [Pa s]
double lambda_s(double alpha, double rho, double d, double e, double g0, double theta);

/// Granular conductivity (Gidaspow), Eq. (14):
/// 150 rho d sqrt(theta pi) / (384 g0 (1+e)) [1 + 6/5 alpha g0 (1+e)]^2
///   + 2 alpha^2 rho d g0 (1+e) sqrt(theta/pi). [kg m-1 s-1]
/// The study prints 64/5 inside the bracket; Gidaspow's conductivity (Fluent theory guide,
/// OpenFOAM's expanded form with its 15/16 term) has 6/5. The printed 64/5 is a transcription
/// error (physics notes, section 3) and 6/5 is used here.
double k_theta(double alpha, double rho, double d, double e, double g0, double theta);

/// Collisional dissipation, Eq. (15):
/// 3 (1 - e^2) alpha^2 rho g0 theta (4/d sqrt(theta/pi) - div_u). [W m-3]
double gamma_theta(double alpha, double rho, double d, double e, double g0, double theta,
                   double div_u);

/// Gas-solid fluctuation energy exchange, Eq. (16): phi_gs = -3 K_sg theta. [W m-3]
double phi_gs(double K_sg, double theta);

/// Algebraic granular temperature: Eq. (13) without accumulation, convection and conduction,
/// (-p_s I + tau_s):grad u - gamma_theta + phi_gs = 0, with the kinetic-collisional stress of
/// Eq. (7) (the frictional viscosity does not produce fluctuation energy, as in Fluent and MFiX).
/// Every term is a power of s = sqrt(theta), so the balance is a quadratic in s:
///   G s^2 + B s - A = 0,
///   A = alpha (mu1 (2 D:D - 2/3 tr(D)^2) + l1 tr(D)^2)   (mu_s = mu1 s, lambda_s = l1 s)
///   B = (P1 - G2) tr(D) + 3 K_sg                         (p_s = P1 s^2, Eq. 15 = G s^3 - G2 s^2 trD)
/// and s is its non-negative root. Inputs: D:D = sum_ij D_ij D_ij and tr(D) = div u of the
/// symmetric strain rate D. Returns theta (not floored).
double theta_algebraic(double alpha, double rho, double d, double e, double g0, double K_sg,
                       double D_ddot_D, double trace_D);

}  // namespace drumcal::ktgf
