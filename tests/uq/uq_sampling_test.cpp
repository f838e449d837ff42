// Designs (Sobol, scrambles, Latin hypercube, Monte Carlo) and the transforms to the input
// distributions, checked against moments computed independently here.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <vector>

#include "distributions.hpp"
#include "estimators.hpp"
#include "sampling.hpp"

using namespace drumcal::uq;

namespace {
const double kPi = 3.14159265358979323846;
double phi(double x) { return std::exp(-0.5 * x * x) / std::sqrt(2 * kPi); }
double big_phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

struct Moments {
  double mean = 0, var = 0;
};
Moments moments(const std::vector<double>& v) {
  Moments m;
  for (double x : v) m.mean += x;
  m.mean /= v.size();
  for (double x : v) m.var += (x - m.mean) * (x - m.mean);
  m.var /= (v.size() - 1);
  return m;
}
std::vector<double> column(const std::vector<double>& pts, int dim, int d) {
  std::vector<double> c;
  for (size_t i = d; i < pts.size(); i += dim) c.push_back(pts[i]);
  return c;
}
}  // namespace

// Boost's Sobol sequence skips the zero point: (1/2, 1/2), (3/4, 1/4), (1/4, 3/4), (3/8, 3/8) in
// 2-D (Joe-Kuo dimension 2: primitive polynomial x + 1, m1 = 1).
TEST(UqSampling, SobolFirstPoints) {
  const auto p = unit_design(Sequence::kSobol, Scramble::kNone, 4, 2, 0);
  const double want[] = {0.5, 0.5, 0.75, 0.25, 0.25, 0.75, 0.375, 0.375};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(p[i], want[i], 1e-15) << i;
}

// Quasi-Monte Carlo accuracy: the integral of prod_i (1 + 3 (x_i - 1/2)) over [0,1]^6 is 1.
// 4096 unscrambled Sobol points reach 2e-3; over 8 seeds the scrambled designs' RMS error is below
// a third of plain Monte Carlo's (whose standard error is sqrt(1.75^6 - 1)/64 = 0.08).
TEST(UqSampling, SobolIntegratesFasterThanMonteCarlo) {
  const int dim = 6;
  const long n = 4096;
  auto integrate = [&](const std::vector<double>& p) {
    double s = 0;
    for (long i = 0; i < n; ++i) {
      double f = 1;
      for (int d = 0; d < dim; ++d) f *= 1 + 3.0 * (p[i * dim + d] - 0.5);
      s += f;
    }
    return s / n;
  };
  EXPECT_NEAR(integrate(unit_design(Sequence::kSobol, Scramble::kNone, n, dim, 0)), 1.0, 2e-3);
  auto rms = [&](Sequence q, Scramble sc) {
    double se = 0;
    for (int seed = 0; seed < 8; ++seed) se += std::pow(integrate(unit_design(q, sc, n, dim, seed)) - 1.0, 2);
    return std::sqrt(se / 8);
  };
  const double mc = rms(Sequence::kMonteCarlo, Scramble::kNone);
  EXPECT_GT(mc, 0.03);
  EXPECT_LT(rms(Sequence::kSobol, Scramble::kDigitalShift), mc / 3);
  EXPECT_LT(rms(Sequence::kSobol, Scramble::kOwen), mc / 3);
}

// The first 2^12 scrambled points of dimensions 1 and 2 (a (0, 2)-sequence) form a (0, 12, 2)-net:
// exactly one point in every elementary box of area 2^-12.
TEST(UqSampling, ScrambledPointsKeepTheNetProperty) {
  const long n = 4096;
  for (Scramble sc : {Scramble::kDigitalShift, Scramble::kOwen}) {
    const auto p = unit_design(Sequence::kSobol, sc, n, 3, 3);
    for (int k1 = 0; k1 <= 12; ++k1) {
      std::vector<int> c(n, 0);
      for (long i = 0; i < n; ++i) {
        const long a = static_cast<long>(p[i * 3] * (1 << k1)), b = static_cast<long>(p[i * 3 + 1] * (1 << (12 - k1)));
        ++c[a * (1 << (12 - k1)) + b];
      }
      EXPECT_EQ(*std::min_element(c.begin(), c.end()), 1) << int(sc) << " " << k1;
      EXPECT_EQ(*std::max_element(c.begin(), c.end()), 1) << int(sc) << " " << k1;
    }
  }
}

TEST(UqSampling, ScramblesAreSeededAndInsideTheCube) {
  for (Scramble sc : {Scramble::kDigitalShift, Scramble::kOwen}) {
    const auto a = unit_design(Sequence::kSobol, sc, 256, 5, 1);
    const auto b = unit_design(Sequence::kSobol, sc, 256, 5, 1);
    const auto c = unit_design(Sequence::kSobol, sc, 256, 5, 2);
    EXPECT_EQ(a, b);
    EXPECT_NE(a, c);
    for (double u : a) {
      EXPECT_GT(u, 0.0);
      EXPECT_LT(u, 1.0);
    }
    // A digital shift or linear scramble keeps the equidistribution of the first 2^8 points
    // over 2^8 intervals in each coordinate: exactly one point per interval.
    for (int d = 0; d < 5; ++d) {
      std::vector<int> count(256, 0);
      for (double u : column(a, 5, d)) ++count[static_cast<int>(u * 256)];
      EXPECT_EQ(*std::max_element(count.begin(), count.end()), 1) << int(sc) << " dim " << d;
    }
  }
}

TEST(UqSampling, LatinHypercubeHasOnePointPerStratum) {
  const long n = 100;
  const auto p = unit_design(Sequence::kLatinHypercube, Scramble::kNone, n, 4, 3);
  for (int d = 0; d < 4; ++d) {
    std::vector<int> count(n, 0);
    for (double u : column(p, 4, d)) ++count[static_cast<int>(u * n)];
    for (long i = 0; i < n; ++i) EXPECT_EQ(count[i], 1) << d << " " << i;
  }
  EXPECT_EQ(p, unit_design(Sequence::kLatinHypercube, Scramble::kNone, n, 4, 3));
}

TEST(UqSampling, MonteCarloIsUniform) {
  const auto p = unit_design(Sequence::kMonteCarlo, Scramble::kNone, 20000, 2, 4);
  const auto m = moments(p);
  EXPECT_NEAR(m.mean, 0.5, 0.005);
  EXPECT_NEAR(m.var, 1.0 / 12, 0.002);
}

// Moments of each distribution from 2^14 Sobol points pushed through its inverse CDF.
TEST(UqSampling, TransformMoments) {
  const long n = 16384;
  const auto u = unit_design(Sequence::kSobol, Scramble::kOwen, n, 1, 5);
  auto check = [&](const Distribution& d, double mean, double var, double tol) {
    std::vector<double> x;
    for (double v : u) x.push_back(d.quantile(v));
    const auto m = moments(x);
    EXPECT_NEAR(m.mean, mean, tol * std::sqrt(var)) << d.describe();
    EXPECT_NEAR(m.var, var, 5 * tol * var) << d.describe();
  };
  check(Distribution::uniform(0.2, 0.6), 0.4, 0.4 * 0.4 / 12, 1e-3);
  check(Distribution::normal(30, 2), 30, 4, 2e-3);
  // lognormal: E = exp(mu + s^2/2), Var = (exp(s^2) - 1) exp(2 mu + s^2)
  const double ml = std::log(0.015), sl = 0.5;
  check(Distribution::lognormal(ml, sl), std::exp(ml + sl * sl / 2),
        (std::exp(sl * sl) - 1) * std::exp(2 * ml + sl * sl), 5e-3);
  // truncated normal (Johnson, Kotz and Balakrishnan): alpha, beta the standardised bounds,
  // Z = Phi(beta) - Phi(alpha); E = mu + s (phi(alpha) - phi(beta)) / Z,
  // Var = s^2 [1 + (alpha phi(alpha) - beta phi(beta)) / Z - ((phi(alpha) - phi(beta)) / Z)^2]
  for (auto [mu, s, lo, hi] : {std::array<double, 4>{0.3, 0.2, 0.2, 0.6}, std::array<double, 4>{0, 1, 1.5, 4}}) {
    const double a = (lo - mu) / s, b = (hi - mu) / s, z = big_phi(b) - big_phi(a);
    const double mean = mu + s * (phi(a) - phi(b)) / z;
    const double var = s * s * (1 + (a * phi(a) - b * phi(b)) / z - std::pow((phi(a) - phi(b)) / z, 2));
    check(Distribution::truncated_normal(mu, s, lo, hi), mean, var, 2e-3);
    for (double v : u) {
      const double x = Distribution::truncated_normal(mu, s, lo, hi).quantile(v);
      ASSERT_GE(x, lo);
      ASSERT_LE(x, hi);
    }
  }
}

// x = mu + L z with z = Phi^{-1}(u): sample mean and covariance match the given ones.
TEST(UqSampling, MultivariateNormalCovariance) {
  const std::vector<double> mean = {0.35, 0.2, 30.0};
  const std::vector<double> cov = {0.0025, 0.0006, 0.01, 0.0006, 0.0009, -0.003, 0.01, -0.003, 4.0};
  const auto g = MultivariateNormal::from_covariance(mean, cov);
  const long n = 16384;
  const auto u = unit_design(Sequence::kSobol, Scramble::kOwen, n, 3, 6);
  std::vector<double> x(n * 3);
  for (long i = 0; i < n; ++i)
    for (int r = 0; r < 3; ++r) {
      double v = mean[r];
      for (int c = 0; c <= r; ++c) v += g.cholesky[r * 3 + c] * standard_normal_quantile(u[i * 3 + c]);
      x[i * 3 + r] = v;
    }
  for (int a = 0; a < 3; ++a) {
    const auto ca = column(x, 3, a);
    EXPECT_NEAR(moments(ca).mean, mean[a], 0.01 * std::sqrt(cov[a * 4]));
    for (int b = 0; b < 3; ++b) {
      const auto cb = column(x, 3, b);
      double s = 0;
      for (long i = 0; i < n; ++i) s += (ca[i] - mean[a]) * (cb[i] - mean[b]);
      EXPECT_NEAR(s / n, cov[a * 3 + b], 0.02 * std::sqrt(cov[a * 4] * cov[b * 4])) << a << b;
    }
  }
  EXPECT_THROW(MultivariateNormal::from_covariance({0, 0}, {1, 2, 2, 1}), std::invalid_argument);
  EXPECT_THROW(MultivariateNormal::from_covariance({0, 0}, {1, 0.5, 0.4, 1}), std::invalid_argument);
}

TEST(UqEstimators, SummaryQuantilesType7) {
  std::vector<double> v;
  for (int i = 1; i <= 101; ++i) v.push_back(i);
  v.push_back(NAN);
  const auto s = summarize(v);
  EXPECT_EQ(s.n, 101);
  EXPECT_DOUBLE_EQ(s.mean, 51);
  EXPECT_DOUBLE_EQ(s.q05, 6);
  EXPECT_DOUBLE_EQ(s.q50, 51);
  EXPECT_DOUBLE_EQ(s.q95, 96);
  EXPECT_NEAR(s.std, std::sqrt(101.0 * 102.0 / 12.0), 1e-9);  // var of 1..n: n(n+1)/12
}
