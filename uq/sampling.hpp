#pragma once
/// \file sampling.hpp
/// Unit-cube designs and the sampling schemes built on them, all reproducible from a seed.
///
///  - Sobol low-discrepancy points from Boost.Random's boost::random::sobol (header
///    boost/random/sobol.hpp, Boost 1.74). Its direction numbers are Joe and Kuo's: the header
///    boost/random/detail/sobol_table.hpp says its primitive polynomials and initial direction
///    numbers m "for Sobol sequences in up to 21201 dimensions" are "taken from S. Joe and F. Y.
///    Kuo, Constructing Sobol sequences with better two-dimensional projections, SIAM J. Sci.
///    Comput. 30, 2635-2654 (2008)" (file new-joe-kuo-6.21201), cut to 3667 dimensions.
///    Boost skips the all-zero first point, so point 0 of the unscrambled sequence is
///    (1/2, ..., 1/2); scrambled sequences put the (scrambled) zero point back first, so that
///    every prefix of 2^m points is a complete randomised net.
///  - Optional scrambling of the Sobol points (written by hand, see sampling.cpp: Boost.Random
///    offers none): a random digital shift, or an Owen-type random linear matrix scramble
///    (Matousek 1998) followed by a digital shift.
///  - Latin hypercube (McKay, Beckman and Conover 1979) and plain Monte Carlo from
///    std::mt19937_64, whose output sequence the C++ standard fixes, converted to doubles by hand
///    (std::uniform_real_distribution is implementation-defined), so a seed gives the same points
///    with any standard library.
///
/// Points are returned row-major, n x dim, each coordinate strictly inside (0, 1).
#include <cstdint>
#include <random>
#include <vector>

namespace drumcal::uq {

enum class Sequence { kSobol, kLatinHypercube, kMonteCarlo };
enum class Scramble { kNone, kDigitalShift, kOwen };

/// n points of dimension dim of the chosen design. Scrambling applies to Sobol only.
std::vector<double> unit_design(Sequence seq, Scramble scramble, long n, int dim,
                                std::uint64_t seed);

/// Portable helpers on std::mt19937_64 (whose sequence the standard fixes).
double uniform01(std::mt19937_64& rng);                      ///< in (0, 1), 53-bit
std::uint64_t uniform_index(std::mt19937_64& rng, std::uint64_t n);  ///< in [0, n), unbiased
/// A well-mixed 64-bit seed from a base seed and a stream number (SplitMix64 finaliser).
std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream);

/// Saltelli's scheme (Saltelli 2002; Saltelli et al. 2010, Comput. Phys. Commun. 181, 259):
/// from N points of a 2k-dimensional design, A = first k columns, B = last k columns, and k
/// matrices A_B^(i) = A with column i taken from B. Members are numbered row by row:
/// member j (k + 2) + 0 = A_j, + 1 = B_j, + 2 + i = A_B^(i)_j, so any prefix of rows 0..n-1 is
/// itself a complete Saltelli design (nested subsets for the convergence study).
struct SaltelliLayout {
  int k = 0;
  long rows = 0;
  int per_row() const { return k + 2; }
  long members() const { return rows * per_row(); }
};
/// Unit points (members x k) of the Saltelli design built on `base` (rows x 2k).
std::vector<double> saltelli_points(const std::vector<double>& base, long rows, int k);

/// Morris (1991) one-at-a-time trajectories on a p-level grid {0, 1/(p-1), ..., 1} with step
/// Delta = p / (2 (p - 1)) (p even): each trajectory has k + 1 points; from a random grid point,
/// the factors are moved one at a time in a random order by +Delta, or by -Delta when +Delta
/// would leave [0, 1]. Member t (k + 1) + s is point s of trajectory t. Returns the grid values
/// (members x k) and, per trajectory, the factor moved at each step and its signed step.
struct MorrisDesign {
  int k = 0, levels = 4;
  long trajectories = 0;
  double delta = 0;
  std::vector<double> grid;        ///< members x k, values on the grid in [0, 1]
  std::vector<int> factor;         ///< trajectories x k: factor moved between s and s + 1
  std::vector<double> step;        ///< trajectories x k: +delta or -delta
  long members() const { return trajectories * (k + 1); }
};
MorrisDesign morris_design(int k, long trajectories, int levels, std::uint64_t seed);

}  // namespace drumcal::uq
