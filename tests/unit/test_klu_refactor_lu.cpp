// KluRefactorLU (solver/linear/klu_refactor_lu.hpp): KLU with the pivot order reused. Known
// answers: the solution of a fresh factorisation (Eigen's SparseLU), a reused pivot order that is
// poor or breaks down for the new values being caught, a singular matrix being reported.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/SparseLU>

#include "linear/klu_refactor_lu.hpp"

using namespace drumcal;

namespace {

/// Upwinded convection-diffusion on an m x m grid (unsymmetric, the momentum systems' kind), its
/// convection strength `c` and diagonal shift `s` changing the values but not the pattern.
Eigen::SparseMatrix<double> convection_diffusion(int m, double c, double s) {
  std::vector<Eigen::Triplet<double>> T;
  auto id = [m](int i, int j) { return i * m + j; };
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      double diag = 4.0 + s + c;
      if (i > 0) T.emplace_back(id(i, j), id(i - 1, j), -1.0 - c);
      if (i < m - 1) T.emplace_back(id(i, j), id(i + 1, j), -1.0);
      if (j > 0) T.emplace_back(id(i, j), id(i, j - 1), -1.0 - 0.5 * c);
      if (j < m - 1) T.emplace_back(id(i, j), id(i, j + 1), -1.0);
      T.emplace_back(id(i, j), id(i, j), diag + 0.5 * c);
    }
  Eigen::SparseMatrix<double> M(m * m, m * m);
  M.setFromTriplets(T.begin(), T.end());
  M.makeCompressed();
  return M;
}

Eigen::SparseMatrix<double> dense2(double a, double b, double c, double d) {
  Eigen::SparseMatrix<double> M(2, 2);
  std::vector<Eigen::Triplet<double>> T = {{0, 0, a}, {0, 1, b}, {1, 0, c}, {1, 1, d}};
  M.setFromTriplets(T.begin(), T.end());
  M.makeCompressed();
  return M;
}

Eigen::VectorXd reference_solve(const Eigen::SparseMatrix<double>& M, const Eigen::VectorXd& b) {
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(M);
  return lu.solve(b);
}

}  // namespace

TEST(KluRefactorLU, RefactorisationGivesTheFreshFactorisationsAnswer) {
  KluRefactorLU lu;
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(900, -1.0, 2.0);
  for (int k = 0; k < 4; ++k) {
    const Eigen::SparseMatrix<double> M = convection_diffusion(30, 0.5 * k, 0.1 * k);
    ASSERT_TRUE(lu.factorize(M));
    const Eigen::VectorXd x = lu.solve(b), xr = reference_solve(M, b);
    ASSERT_EQ(x.size(), b.size());
    EXPECT_LT((x - xr).cwiseAbs().maxCoeff() / xr.cwiseAbs().maxCoeff(), 1e-12) << "matrix " << k;
  }
  EXPECT_EQ(lu.full_factorisations(), 1);
  EXPECT_EQ(lu.refactorisations(), 3);
  EXPECT_EQ(lu.residual_refactorisations(), 0);
}

TEST(KluRefactorLU, WithoutRefactorisationEveryFactorisationSearchesPivots) {
  // Not a timing assertion on the machine's speed: both routes run here, side by side, and only
  // the counters are checked; the times are printed (the drum figures are in the README).
  const int reps = 200;
  std::vector<Eigen::SparseMatrix<double>> Ms;
  for (int k = 0; k < reps; ++k) Ms.push_back(convection_diffusion(40, 0.3 + 1e-3 * k, 0.01 * k));
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(1600);
  double t[2] = {0, 0};
  for (int route = 0; route < 2; ++route) {
    KluRefactorLU lu(1e-10, /*refactorise=*/route == 1);
    const auto t0 = std::chrono::steady_clock::now();
    for (const auto& M : Ms) {
      ASSERT_TRUE(lu.factorize(M));
      ASSERT_EQ(lu.solve(b).size(), b.size());
    }
    t[route] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(lu.full_factorisations(), route == 1 ? 1 : reps);
  }
  std::printf("[klu] %d factorisations + solves of a 1600-unknown system: pivot search %.3f s, refactorisation %.3f s (%.2fx)\n",
              reps, t[0], t[1], t[0] / t[1]);
}

TEST(KluRefactorLU, APoorReusedPivotOrderIsCaughtByTheResidualCheck) {
  KluRefactorLU lu;
  ASSERT_TRUE(lu.factorize(dense2(1.0, 0.5, 0.5, 1.0)));  // diagonal pivots
  // The same order now pivots on 1e-14: growth 1e14, the solution loses ~all its digits
  const Eigen::SparseMatrix<double> M = dense2(1e-14, 1.0, 1.0, 1.0);
  ASSERT_TRUE(lu.factorize(M));
  const Eigen::VectorXd b = (Eigen::VectorXd(2) << 1.0, 2.0).finished();
  const Eigen::VectorXd x = lu.solve(b);
  ASSERT_EQ(x.size(), 2);
  EXPECT_LT((b - M * x).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_NEAR(x[0], 1.0, 1e-10);
  EXPECT_NEAR(x[1], 1.0, 1e-10);
  EXPECT_EQ(lu.residual_refactorisations(), 1);
  EXPECT_EQ(lu.full_factorisations(), 2);
}

TEST(KluRefactorLU, AZeroPivotInTheOldOrderFallsBackToAPivotSearch) {
  KluRefactorLU lu;
  ASSERT_TRUE(lu.factorize(dense2(2.0, 1.0, 1.0, 2.0)));
  const Eigen::SparseMatrix<double> M = dense2(0.0, 1.0, 1.0, 1.0);
  ASSERT_TRUE(lu.factorize(M));
  const Eigen::VectorXd b = (Eigen::VectorXd(2) << 1.0, 3.0).finished();
  const Eigen::VectorXd x = lu.solve(b);
  ASSERT_EQ(x.size(), 2);
  EXPECT_NEAR(x[0], 2.0, 1e-12);
  EXPECT_NEAR(x[1], 1.0, 1e-12);
  EXPECT_EQ(lu.full_factorisations(), 2);
}

TEST(KluRefactorLU, ASingularMatrixIsReported) {
  KluRefactorLU lu;
  EXPECT_FALSE(lu.factorize(dense2(1.0, 1.0, 1.0, 1.0)));
  EXPECT_EQ(lu.solve(Eigen::VectorXd::Ones(2)).size(), 0);
}
