#pragma once
/// \file estimators.hpp
/// Sensitivity and propagation estimators, on plain arrays (no study or model types).
///
/// Sobol indices from a Saltelli design with n rows (f_A, f_B, f_AB[i] each of length n):
///  - variance V = sample variance of the 2n values f_A and f_B together;
///  - first order, Saltelli et al. (2010), Comput. Phys. Commun. 181, 259, Table 2 (b):
///      S1_i = (1/n) sum_j f_B,j (f_AB(i),j - f_A,j) / V
///  - total, Jansen (1999), Table 2 (f) of the same paper:
///      ST_i = (1/(2n)) sum_j (f_A,j - f_AB(i),j)^2 / V
///  - 95 % intervals: percentile bootstrap over rows (Efron), `bootstrap` resamples of n rows
///    drawn with replacement, seeded, so the same seed gives the same intervals.
/// Rows are used as given: the caller drops rows with a failed member (see study.cpp).
///
/// Morris elementary effects: EE = (y(x + step e_i) - y(x)) / step on the unit grid;
/// mu* = mean |EE| (Campolongo, Cariboni and Saltelli 2007), mu = mean EE, sigma = sample
/// standard deviation of EE (Morris 1991).
#include <cstdint>
#include <vector>

namespace drumcal::uq {

struct SobolIndex {
  double s1 = 0, s1_lo = 0, s1_hi = 0;
  double st = 0, st_lo = 0, st_hi = 0;
};

struct SobolEstimate {
  long rows = 0;
  double mean = 0, variance = 0;
  std::vector<SobolIndex> indices;  ///< one per parameter
};

/// f_ab is k arrays of n values. bootstrap = 0 gives point estimates only (intervals = point).
SobolEstimate sobol_indices(const std::vector<double>& f_a, const std::vector<double>& f_b,
                            const std::vector<std::vector<double>>& f_ab, int bootstrap,
                            std::uint64_t seed);

struct MorrisEffect {
  double mu = 0, mu_star = 0, sigma = 0;
  long count = 0;  ///< elementary effects used
};
/// effects[i] = the elementary effects of factor i.
std::vector<MorrisEffect> morris_statistics(const std::vector<std::vector<double>>& effects);

struct Summary {
  long n = 0;
  double mean = 0, std = 0, min = 0, max = 0, q05 = 0, q50 = 0, q95 = 0;
};
/// Mean, sample standard deviation (n - 1) and quantiles (linear interpolation between order
/// statistics, Hyndman and Fan type 7) of the finite values.
Summary summarize(std::vector<double> values);

/// Quantile (type 7) of sorted values.
double quantile_sorted(const std::vector<double>& sorted, double p);

}  // namespace drumcal::uq
