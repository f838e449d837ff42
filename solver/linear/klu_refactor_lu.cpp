#include "linear/klu_refactor_lu.hpp"

#include <algorithm>
#include <cmath>

#include <klu.h>

namespace drumcal {

struct KluRefactorLU::Klu {
  klu_common common;
  klu_symbolic* symbolic = nullptr;
  klu_numeric* numeric = nullptr;
};

KluRefactorLU::KluRefactorLU(double residual_tol, bool refactorise)
    : residual_tol_(residual_tol), refactorise_(refactorise), klu_(new Klu) {
  klu_defaults(&klu_->common);
}

KluRefactorLU::~KluRefactorLU() {
  release();
  delete klu_;
}

void KluRefactorLU::release() {
  if (klu_->numeric) klu_free_numeric(&klu_->numeric, &klu_->common);
  if (klu_->symbolic) klu_free_symbolic(&klu_->symbolic, &klu_->common);
  klu_->numeric = nullptr;
  klu_->symbolic = nullptr;
}

bool KluRefactorLU::full_factorize() {
  if (klu_->numeric) klu_free_numeric(&klu_->numeric, &klu_->common);
  // KLU takes non-const pointers but does not modify the matrix
  auto& M = const_cast<Eigen::SparseMatrix<double>&>(*M_);
  klu_->numeric = klu_factor(M.outerIndexPtr(), M.innerIndexPtr(), M.valuePtr(), klu_->symbolic, &klu_->common);
  ++full_;
  fresh_ = true;
  return klu_->numeric != nullptr;
}

bool KluRefactorLU::factorize(const Eigen::SparseMatrix<double>& M) {
  M_ = &M;
  auto& Mm = const_cast<Eigen::SparseMatrix<double>&>(M);
  if (!klu_->symbolic || M.rows() != n_ || M.nonZeros() != nnz_) {
    release();
    n_ = static_cast<int>(M.rows());
    nnz_ = M.nonZeros();
    klu_->symbolic = klu_analyze(n_, Mm.outerIndexPtr(), Mm.innerIndexPtr(), &klu_->common);
    if (!klu_->symbolic) return false;
    return full_factorize();
  }
  if (!klu_->numeric || !refactorise_) return full_factorize();
  ++refactor_;
  fresh_ = false;
  if (klu_refactor(Mm.outerIndexPtr(), Mm.innerIndexPtr(), Mm.valuePtr(), klu_->symbolic, klu_->numeric, &klu_->common))
    return true;
  return full_factorize();  // a zero pivot in the old order: search again
}

Eigen::VectorXd KluRefactorLU::solve(const Eigen::VectorXd& b) { return solve_checked(b, false); }

Eigen::VectorXd KluRefactorLU::solve_transposed(const Eigen::VectorXd& b) { return solve_checked(b, true); }

Eigen::VectorXd KluRefactorLU::solve_checked(const Eigen::VectorXd& b, bool transposed) {
  if (!klu_->numeric || !M_) return {};
  for (int attempt = 0; attempt < 2; ++attempt) {
    Eigen::VectorXd x = b;
    if (transposed) klu_tsolve(klu_->symbolic, klu_->numeric, n_, 1, x.data(), &klu_->common);
    else klu_solve(klu_->symbolic, klu_->numeric, n_, 1, x.data(), &klu_->common);
    const double bmax = b.cwiseAbs().maxCoeff();
    const double r = transposed ? (b - M_->transpose() * x).cwiseAbs().maxCoeff() : (b - (*M_) * x).cwiseAbs().maxCoeff();
    if (std::isfinite(r) && r <= residual_tol_ * std::max(bmax, 1e-300)) return x;
    if (fresh_) return x;  // already from a pivot search: nothing better to offer
    ++residual_redo_;
    if (!full_factorize()) return {};
  }
  return {};
}

}  // namespace drumcal
