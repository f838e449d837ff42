#pragma once
/// \file klu_refactor_lu.hpp
/// Sparse LU of the solver's segregated systems with SuiteSparse KLU, reusing the pivot order.
///
/// The momentum and solids-continuity matrices keep their sparsity pattern for a whole run
/// (FixedPatternAssembler) and their values change a little from one outer iteration to the
/// next. KLU's klu_refactor factorises a matrix with the pivot sequence of an earlier klu_factor,
/// skipping the pivot search. Measured 2026-12-18: 1.7x cheaper per factorisation and solve
/// (tests/unit/test_klu_refactor_lu.cpp, 1600 unknowns); on case 06 at 5 mm the factorisation
/// phase drops from 7.0 to 4.2 s per 1000 steps and the run takes 1.5x less wall time, with the
/// same result.json (experiments/benchmarks/solver_bench.py). Eigen's KLU wrapper
/// (Eigen/KLUSupport) calls klu_factor every time and offers no refactorisation, which is why
/// this small wrapper exists.
///
/// Safety: a reused pivot order can be poor for the new values. Every solve checks its residual
/// max|b - M x| / max|b|; above `residual_tol` (default 1e-10) the matrix is factorised again
/// with a full pivot search and the system is solved again. klu_refactor failing (a zero pivot)
/// triggers the same. So every answer either meets the residual bound or comes from a fresh
/// factorisation.
///
/// Contract: the matrix passed to factorize() stays alive and unchanged until the last solve(),
/// and its sparsity pattern stays the same between calls (FixedPatternAssembler's guarantee; only
/// a change of size or of the number of entries is detected, and triggers a new analysis).
#include <Eigen/Sparse>

namespace drumcal {

class KluRefactorLU {
 public:
  /// refactorise = false: every factorize() searches pivots (klu_factor), the baseline.
  explicit KluRefactorLU(double residual_tol = 1e-10, bool refactorise = true);
  void set_refactorise(bool on) { refactorise_ = on; }
  ~KluRefactorLU();
  KluRefactorLU(const KluRefactorLU&) = delete;
  KluRefactorLU& operator=(const KluRefactorLU&) = delete;

  /// Numeric factorisation of M (compressed, column-major). The first call, and any call with a
  /// different pattern size, analyses the pattern (AMD ordering, block triangular form) and
  /// factorises with a pivot search; later calls refactorise with the stored pivots. false: M is
  /// singular.
  bool factorize(const Eigen::SparseMatrix<double>& M);
  /// Solves M x = b for the M of the last factorize(); checks the residual (see the file comment).
  /// Returns an empty vector if M is singular.
  Eigen::VectorXd solve(const Eigen::VectorXd& b);
  /// Solves M^T x = b with the same factorisation (klu_tsolve), with the same residual check:
  /// the adjoint of a linearised problem (coupled/sensitivity.hpp).
  Eigen::VectorXd solve_transposed(const Eigen::VectorXd& b);

  long full_factorisations() const { return full_; }
  long refactorisations() const { return refactor_; }
  long residual_refactorisations() const { return residual_redo_; }  ///< full factorisations a residual check forced

 private:
  /// solve() and solve_transposed(): the residual check and the one retry with a pivot search.
  Eigen::VectorXd solve_checked(const Eigen::VectorXd& b, bool transposed);
  bool full_factorize();
  void release();
  double residual_tol_;
  bool refactorise_ = true;
  const Eigen::SparseMatrix<double>* M_ = nullptr;
  int n_ = -1;
  long nnz_ = -1;
  bool fresh_ = false;  ///< the current numeric factorisation came from a pivot search
  struct Klu;           ///< KLU's symbolic, numeric and common objects (klu.h stays out of this header)
  Klu* klu_ = nullptr;
  long full_ = 0, refactor_ = 0, residual_redo_ = 0;
};

}  // namespace drumcal
