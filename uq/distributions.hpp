#pragma once
/// \file distributions.hpp
/// Input distributions of a study and the transform of unit-cube points to them.
///
/// Every uncertain parameter is driven by one coordinate u in (0, 1) of a unit-cube design point
/// (Sobol, Latin hypercube or Monte Carlo, see sampling.hpp). Independent parameters use their
/// inverse CDF x = F^{-1}(u). Parameters that share a multivariate normal (the covariance of a fit
/// report) use z_i = Phi^{-1}(u_i) and x = mu + L z with L the lower Cholesky factor of the
/// covariance (L L^T = Sigma), so x ~ N(mu, Sigma) when the u_i are independent uniforms.
///
/// Inverse CDFs come from Boost.Math (boost/math/distributions), not hand-written
/// approximations.
#include <optional>
#include <string>
#include <vector>

namespace drumcal::uq {

enum class DistributionKind { kUniform, kNormal, kLognormal, kTruncatedNormal };

/// One-dimensional distribution. Parameters by kind:
///  - uniform(lo, hi):                 p1 = lo, p2 = hi (lo < hi)
///  - normal(mu, sigma):               p1 = mu, p2 = sigma (sigma > 0)
///  - lognormal(mu_log, sigma_log):    log x ~ normal(mu_log, sigma_log) (sigma_log > 0)
///  - truncated normal(mu, sigma, lo, hi): normal(mu, sigma) conditioned on lo <= x <= hi
struct Distribution {
  DistributionKind kind = DistributionKind::kUniform;
  double p1 = 0, p2 = 1, p3 = 0, p4 = 0;

  static Distribution uniform(double lo, double hi);
  static Distribution normal(double mu, double sigma);
  static Distribution lognormal(double mu_log, double sigma_log);
  static Distribution truncated_normal(double mu, double sigma, double lo, double hi);

  /// Inverse CDF at u in (0, 1) (u = 0 or 1 is allowed for bounded kinds).
  double quantile(double u) const;
  /// CDF at x (used to place failures on the unit scale).
  double cdf(double x) const;
  /// True when the support is a finite interval (uniform, truncated normal).
  bool bounded() const;
  /// "uniform(0.2, 0.6)" etc.
  std::string describe() const;
  /// Name as in the study file: "uniform", "normal", "lognormal", "truncated_normal".
  std::string kind_name() const;
};

/// Standard normal inverse CDF and CDF (Boost.Math).
double standard_normal_quantile(double u);
double standard_normal_cdf(double x);

/// A multivariate normal shared by several parameters: x = mean + L z.
struct MultivariateNormal {
  std::vector<double> mean;       ///< size m
  std::vector<double> covariance; ///< m x m, row-major
  std::vector<double> cholesky;   ///< m x m lower factor, row-major

  /// Builds from mean and covariance; throws std::invalid_argument naming the problem when the
  /// covariance is not symmetric positive definite.
  static MultivariateNormal from_covariance(std::vector<double> mean, std::vector<double> cov);
  int size() const { return static_cast<int>(mean.size()); }
};

}  // namespace drumcal::uq
