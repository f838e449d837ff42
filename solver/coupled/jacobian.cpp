#include "coupled/jacobian.hpp"

#include <algorithm>
#include <cmath>

namespace drumcal::coupled {

ColouredJacobian::ColouredJacobian(const Residual& residual) : R_(residual) {
  const Discretisation& d = R_.discretisation();
  const int n = d.num_cells(), nv = kVars * n;
  // Pattern: column (c', v') enters row (c, v) when c' is in stencil(c); plus the volume row.
  std::vector<Eigen::Triplet<double>> t;
  for (int c = 0; c < n; ++c)
    for (int cp : d.stencil(c))
      for (int v = 0; v < kVars; ++v)
        for (int vp = 0; vp < kVars; ++vp) t.emplace_back(kVars * c + v, kVars * cp + vp, 0.0);
  for (int c = 0; c < n; ++c) t.emplace_back(0, kVars * c, 0.0);
  J_.resize(nv, nv);
  J_.setFromTriplets(t.begin(), t.end(), [](double a, double) { return a; });
  J_.makeCompressed();
  in_stencil_of_0_.assign(n, 0);
  for (int c : d.stencil(0)) in_stencil_of_0_[c] = 1;
  // Greedy distance-2 colouring: the rows that see cell c are those of stencil(c) (the stencil
  // is symmetric), and each of them sees its own stencil.
  std::vector<int> colour(n, -1);
  int n_colours = 0;
  for (int c = 0; c < n; ++c) {
    std::vector<char> used(n_colours + 1, 0);
    for (int r : d.stencil(c))
      for (int o : d.stencil(r))
        if (colour[o] >= 0) used[colour[o]] = 1;
    int k = 0;
    while (used[k]) ++k;
    colour[c] = k;
    n_colours = std::max(n_colours, k + 1);
  }
  colour_columns_.assign(kVars * n_colours, {});
  for (int c = 0; c < n; ++c)
    for (int v = 0; v < kVars; ++v) colour_columns_[kVars * colour[c] + v].push_back(kVars * c + v);
}

const Eigen::SparseMatrix<double>& ColouredJacobian::evaluate(const Eigen::VectorXd& x, const BackwardEulerTerms* be) {
  const Eigen::VectorXd scale = R_.unknown_scale();
  Eigen::VectorXd xp = x, xm = x, Fp, Fm, h = Eigen::VectorXd::Zero(x.size());
  for (const std::vector<int>& cols : colour_columns_) {
    for (int j : cols) {
      h[j] = relative_step * std::max(std::abs(x[j]), scale[j]);
      xp[j] = x[j] + h[j];
      xm[j] = x[j] - h[j];
    }
    R_.evaluate(xp, Fp, be);
    R_.evaluate(xm, Fm, be);
    evaluations_ += 2;
    for (int j : cols) {
      const int cell = j / kVars;
      for (Eigen::SparseMatrix<double>::InnerIterator it(J_, j); it; ++it) {
        const int i = static_cast<int>(it.row());
        if (i == 0 && !in_stencil_of_0_[cell]) it.valueRef() = 0.0;  // only the volume row's column
        else it.valueRef() = (Fp[i] - Fm[i]) / (2 * h[j]);
      }
      xp[j] = xm[j] = x[j];
    }
  }
  if (R_.is_volume_row(0, be)) R_.set_volume_row(J_);  // linear: set exactly
  return J_;
}

Eigen::MatrixXd dense_central_jacobian(const Residual& residual, const Eigen::VectorXd& x, double relative_step,
                                       const BackwardEulerTerms* be) {
  const Eigen::VectorXd scale = residual.unknown_scale();
  Eigen::MatrixXd J(x.size(), x.size());
  Eigen::VectorXd xp = x, xm = x, Fp, Fm;
  for (int j = 0; j < x.size(); ++j) {
    const double h = relative_step * std::max(std::abs(x[j]), scale[j]);
    xp[j] = x[j] + h;
    xm[j] = x[j] - h;
    residual.evaluate(xp, Fp, be);
    residual.evaluate(xm, Fm, be);
    J.col(j) = (Fp - Fm) / (2 * h);
    xp[j] = xm[j] = x[j];
  }
  return J;
}

}  // namespace drumcal::coupled
