#include "estimators.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "sampling.hpp"

namespace drumcal::uq {

namespace {

struct Point {
  double variance = 0;
  std::vector<double> s1, st;
};

// Estimates on the rows listed in `rows` (indices into the arrays, repeats allowed).
Point estimate(const std::vector<double>& f_a, const std::vector<double>& f_b,
               const std::vector<std::vector<double>>& f_ab, const std::vector<long>& rows) {
  const size_t k = f_ab.size();
  const double n = static_cast<double>(rows.size());
  // Two-pass variance of f_A and f_B together (2n values).
  double sum = 0;
  for (long j : rows) sum += f_a[j] + f_b[j];
  const double mean = sum / (2 * n);
  double ss = 0;
  for (long j : rows) ss += (f_a[j] - mean) * (f_a[j] - mean) + (f_b[j] - mean) * (f_b[j] - mean);
  Point p;
  p.variance = ss / (2 * n - 1);
  p.s1.assign(k, 0.0);
  p.st.assign(k, 0.0);
  for (size_t i = 0; i < k; ++i) {
    double first = 0, total = 0;
    for (long j : rows) {
      const double d = f_ab[i][j] - f_a[j];
      // Saltelli 2010, Table 2 (b), on the centred output f_B - mean (as SALib standardises Y
      // first): the expectation is unchanged (E[f_AB_i - f_A] = 0), but an uncentred f_B adds
      // mean^2 Var(f_AB_i - f_A) / N to the estimator's variance, i.e. about 2 mean^2 / (N V) in
      // S1: +-1.3 for an angle of repose of 32 +- 4 deg at N = 64 (the drum study's S1 intervals
      // spanned +-2 before).
      first += (f_b[j] - mean) * d;
      total += d * d;             // Jansen 1999, Table 2 (f)
    }
    p.s1[i] = p.variance > 0 ? first / n / p.variance : NAN;
    p.st[i] = p.variance > 0 ? total / (2 * n) / p.variance : NAN;
  }
  return p;
}

}  // namespace

SobolEstimate sobol_indices(const std::vector<double>& f_a, const std::vector<double>& f_b,
                            const std::vector<std::vector<double>>& f_ab, int bootstrap,
                            std::uint64_t seed) {
  const long n = static_cast<long>(f_a.size());
  if (static_cast<long>(f_b.size()) != n)
    throw std::invalid_argument("sobol_indices: f_A and f_B differ in length");
  for (const auto& v : f_ab)
    if (static_cast<long>(v.size()) != n)
      throw std::invalid_argument("sobol_indices: f_AB and f_A differ in length");
  const size_t k = f_ab.size();
  SobolEstimate out;
  out.rows = n;
  out.indices.assign(k, SobolIndex{});
  if (n < 2) {
    for (auto& ix : out.indices) ix = {NAN, NAN, NAN, NAN, NAN, NAN};
    out.mean = out.variance = NAN;
    return out;
  }
  std::vector<long> all(n);
  for (long j = 0; j < n; ++j) all[j] = j;
  const Point p = estimate(f_a, f_b, f_ab, all);
  double sum = 0;
  for (long j = 0; j < n; ++j) sum += f_a[j] + f_b[j];
  out.mean = sum / (2.0 * n);
  out.variance = p.variance;
  for (size_t i = 0; i < k; ++i)
    out.indices[i] = {p.s1[i], p.s1[i], p.s1[i], p.st[i], p.st[i], p.st[i]};
  if (bootstrap <= 0) return out;

  std::mt19937_64 rng(mix_seed(seed, 505));
  std::vector<std::vector<double>> s1(k), st(k);
  std::vector<long> rows(n);
  for (int b = 0; b < bootstrap; ++b) {
    for (long j = 0; j < n; ++j) rows[j] = static_cast<long>(uniform_index(rng, n));
    const Point q = estimate(f_a, f_b, f_ab, rows);
    for (size_t i = 0; i < k; ++i) {
      if (std::isfinite(q.s1[i])) s1[i].push_back(q.s1[i]);
      if (std::isfinite(q.st[i])) st[i].push_back(q.st[i]);
    }
  }
  for (size_t i = 0; i < k; ++i) {
    std::sort(s1[i].begin(), s1[i].end());
    std::sort(st[i].begin(), st[i].end());
    if (!s1[i].empty()) {
      out.indices[i].s1_lo = quantile_sorted(s1[i], 0.025);
      out.indices[i].s1_hi = quantile_sorted(s1[i], 0.975);
    }
    if (!st[i].empty()) {
      out.indices[i].st_lo = quantile_sorted(st[i], 0.025);
      out.indices[i].st_hi = quantile_sorted(st[i], 0.975);
    }
  }
  return out;
}

std::vector<MorrisEffect> morris_statistics(const std::vector<std::vector<double>>& effects) {
  std::vector<MorrisEffect> out(effects.size());
  for (size_t i = 0; i < effects.size(); ++i) {
    const auto& e = effects[i];
    MorrisEffect& m = out[i];
    m.count = static_cast<long>(e.size());
    if (e.empty()) {
      m.mu = m.mu_star = m.sigma = NAN;
      continue;
    }
    double s = 0, sa = 0;
    for (double v : e) {
      s += v;
      sa += std::abs(v);
    }
    m.mu = s / e.size();
    m.mu_star = sa / e.size();
    double ss = 0;
    for (double v : e) ss += (v - m.mu) * (v - m.mu);
    m.sigma = e.size() > 1 ? std::sqrt(ss / (e.size() - 1)) : 0.0;
  }
  return out;
}

double quantile_sorted(const std::vector<double>& v, double p) {
  if (v.empty()) return NAN;
  const double h = (static_cast<double>(v.size()) - 1) * p;
  const size_t lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (h - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

Summary summarize(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(),
                              [](double x) { return !std::isfinite(x); }),
               values.end());
  Summary s;
  s.n = static_cast<long>(values.size());
  if (values.empty()) {
    s.mean = s.std = s.min = s.max = s.q05 = s.q50 = s.q95 = NAN;
    return s;
  }
  double sum = 0;
  for (double x : values) sum += x;
  s.mean = sum / values.size();
  double ss = 0;
  for (double x : values) ss += (x - s.mean) * (x - s.mean);
  s.std = values.size() > 1 ? std::sqrt(ss / (values.size() - 1)) : 0.0;
  std::sort(values.begin(), values.end());
  s.min = values.front();
  s.max = values.back();
  s.q05 = quantile_sorted(values, 0.05);
  s.q50 = quantile_sorted(values, 0.50);
  s.q95 = quantile_sorted(values, 0.95);
  return s;
}

}  // namespace drumcal::uq
