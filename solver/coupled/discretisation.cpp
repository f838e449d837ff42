#include "coupled/discretisation.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "common/input_error.hpp"

namespace drumcal::coupled {

namespace {
WallKind wall_kind_of(const std::string& name) {
  if (name == "no_slip") return WallKind::NoSlip;
  if (name == "free_slip") return WallKind::FreeSlip;
  return WallKind::JohnsonJackson;
}
}  // namespace

Discretisation::Discretisation(const Scene& scene, DrumMesh mesh, DiscretisationOptions options)
    : scene_(scene), mesh_(std::move(mesh)), opt_(std::move(options)) {
  if (scene_.models.granular_temperature.model != "algebraic")
    throw_input_error(scene_.source_file, 0, "models.granular_temperature.model",
                      "the coupled residual covers the algebraic granular temperature only (allowed: algebraic)");
  const int n = mesh_.num_cells();
  if (!opt_.momentum_sink.empty() && static_cast<int>(opt_.momentum_sink.size()) != n)
    throw std::invalid_argument("coupled::Discretisation: momentum_sink needs one value per cell");
  if (!(opt_.wall_homotopy >= 0.0 && opt_.wall_homotopy <= 1.0))
    throw std::invalid_argument("coupled::Discretisation: wall_homotopy must be in [0, 1]");
  // The frictional viscosity's cap is smooth in the coupled step (coupled_cap_width).
  FrictionalParameters fp{scene_.particles.alpha_max, scene_.models.friction, scene_.numerics.regularisation,
                          scene_.particles.diameter_m, scene_.particles.density_kgm3};
  fp.mu_cap_width = scene_.numerics.regularisation.coupled_cap_width;
  friction_ = make_frictional_viscosity(scene_.models.friction.model, fp);
  wall_ = make_wall_model(scene_.wall.solids, {scene_.particles.alpha_max, scene_.particles.density_kgm3, scene_.wall,
                                               scene_.numerics.regularisation});
  wall_kind_ = wall_kind_of(scene_.wall.solids);
  n_f_ = scene_.models.friction.model == "johnson_jackson" ? WallNormalStress::FrictionalPressure
                                                           : WallNormalStress::GranularPressure;
  u_ref_ = std::abs(scene_.operation.omega()) * mesh_.radius() + std::sqrt(kGravity * scene_.particles.diameter_m);

  // Least squares: minimise sum_k |phi_P + g.(x_k - x_P) - phi_k|^2 over g, so
  // g = M^-1 sum_k d_k (phi_k - phi_P), M = sum_k d_k d_k^T, d_k = x_k - x_P.
  lsq_.resize(n);
  for (int c = 0; c < n; ++c) {
    const std::vector<int> nb = mesh_.neighbours(c);
    Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
    for (int k : nb) {
      const Eigen::Vector2d d = mesh_.centroid(k) - mesh_.centroid(c);
      M += d * d.transpose();
    }
    const Eigen::Matrix2d Mi = M.inverse();
    for (int k : nb) lsq_[c].push_back({k, Mi * (mesh_.centroid(k) - mesh_.centroid(c))});
  }
  // Face steps a residual row reaches: 2 (face gradients of the cell gradients); 3 with the
  // momentum-interpolation flux (the gradient of p_s, whose neighbours' p_s see their strain).
  const int reach = scene_.numerics.regularisation.coupled_rhie_chow > 0 ? 3 : 2;
  stencil_.resize(n);
  for (int c = 0; c < n; ++c) {
    std::set<int> s{c};
    for (int step = 0; step < reach; ++step) {
      const std::set<int> front = s;
      for (int k : front)
        for (int j : mesh_.neighbours(k)) s.insert(j);
    }
    stencil_[c].assign(s.begin(), s.end());
  }
}

Eigen::Vector2d Discretisation::wall_velocity(const Eigen::Vector2d& x) const {
  const double w = scene_.operation.omega();
  return {-w * x.y(), w * x.x()};
}

}  // namespace drumcal::coupled
