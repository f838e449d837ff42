#include "distributions.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <boost/math/distributions/lognormal.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/uniform.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace drumcal::uq {

namespace {
// Keep u strictly inside (0, 1) for unbounded distributions (their quantile is infinite at the
// ends); 2^-60 is far below the resolution of any design used here.
double clamp_open(double u) {
  constexpr double kEps = 8.673617379884035e-19;  // 2^-60
  return std::min(std::max(u, kEps), 1.0 - 1.1102230246251565e-16);
}
}  // namespace

double standard_normal_quantile(double u) {
  return boost::math::quantile(boost::math::normal_distribution<double>(0.0, 1.0), clamp_open(u));
}

double standard_normal_cdf(double x) {
  return boost::math::cdf(boost::math::normal_distribution<double>(0.0, 1.0), x);
}

Distribution Distribution::uniform(double lo, double hi) {
  return {DistributionKind::kUniform, lo, hi, 0, 0};
}
Distribution Distribution::normal(double mu, double sigma) {
  return {DistributionKind::kNormal, mu, sigma, 0, 0};
}
Distribution Distribution::lognormal(double mu_log, double sigma_log) {
  return {DistributionKind::kLognormal, mu_log, sigma_log, 0, 0};
}
Distribution Distribution::truncated_normal(double mu, double sigma, double lo, double hi) {
  return {DistributionKind::kTruncatedNormal, mu, sigma, lo, hi};
}

double Distribution::quantile(double u) const {
  switch (kind) {
    case DistributionKind::kUniform:
      return p1 + (p2 - p1) * std::min(std::max(u, 0.0), 1.0);
    case DistributionKind::kNormal:
      return p1 + p2 * standard_normal_quantile(u);
    case DistributionKind::kLognormal:
      return std::exp(p1 + p2 * standard_normal_quantile(u));
    case DistributionKind::kTruncatedNormal: {
      // F^{-1}(u) = mu + sigma Phi^{-1}(Phi(a) + u (Phi(b) - Phi(a))), a, b the standardised
      // bounds. In the upper tail (a > 0) use the mirrored form so that Phi stays away from 1.
      const double a = (p3 - p1) / p2, b = (p4 - p1) / p2;
      double x;
      if (a > 0) {
        const double qa = standard_normal_cdf(-a), qb = standard_normal_cdf(-b);
        x = p1 - p2 * standard_normal_quantile(qa - u * (qa - qb));
      } else {
        const double fa = standard_normal_cdf(a), fb = standard_normal_cdf(b);
        x = p1 + p2 * standard_normal_quantile(fa + u * (fb - fa));
      }
      return std::min(std::max(x, p3), p4);
    }
  }
  return NAN;
}

double Distribution::cdf(double x) const {
  switch (kind) {
    case DistributionKind::kUniform:
      return std::min(std::max((x - p1) / (p2 - p1), 0.0), 1.0);
    case DistributionKind::kNormal:
      return standard_normal_cdf((x - p1) / p2);
    case DistributionKind::kLognormal:
      return x <= 0 ? 0.0 : standard_normal_cdf((std::log(x) - p1) / p2);
    case DistributionKind::kTruncatedNormal: {
      if (x <= p3) return 0.0;
      if (x >= p4) return 1.0;
      const double fa = standard_normal_cdf((p3 - p1) / p2);
      const double fb = standard_normal_cdf((p4 - p1) / p2);
      return (standard_normal_cdf((x - p1) / p2) - fa) / (fb - fa);
    }
  }
  return NAN;
}

bool Distribution::bounded() const {
  return kind == DistributionKind::kUniform || kind == DistributionKind::kTruncatedNormal;
}

std::string Distribution::kind_name() const {
  switch (kind) {
    case DistributionKind::kUniform: return "uniform";
    case DistributionKind::kNormal: return "normal";
    case DistributionKind::kLognormal: return "lognormal";
    case DistributionKind::kTruncatedNormal: return "truncated_normal";
  }
  return "?";
}

std::string Distribution::describe() const {
  std::ostringstream s;
  s.precision(6);
  s << kind_name() << "(" << p1 << ", " << p2;
  if (kind == DistributionKind::kTruncatedNormal) s << ", " << p3 << ", " << p4;
  s << ")";
  return s.str();
}

MultivariateNormal MultivariateNormal::from_covariance(std::vector<double> mean,
                                                       std::vector<double> cov) {
  const int m = static_cast<int>(mean.size());
  if (static_cast<int>(cov.size()) != m * m)
    throw std::invalid_argument("covariance must be " + std::to_string(m) + " x " +
                                std::to_string(m));
  Eigen::MatrixXd c(m, m);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      c(i, j) = cov[i * m + j];
      if (!std::isfinite(c(i, j)))
        throw std::invalid_argument("covariance entry [" + std::to_string(i) + "][" +
                                    std::to_string(j) + "] is not finite");
    }
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < i; ++j) {
      const double scale = std::sqrt(std::abs(c(i, i) * c(j, j)));
      if (std::abs(c(i, j) - c(j, i)) > 1e-9 * std::max(scale, 1e-300))
        throw std::invalid_argument("covariance is not symmetric at [" + std::to_string(i) +
                                    "][" + std::to_string(j) + "]");
    }
  Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (c + c.transpose()));
  if (llt.info() != Eigen::Success)
    throw std::invalid_argument("covariance is not positive definite (Cholesky failed)");
  const Eigen::MatrixXd l = llt.matrixL();
  MultivariateNormal out;
  out.mean = std::move(mean);
  out.covariance = std::move(cov);
  out.cholesky.assign(m * m, 0.0);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j <= i; ++j) out.cholesky[i * m + j] = l(i, j);
  return out;
}

}  // namespace drumcal::uq
