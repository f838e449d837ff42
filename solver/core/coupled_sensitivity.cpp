#include "core/coupled_sensitivity.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>

#include "common/input_error.hpp"
#include "common/number_format.hpp"
#include "core/coupled_steady.hpp"
#include "coupled/newton.hpp"
#include "coupled/sensitivity.hpp"
#include "diagnostics/bed_diagnostics.hpp"

namespace drumcal {

namespace {

using coupled::kVars;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// The outputs the derivatives are taken of, at one state.
struct Measured {
  double angle = kNaN, active_layer = kNaN;
  std::vector<double> profile;  ///< u_t of every profile sample, NaN where not valid
};

/// The lattice resampling of a grid (radius, cell size), built once per process and shared: a
/// fit differentiates hundreds of states on one grid, and building the map costs as much as 5-10
/// resamplings. A few grids at most are kept.
std::shared_ptr<const LatticeResampler> resampler_for(const DrumMesh& mesh, double cell_size,
                                                      const DiagnosticsOptions& opt) {
  static std::mutex m;
  static std::vector<std::pair<std::pair<double, double>, std::shared_ptr<const LatticeResampler>>> cache;
  const std::pair<double, double> key{mesh.radius(), cell_size};
  std::lock_guard<std::mutex> lock(m);
  for (const auto& [k, r] : cache)
    if (k == key) return r;
  auto r = std::make_shared<const LatticeResampler>(mesh, lattice_spacing(mesh.radius(), opt),
                                                    mesh.radius() - opt.wall_margin_m);
  if (cache.size() >= 4) cache.erase(cache.begin());
  cache.emplace_back(key, r);
  return r;
}

class Measurer {
 public:
  Measurer(const DrumMesh& mesh, const Scene& scene)
      : mesh_(mesh), scene_(scene), lattice_(resampler_for(mesh, scene.numerics.cell_size_m, opt_)) {
    opt_.extra_levels.clear();  // only the scene's iso-level is an output
  }
  Measured operator()(const Eigen::VectorXd& x, std::vector<ProfilePoint>* samples = nullptr) {
    const double t0 = now_s();
    const FlowField f = solids_field(x);
    const Eigen::VectorXd &a = f.alpha_s, &ux = f.us_x, &uy = f.us_y;
    const double omega = scene_.operation.omega();
    const auto& spec = scene_.diagnostics;
    Measured m;
    // angle_of_repose() on the stored resampling (its lattice point for point, one sparse product).
    const SurfaceFit s = fit_surface(lattice_->apply(a), spec.iso_level, omega, mesh_.radius(), spec, opt_);
    if (s.ok) m.angle = s.angle_deg;
    const ActiveLayer al = active_layer(mesh_, a, ux, uy, omega, spec, opt_);
    if (al.ok) m.active_layer = al.thickness_m;
    const std::vector<ProfilePoint> p = velocity_profile(mesh_, a, ux, uy, omega, spec, opt_);
    for (const ProfilePoint& q : p) m.profile.push_back(q.valid ? q.u_t : kNaN);
    if (samples) *samples = p;
    seconds += now_s() - t0;
    return m;
  }
  double seconds = 0;

 private:
  const DrumMesh& mesh_;
  const Scene& scene_;
  DiagnosticsOptions opt_;
  std::shared_ptr<const LatticeResampler> lattice_;
};

}  // namespace

bool output_is_smooth(const OutputSamples& s, double e) {
  if (!(std::isfinite(s.minus) && std::isfinite(s.centre) && std::isfinite(s.plus))) return false;
  const double dp = (s.plus - s.centre) / e, dm = (s.centre - s.minus) / e;
  const double second = std::abs(s.plus - 2 * s.centre + s.minus);
  return !(std::abs(dp - dm) > kKinkTolerance * std::max(std::abs(dp), std::abs(dm)) &&
           second > 1e-12 * (1.0 + std::abs(s.centre)));
}

double output_derivative(const OutputSamples& s, double e, const std::optional<OutputSamples>& big, double E,
                         bool* kink, std::string* note) {
  if (output_is_smooth(s, e)) return (s.plus - s.minus) / (2 * e);
  *kink = true;
  if (std::isfinite(s.minus) && std::isfinite(s.centre) && std::isfinite(s.plus))
    *note = "one-sided differences " + format_significant((s.centre - s.minus) / e, 4) + " and " +
            format_significant((s.plus - s.centre) / e, 4);
  else
    *note = "the output is not defined on both sides of the state";
  if (big && std::isfinite(big->minus) && std::isfinite(big->plus)) {
    *note += "; local difference over a scaled state step of " + format_significant(E, 2);
    return (big->plus - big->minus) / (2 * E);
  }
  *note += "; no local difference either";
  return kNaN;
}

// Over 60 lines: the steps share the state, the factorisation and the measured outputs.
CoupledSensitivities coupled_sensitivities(const Scene& scene, const FlowField& steady,
                                           const std::vector<std::string>& keys,
                                           coupled::JacobianCache* solve_jacobian) {
  const double t_start = now_s();
  CoupledSensitivities out;
  out.keys = keys;
  const size_t np = keys.size();
  out.angle.name = "angle_of_repose_deg";
  out.active_layer.name = "active_layer_thickness_m";
  out.angle.d.assign(np, kNaN);
  out.active_layer.d.assign(np, kNaN);
  auto finish = [&](std::string reason) {
    out.reason = std::move(reason);
    out.ok = out.reason.empty();
    out.wall_time_s = now_s() - t_start;
    return out;
  };
  try {
    const DrumMesh mesh = DrumMesh::build(scene.drum.radius(), scene.numerics.cell_size_m);
    const int n = mesh.num_cells();
    if (steady.size() != n)
      return finish("the steady state has " + std::to_string(steady.size()) + " cells, the scene's grid " +
                    std::to_string(n));
    const Eigen::VectorXd x = coupled_state(steady);
    const double volume = coupled::solids_volume(mesh, x);
    const coupled::Discretisation d(scene, mesh);
    const coupled::Residual R(d, volume);
    out.setup_s = now_s() - t_start;

    // dF/dp, one key at a time; keys that do not enter F get no column.
    double t0 = now_s();
    std::vector<int> col_of(np, -1);
    std::vector<Eigen::VectorXd> cols;
    for (size_t j = 0; j < np; ++j) {
      const coupled::ParameterDerivative pd = coupled::residual_parameter_derivative(scene, mesh, volume, x, keys[j]);
      out.key_step.push_back(pd.step);
      if (pd.status != "ok") {
        out.key_status.push_back(pd.status == "not in F" ? "not in the coupled residual: no derivative"
                                                         : pd.status + ": no derivative");
        continue;
      }
      out.key_status.push_back(pd.one_sided ? "one-sided (at the range's end)" : "ok");
      col_of[j] = static_cast<int>(cols.size());
      cols.push_back(pd.dF_dp);
    }
    Eigen::MatrixXd dFdp(kVars * n, static_cast<Eigen::Index>(cols.size()));
    for (size_t k = 0; k < cols.size(); ++k) dFdp.col(static_cast<Eigen::Index>(k)) = cols[k];
    out.dF_dp_s = now_s() - t0;

    coupled::SteadyLinearisation lin;
    Eigen::MatrixXd S;
    std::string reuse_note;
    if (solve_jacobian && lin.reuse(R, x, *solve_jacobian)) {
      S = lin.forward(dFdp);
      if (S.size() == 0 && dFdp.cols() > 0) reuse_note = lin.reason + "; ";
      else out.linearisation = "the solve's Jacobian, " + std::to_string(lin.refinements) + " refinement iterations";
    }
    if (out.linearisation.empty()) {
      const bool factorised = lin.factorise(R, x);
      if (!factorised) return finish(lin.reason);
      S = lin.forward(dFdp);
      if (S.size() == 0 && dFdp.cols() > 0) return finish(lin.reason);
      out.linearisation = reuse_note + "fresh Jacobian";
    }
    out.jacobian_s = lin.jacobian_s;
    out.factorisation_s = lin.factorisation_s;
    out.solve_s = lin.solve_s;
    out.dx_dp = Eigen::MatrixXd::Constant(kVars * n, static_cast<Eigen::Index>(np), kNaN);
    for (size_t j = 0; j < np; ++j)
      if (col_of[j] >= 0) out.dx_dp.col(static_cast<Eigen::Index>(j)) = S.col(col_of[j]);

    // Outputs: directional differences of the diagnostics along each dx/dp.
    const double t_res = now_s();
    Measurer measure(mesh, scene);
    out.resampler_s = now_s() - t_res;
    std::vector<ProfilePoint> samples;
    const Measured m0 = measure(x, &samples);
    if (!std::isfinite(m0.angle)) return finish("the steady state has no angle of repose to differentiate");
    std::vector<size_t> valid;
    for (size_t i = 0; i < samples.size(); ++i)
      if (samples[i].valid) {
        valid.push_back(i);
        out.profile_r_over_R.push_back(samples[i].r_over_R);
        OutputDerivative od;
        od.name = "profile_u_t[r/R=" + format_significant(samples[i].r_over_R, 4) + "]";
        od.d.assign(np, kNaN);
        out.profile.push_back(od);
      }
    const Eigen::VectorXd scale = R.unknown_scale();
    for (size_t j = 0; j < np; ++j) {
      if (col_of[j] < 0) continue;
      const Eigen::VectorXd v = S.col(col_of[j]);
      const double vmax = v.cwiseQuotient(scale).lpNorm<Eigen::Infinity>();
      if (!(vmax > 0)) {  // the state does not move: every output's derivative is zero
        out.angle.d[j] = 0;
        if (std::isfinite(m0.active_layer)) out.active_layer.d[j] = 0;
        for (auto& p : out.profile) p.d[j] = 0;
        continue;
      }
      const double e = kStateStep / vmax, E = kKinkStateStep / vmax;
      const Measured mp = measure(x + e * v), mm = measure(x - e * v);
      std::optional<Measured> bp, bm;  // the kink step, measured when an output needs it
      auto one = [&](OutputDerivative& od, auto get) {
        const OutputSamples s{get(mm), get(m0), get(mp)};
        bool kink = false;
        std::string note;
        std::optional<OutputSamples> big;
        if (!output_is_smooth(s, e)) {  // the kink step is measured only where an output needs it
          if (!bp) {
            bp = measure(x + E * v);
            bm = measure(x - E * v);
          }
          big = OutputSamples{get(*bm), s.centre, get(*bp)};
        }
        od.d[j] = output_derivative(s, e, big, E, &kink, &note);
        if (kink) {
          if (!od.kink) ++out.kinks;
          od.kink = true;
          od.note += (od.note.empty() ? "" : "; ") + keys[j] + ": " + note;
        }
      };
      one(out.angle, [](const Measured& m) { return m.angle; });
      if (std::isfinite(m0.active_layer)) one(out.active_layer, [](const Measured& m) { return m.active_layer; });
      for (size_t k = 0; k < valid.size(); ++k) {
        const size_t i = valid[k];
        one(out.profile[k], [i](const Measured& m) { return i < m.profile.size() ? m.profile[i] : kNaN; });
      }
    }
    if (!std::isfinite(m0.active_layer)) out.active_layer.note = "no active layer at the state";
    out.diagnostics_s = measure.seconds;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    return finish(std::string("the sensitivity computation threw: ") + e.what());
  }
  return finish("");
}

}  // namespace drumcal
