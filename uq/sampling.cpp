#include "sampling.hpp"

#include <boost/random/sobol.hpp>

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>

namespace drumcal::uq {

namespace {

constexpr double kTwoPowMinus53 = 1.1102230246251565e-16;

// 64-bit integer coordinate -> double strictly inside (0, 1): the top 53 bits plus half a unit
// of the last place, so neither 0 nor 1 is ever returned (inverse CDFs stay finite).
double to_unit(std::uint64_t x) { return (static_cast<double>(x >> 11) + 0.5) * kTwoPowMinus53; }

/// Owen-type scramble of one coordinate, written by hand because Boost.Random has no
/// scrambling. A random nonsingular lower-triangular binary matrix M (ones on the diagonal) and
/// a random shift e act on the binary digits b_1 b_2 ... of the coordinate (b_1 the most
/// significant): digit j becomes b_j + sum_{i<j} M_ji b_i + e_j (mod 2), so each digit is
/// flipped depending on the digits before it, as in Owen's nested scrambling but with one
/// random matrix per dimension (Matousek 1998, "On the L2-discrepancy for anchored boxes",
/// J. Complexity 14, 527; Owen 2003). It keeps the (t, m, s)-net structure of the Sobol points and
/// makes the design a randomised QMC design. Row for output bit position p (63 = b_1) is a mask
/// holding bit p and random bits above it.
struct LinearScramble {
  std::uint64_t rows[64];
  std::uint64_t shift;
  std::uint64_t apply(std::uint64_t x) const {
    std::uint64_t y = 0;
    for (int p = 0; p < 64; ++p)
      y |= static_cast<std::uint64_t>(__builtin_parityll(x & rows[p])) << p;
    return y ^ shift;
  }
};

LinearScramble make_scramble(std::mt19937_64& rng) {
  LinearScramble s{};
  for (int p = 0; p < 64; ++p) {
    const std::uint64_t above = p == 63 ? 0 : (~std::uint64_t{0} << (p + 1));
    s.rows[p] = (rng() & above) | (std::uint64_t{1} << p);
  }
  s.shift = rng();
  return s;
}

}  // namespace

double uniform01(std::mt19937_64& rng) { return to_unit(rng()); }

std::uint64_t uniform_index(std::mt19937_64& rng, std::uint64_t n) {
  if (n <= 1) return 0;
  // Rejection: accept values below the largest multiple of n that fits, so every index is
  // equally likely.
  const std::uint64_t limit = (~std::uint64_t{0}) - ((~std::uint64_t{0}) % n);
  std::uint64_t x;
  do x = rng();
  while (x >= limit);
  return x % n;
}

std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

std::vector<double> unit_design(Sequence seq, Scramble scramble, long n, int dim,
                                std::uint64_t seed) {
  if (n <= 0 || dim <= 0) throw std::invalid_argument("unit_design: n and dim must be positive");
  std::vector<double> out(static_cast<size_t>(n) * dim);
  switch (seq) {
    case Sequence::kSobol: {
      if (dim > static_cast<int>(boost::random::default_sobol_table::max_dimension))
        throw std::invalid_argument("Sobol sequence: at most " +
                                    std::to_string(boost::random::default_sobol_table::max_dimension) +
                                    " dimensions");
      boost::random::sobol gen(static_cast<std::size_t>(dim));
      std::mt19937_64 rng(mix_seed(seed, 101));
      std::vector<LinearScramble> scr;
      std::vector<std::uint64_t> shifts;
      if (scramble == Scramble::kOwen)
        for (int d = 0; d < dim; ++d) scr.push_back(make_scramble(rng));
      if (scramble == Scramble::kDigitalShift)
        for (int d = 0; d < dim; ++d) shifts.push_back(rng());
      // Boost skips the all-zero point. Unscrambled, that is what we want (a zero coordinate
      // maps to an infinite quantile of unbounded inputs). Scrambled, the zero point is an
      // ordinary point of the randomised net, so it is put back first: then every prefix of
      // 2^m points is a complete scrambled (t, m, s)-net.
      const bool with_zero = scramble != Scramble::kNone;
      for (long i = 0; i < n; ++i)
        for (int d = 0; d < dim; ++d) {
          std::uint64_t x = (with_zero && i == 0) ? 0 : gen();
          if (scramble == Scramble::kOwen) x = scr[d].apply(x);
          else if (scramble == Scramble::kDigitalShift) x ^= shifts[d];
          out[i * dim + d] = to_unit(x);
        }
      break;
    }
    case Sequence::kLatinHypercube: {
      std::mt19937_64 rng(mix_seed(seed, 202));
      std::vector<long> perm(n);
      for (int d = 0; d < dim; ++d) {
        std::iota(perm.begin(), perm.end(), 0L);
        // Fisher-Yates with the portable index helper (std::shuffle is implementation-defined).
        for (long i = n - 1; i > 0; --i)
          std::swap(perm[i], perm[uniform_index(rng, static_cast<std::uint64_t>(i + 1))]);
        for (long i = 0; i < n; ++i)
          out[i * dim + d] = (static_cast<double>(perm[i]) + uniform01(rng)) / static_cast<double>(n);
      }
      break;
    }
    case Sequence::kMonteCarlo: {
      std::mt19937_64 rng(mix_seed(seed, 303));
      for (auto& v : out) v = uniform01(rng);
      break;
    }
  }
  return out;
}

std::vector<double> saltelli_points(const std::vector<double>& base, long rows, int k) {
  const int per = k + 2;
  std::vector<double> pts(static_cast<size_t>(rows) * per * k);
  for (long j = 0; j < rows; ++j) {
    const double* a = &base[j * 2 * k];
    const double* b = a + k;
    for (int s = 0; s < per; ++s) {
      double* p = &pts[(j * per + s) * k];
      for (int i = 0; i < k; ++i) {
        if (s == 0) p[i] = a[i];
        else if (s == 1) p[i] = b[i];
        else p[i] = (i == s - 2) ? b[i] : a[i];
      }
    }
  }
  return pts;
}

MorrisDesign morris_design(int k, long trajectories, int levels, std::uint64_t seed) {
  if (levels < 2 || levels % 2 != 0)
    throw std::invalid_argument("Morris levels must be even and >= 2");
  MorrisDesign d;
  d.k = k;
  d.levels = levels;
  d.trajectories = trajectories;
  d.delta = static_cast<double>(levels) / (2.0 * (levels - 1));
  d.grid.resize(static_cast<size_t>(d.members()) * k);
  d.factor.resize(static_cast<size_t>(trajectories) * k);
  d.step.resize(static_cast<size_t>(trajectories) * k);
  std::mt19937_64 rng(mix_seed(seed, 404));
  const double h = 1.0 / (levels - 1);
  std::vector<int> order(k);
  for (long t = 0; t < trajectories; ++t) {
    std::vector<double> x(k);
    for (int i = 0; i < k; ++i) x[i] = h * static_cast<double>(uniform_index(rng, levels));
    std::iota(order.begin(), order.end(), 0);
    for (int i = k - 1; i > 0; --i)
      std::swap(order[i], order[uniform_index(rng, static_cast<std::uint64_t>(i + 1))]);
    double* g = &d.grid[t * (k + 1) * k];
    std::copy(x.begin(), x.end(), g);
    for (int s = 0; s < k; ++s) {
      const int f = order[s];
      const double st = (x[f] + d.delta <= 1.0 + 1e-12) ? d.delta : -d.delta;
      x[f] = std::min(std::max(x[f] + st, 0.0), 1.0);
      d.factor[t * k + s] = f;
      d.step[t * k + s] = st;
      std::copy(x.begin(), x.end(), g + (s + 1) * k);
    }
  }
  return d;
}

}  // namespace drumcal::uq
