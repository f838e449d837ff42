/// \file cmd_posterior.cpp
/// `drumcal posterior FITSPEC [--out DIR] [--set key=value]... [--threads N] [--quiet]`
///
/// Bayesian calibration of the fit spec's parameters (docs/posterior.md): a Latin-hypercube design
/// over the parameters and rpm run through the forward model, one Gaussian-process emulator per
/// output (angle, active layer, u_t at each target r/R), scored on a held-out design, then
/// adaptive-Metropolis chains on the emulated posterior with and without the discrepancy scale.
/// Writes DIR/posterior.json, samples.csv, design.csv, emulator.json and corner.png.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "analytic_models.hpp"
#include "commands.hpp"
#include "fit_model.hpp"
#include "common/gnuplot.hpp"
#include "common/provenance.hpp"
#include "distributions.hpp"
#include "emulator.hpp"
#include "fit_spec.hpp"
#include "forward/drum_model.hpp"
#include "mcmc.hpp"
#include "common/progress.hpp"
#include "posterior.hpp"
#include "posterior_spec.hpp"
#include "sampling.hpp"
#include "common/input_error.hpp"
#include "scene/schema.hpp"
#include "targets.hpp"

namespace drumcal::app {

namespace {

namespace fs = std::filesystem;
namespace inv = drumcal::inverse;
using nlohmann::json;
using namespace drumcal::uq;

struct PosteriorCli {
  std::string spec;
  std::string out = "out/posterior";
  std::vector<std::string> sets;
  int threads = 0;
  bool quiet = false;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot read the fit spec");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// One emulated output: the angle, the active layer, or u_t at one r/R.
struct OutputDef {
  std::string name;
  enum Kind { kAngle, kActiveLayer, kProfile } kind;
  double r_over_R = 0;
};

/// Linear interpolation of a simulated profile at r/R; within 0.1 outside the simulated range the
/// end value (the rule of the fit's residuals, inverse/engine.cpp); further out NaN.
double profile_at(std::vector<ProfileSample> p, double r) {
  if (p.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(p.begin(), p.end(), [](const ProfileSample& a, const ProfileSample& b) { return a.r_over_R < b.r_over_R; });
  if (r < p.front().r_over_R - 0.1 || r > p.back().r_over_R + 0.1) return std::numeric_limits<double>::quiet_NaN();
  if (r <= p.front().r_over_R) return p.front().u_t;
  if (r >= p.back().r_over_R) return p.back().u_t;
  auto it = std::lower_bound(p.begin(), p.end(), r, [](const ProfileSample& s, double v) { return s.r_over_R < v; });
  const auto& b = *it;
  const auto& a = *(it - 1);
  return a.u_t + (r - a.r_over_R) / (b.r_over_R - a.r_over_R) * (b.u_t - a.u_t);
}

std::vector<double> outputs_of(const CaseResult& r, const std::vector<OutputDef>& defs) {
  std::vector<double> y;
  for (const auto& d : defs) {
    if (d.kind == OutputDef::kAngle) y.push_back(r.angle_of_repose_deg);
    else if (d.kind == OutputDef::kActiveLayer) y.push_back(r.active_layer_thickness_m);
    else y.push_back(profile_at(r.profile, d.r_over_R));
  }
  return y;
}

/// The chain coordinate of a parameter: log(value) on a log scale, the value otherwise.
double to_chain(const inv::ParameterSpec& p, double x) { return p.scale == inv::Scale::kLog ? std::log(x) : x; }
double from_chain(const inv::ParameterSpec& p, double w) { return p.scale == inv::Scale::kLog ? std::exp(w) : w; }

struct DesignRun {
  std::vector<double> inputs;   // n x (k + 1): chain coordinates and rpm
  std::vector<std::vector<double>> outputs;
  std::vector<bool> ok;
  std::vector<std::string> reason;
};

/// Runs the unit design `u` (n x (k + 1)) mapped to the parameter box and [rpm_lo, rpm_hi].
DesignRun run_design(const std::vector<double>& u, long n, const inv::FitSpec& spec,
                     const ForwardModel& model, const std::vector<OutputDef>& defs, double rpm_lo,
                     double rpm_hi, const std::string& label, bool quiet) {
  const int k = static_cast<int>(spec.parameters.size());
  DesignRun d;
  std::vector<Case> cases;
  for (long i = 0; i < n; ++i) {
    Case c;
    for (int j = 0; j < k; ++j) {
      const auto& p = spec.parameters[j];
      const double w = to_chain(p, p.lo) + u[i * (k + 1) + j] * (to_chain(p, p.hi) - to_chain(p, p.lo));
      d.inputs.push_back(w);
      c.parameters[p.key] = from_chain(p, w);
    }
    c.rpm = rpm_lo + u[i * (k + 1) + k] * (rpm_hi - rpm_lo);
    d.inputs.push_back(c.rpm);
    cases.push_back(c);
  }
  ProgressLine progress(label, static_cast<double>(n), "runs");
  progress.set_enabled(!quiet);
  const int batch = std::max(1, spec.threads);
  for (long i0 = 0; i0 < n; i0 += batch) {
    const std::vector<Case> part(cases.begin() + i0, cases.begin() + std::min<long>(n, i0 + batch));
    for (const CaseResult& r : model.evaluate(part, spec.fidelity, spec.threads)) {
      std::vector<double> y = outputs_of(r, defs);
      bool ok = r.ok;
      std::string why = r.reason;
      for (std::size_t o = 0; ok && o < y.size(); ++o)
        if (!std::isfinite(y[o])) {
          ok = false;
          why = "output " + defs[o].name + " not finite";
        }
      d.outputs.push_back(y);
      d.ok.push_back(ok);
      d.reason.push_back(why);
    }
    progress.update(static_cast<double>(std::min<long>(n, i0 + batch)));
  }
  progress.finish();
  return d;
}

/// The usable points of a design for output o: inputs (m x (k+1)) and values.
void usable(const DesignRun& d, int dim, std::size_t o, std::vector<double>& x, std::vector<double>& y) {
  x.clear();
  y.clear();
  for (std::size_t i = 0; i < d.ok.size(); ++i) {
    if (!d.ok[i]) continue;
    x.insert(x.end(), d.inputs.begin() + static_cast<long>(i) * dim, d.inputs.begin() + static_cast<long>(i + 1) * dim);
    y.push_back(d.outputs[i][o]);
  }
}

/// One observed value: output `output` at speed `speed` (index into spec.speeds).
struct Observation {
  std::size_t speed, output;
  double y, sigma;
  std::string name;
};

json summary_of(const McmcResult& r, const std::vector<std::string>& names,
                const std::vector<const inv::ParameterSpec*>& params) {
  // Draws in the chain coordinates; summaries in the parameters' own units.
  json out = json::array();
  const int d = r.dim;
  std::vector<std::vector<double>> values(d);
  for (int j = 0; j < d; ++j) {
    values[j] = r.parameter(j);
    if (j < static_cast<int>(params.size()) && params[j])
      for (double& v : values[j]) v = from_chain(*params[j], v);
  }
  for (int j = 0; j < d; ++j) {
    const auto& v = values[j];
    double m = 0;
    for (double x : v) m += x / static_cast<double>(v.size());
    double s2 = 0;
    for (double x : v) s2 += (x - m) * (x - m) / static_cast<double>(v.size() - 1);
    out.push_back({{"key", names[j]},
                   {"mean", m},
                   {"sd", std::sqrt(s2)},
                   {"q05", sample_quantile(v, 0.05)},
                   {"q50", sample_quantile(v, 0.50)},
                   {"q95", sample_quantile(v, 0.95)},
                   {"rhat", r.diagnostics[j].rhat},
                   {"ess_bulk", r.diagnostics[j].ess_bulk},
                   {"ess_tail", r.diagnostics[j].ess_tail}});
  }
  return out;
}

json correlation_of(const McmcResult& r) {
  const std::vector<double> c = r.covariance();
  const int d = r.dim;
  json m = json::array();
  for (int a = 0; a < d; ++a) {
    json row = json::array();
    for (int b = 0; b < d; ++b) row.push_back(c[a * d + b] / std::sqrt(c[a * d + a] * c[b * d + b]));
    m.push_back(row);
  }
  return m;
}

bool converged(const McmcResult& r, double& max_rhat, double& min_ess) {
  max_rhat = 0;
  min_ess = std::numeric_limits<double>::infinity();
  for (const auto& d : r.diagnostics) {
    max_rhat = std::max(max_rhat, d.rhat);
    min_ess = std::min({min_ess, d.ess_bulk, d.ess_tail});
  }
  return max_rhat <= 1.01 && min_ess >= 1000;
}

/// Corner plot: histograms on the diagonal, scatter of (at most 3000) draws below it.
void write_corner(const std::string& dir, const McmcResult& r, const std::vector<std::string>& names,
                  const std::vector<const inv::ParameterSpec*>& params) {
  if (!gnuplot_available()) return;
  const int d = r.dim;
  const long total = static_cast<long>(r.chains) * r.draws;
  const long stride = std::max(1L, total / 3000);
  {
    std::ofstream f(dir + "/corner.dat");
    f << std::setprecision(10);
    for (long i = 0; i < total; i += stride) {
      for (int j = 0; j < d; ++j) {
        double v = r.samples[static_cast<std::size_t>(i) * d + j];
        if (j < static_cast<int>(params.size()) && params[j]) v = from_chain(*params[j], v);
        f << (j ? " " : "") << v;
      }
      f << "\n";
    }
  }
  const int px = 260 * d;
  std::ostringstream gp;
  gp << "set terminal " << gnuplot_png_terminal() << " size " << px << "," << px << " font ',8'\n"
     << "set output 'corner.png.tmp'\n"
     << "set multiplot layout " << d << "," << d << " title 'posterior draws (" << r.chains
     << " chains x " << r.draws << ")'\n"
     << "unset key\nset tics out nomirror\n";
  for (int a = 0; a < d; ++a) {
    for (int b = 0; b < d; ++b) {
      const bool logx = b < static_cast<int>(params.size()) && params[b] && params[b]->scale == inv::Scale::kLog;
      const bool logy = a < static_cast<int>(params.size()) && params[a] && params[a]->scale == inv::Scale::kLog;
      gp << (logx ? "set logscale x\n" : "unset logscale x\n");
      gp << "set xlabel '" << (a == d - 1 ? names[b] : "") << "' noenhanced\n";
      if (a == b) {
        gp << "unset logscale y\nset ylabel ''\nset style fill solid 0.5\n"
           << "stats 'corner.dat' using " << b + 1 << " nooutput\n"
           << (logx ? "bw = (log(STATS_max) - log(STATS_min)) / 30.0\n"
                      "plot 'corner.dat' using (exp(bw*floor(log($" + std::to_string(b + 1) +
                          ")/bw)+bw/2)):(1.0) smooth frequency with boxes lc rgb '#4060a0'\n"
                    : "bw = (STATS_max - STATS_min) / 30.0\n"
                      "plot 'corner.dat' using (bw*floor($" + std::to_string(b + 1) +
                          "/bw)+bw/2):(1.0) smooth frequency with boxes lc rgb '#4060a0'\n");
      } else if (b < a) {
        gp << (logy ? "set logscale y\n" : "unset logscale y\n")
           << "set ylabel '" << (b == 0 ? names[a] : "") << "' noenhanced\n"
           << "plot 'corner.dat' using " << b + 1 << ":" << a + 1
           << " with dots lc rgb '#203060'\n";
      } else {
        gp << "set multiplot next\n";
      }
    }
  }
  gp << "unset multiplot\n";
  // corner.gp names its files relative to the folder (remade there with `gnuplot corner.gp`).
  std::ofstream(dir + "/corner.gp") << gp.str();
  finish_png(dir + "/corner.gp", dir + "/corner.png.tmp", dir + "/corner.png");
}

/// Posterior-predictive band of one scalar output over rpm: for each of (at most 2000) thinned
/// draws theta_s, y = m(theta_s, rpm) + s(theta_s, rpm) z1 [+ tau_s sigma(rpm) z2], z ~ N(0, 1)
/// (emulator uncertainty, and the discrepancy with the sigma of the nearest target speed).
struct Band {
  std::vector<double> rpm, q05, q50, q95;
};
Band predictive_band(const McmcResult& r, int k, bool with_tau, const GaussianProcess& gp,
                     const std::vector<double>& rpms,
                     const std::vector<double>& target_rpm, const std::vector<double>& target_sigma,
                     std::uint64_t seed) {
  Band b;
  const long total = static_cast<long>(r.chains) * r.draws;
  const long stride = std::max(1L, total / 2000);
  std::mt19937_64 rng(seed);
  std::vector<double> in(k + 1);
  for (double rpm : rpms) {
    double sigma = 0, best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < target_rpm.size(); ++i)
      if (std::abs(target_rpm[i] - rpm) < best) {
        best = std::abs(target_rpm[i] - rpm);
        sigma = target_sigma[i];
      }
    std::vector<double> y;
    for (long i = 0; i < total; i += stride) {
      for (int j = 0; j < k; ++j) in[j] = r.samples[static_cast<std::size_t>(i) * r.dim + j];
      in[k] = rpm;
      double m = 0, v = 0;
      gp.predict(in, m, v);
      double yy = m + std::sqrt(v) * standard_normal_quantile(uniform01(rng));
      if (with_tau) yy += r.samples[static_cast<std::size_t>(i) * r.dim + k] * sigma * standard_normal_quantile(uniform01(rng));
      y.push_back(yy);
    }
    b.rpm.push_back(rpm);
    b.q05.push_back(sample_quantile(y, 0.05));
    b.q50.push_back(sample_quantile(y, 0.50));
    b.q95.push_back(sample_quantile(y, 0.95));
  }
  return b;
}

/// Replaces `out` by the complete folder `tmp` (the previous run stays until the rename).
void publish_folder(const std::string& tmp, const std::string& out) {
  const fs::path o(out);
  const fs::path old = o.string() + ".old." + std::to_string(::getpid());
  if (fs::exists(o)) fs::rename(o, old);
  fs::rename(tmp, o);
  if (fs::exists(old)) fs::remove_all(old);
}

int run_posterior(const PosteriorCli& cli) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string text = read_file(cli.spec);
  const std::string base_dir = fs::path(cli.spec).parent_path().string();
  inv::FitSpec spec = inv::parse_fit_spec(blank_posterior_table(text), cli.spec, base_dir);
  for (const auto& kv : cli.sets) spec.model_overrides.push_back(inv::split_override(kv, "--set"));
  if (cli.threads > 0) spec.threads = cli.threads;
  std::vector<std::string> keys;
  for (std::size_t i = 0; i < spec.parameters.size(); ++i) {
    const auto& p = spec.parameters[i];
    if (p.per_speed)
      throw_input_error(cli.spec, p.line, "parameter[" + std::to_string(i) + "].per_speed",
                        "per-speed parameters are not supported by drumcal posterior (allowed: shared = true)");
    keys.push_back(p.key);
  }
  const PosteriorSpec ps = parse_posterior_spec(text, cli.spec, keys);
  const inv::Targets targets = inv::load_targets(spec.targets_file);
  const std::string speeds_key = input_location(cli.spec, spec.targets_file_line, "targets.speeds");
  std::vector<const inv::SpeedTarget*> at;
  for (double rpm : spec.speeds) at.push_back(&targets.at(rpm, speeds_key));

  // Priors on the parameters' own values; the chains run in the chain coordinates.
  std::vector<Prior> priors;
  for (std::size_t i = 0; i < spec.parameters.size(); ++i) {
    const auto& p = spec.parameters[i];
    Prior pr = Prior::uniform(p.lo, p.hi);
    for (const auto& np : ps.priors) {
      if (np.key != p.key) continue;
      if (np.kind == "normal") pr = Prior::normal(np.mu, np.sigma, p.lo, p.hi);
      if (np.kind == "lognormal") {
        if (!(p.lo > 0))
          throw_input_error(cli.spec, np.line, "posterior.prior.kind",
                            "a lognormal prior needs bounds > 0 for '" + p.key + "' (allowed: normal, uniform)");
        pr = Prior::lognormal(np.mu, np.sigma, p.lo, p.hi);
      }
    }
    priors.push_back(pr);
  }

  // Outputs: angle, active layer, u_t at each distinct target r/R (weights > 0 select them).
  std::vector<OutputDef> defs;
  if (spec.weight_angle > 0) defs.push_back({"angle_of_repose_deg", OutputDef::kAngle, 0});
  if (spec.weight_active_layer > 0) defs.push_back({"active_layer_m", OutputDef::kActiveLayer, 0});
  if (spec.weight_profile > 0) {
    std::vector<double> rs;
    for (const auto* s : at)
      for (const auto& pt : s->profile)
        if (std::none_of(rs.begin(), rs.end(), [&](double r) { return std::abs(r - pt.r_over_R) < 1e-9; }))
          rs.push_back(pt.r_over_R);
    std::sort(rs.begin(), rs.end());
    for (double r : rs) {
      std::ostringstream n;
      n << "u_t[r/R=" << std::setprecision(4) << r << "]";
      defs.push_back({n.str(), OutputDef::kProfile, r});
    }
  }
  std::vector<Observation> obs;
  for (std::size_t s = 0; s < at.size(); ++s)
    for (std::size_t o = 0; o < defs.size(); ++o) {
      const auto* t = at[s];
      std::ostringstream n;
      n << defs[o].name << "@" << spec.speeds[s] << "rpm";
      if (defs[o].kind == OutputDef::kAngle && std::isfinite(t->angle_deg))
        obs.push_back({s, o, t->angle_deg, t->angle_sigma_deg, n.str()});
      if (defs[o].kind == OutputDef::kActiveLayer) {
        if (!t->active_layer_m || !t->active_layer_sigma_m)
          throw_input_error(spec.targets_file, t->line, "active_layer_m",
                            "missing at " + std::to_string(spec.speeds[s]) + " rpm, needed since weights.active_layer > 0");
        obs.push_back({s, o, *t->active_layer_m, *t->active_layer_sigma_m, n.str()});
      }
      if (defs[o].kind == OutputDef::kProfile)
        for (const auto& pt : t->profile)
          if (std::abs(pt.r_over_R - defs[o].r_over_R) < 1e-9) obs.push_back({s, o, pt.u_t, pt.sigma, n.str()});
    }
  if (obs.empty())
    throw_input_error(cli.spec, 0, "weights", "no target is selected (allowed: a weight > 0 with targets)");

  auto model = build_model(spec);
  // The rule of `drumcal fit`: a drum parameter is a float scene key whose allowed range holds its
  // bounds (the design evaluates points up to the bounds); an analytic model lists its keys.
  for (std::size_t i = 0; i < spec.parameters.size(); ++i) {
    const auto& p = spec.parameters[i];
    const std::string key = "parameter[" + std::to_string(i) + "].key";
    if (spec.model == "drum") {
      const KeyInfo* ki = find_key(p.key);
      if (!ki)
        throw_input_error(cli.spec, p.line, key, "'" + p.key + "' is not a scene key (did you mean '" +
                                                     nearest_key(p.key) + "'? 'drumcal keys' lists all)");
      if (ki->type != KeyType::kFloat)
        throw_input_error(cli.spec, p.line, key, "'" + p.key + "' is a " + ki->type_name() +
                                                     " key; only float scene keys can be calibrated");
      if (!ki->in_range(p.lo) || !ki->in_range(p.hi))
        throw_input_error(cli.spec, p.line, "parameter[" + std::to_string(i) + "].bounds",
                          "[" + format_double(p.lo) + ", " + format_double(p.hi) + "] leaves the allowed range of '" +
                              p.key + "' " + ki->range_text());
      continue;
    }
    const auto mk = model->parameter_keys();
    if (!mk.empty() && std::find(mk.begin(), mk.end(), p.key) == mk.end()) {
      std::string list;
      for (const auto& k2 : mk) list += (list.empty() ? "" : ", ") + k2;
      throw_input_error(cli.spec, p.line, key,
                        "'" + p.key + "' is not a parameter of model " + model->name() + " (allowed: " + list + ")");
    }
  }
  const std::string tmp = cli.out + ".tmp." + std::to_string(::getpid());
  try {
    fs::create_directories(tmp);
  } catch (const std::exception& e) {
    throw InputError(std::string("--out: cannot create ") + tmp + ": " + e.what());
  }
  // The temporary folder goes away on any error; publish_folder renames it when complete.
  struct TmpGuard {
    std::string path;
    ~TmpGuard() {
      std::error_code ec;
      if (!path.empty()) fs::remove_all(path, ec);
    }
  } guard{tmp};

  // 1. Designs: training and held-out, Latin hypercubes over the chain coordinates and rpm.
  const int k = static_cast<int>(spec.parameters.size());
  const int dim = k + 1;
  const double rpm_lo = *std::min_element(spec.speeds.begin(), spec.speeds.end());
  double rpm_hi = *std::max_element(spec.speeds.begin(), spec.speeds.end());
  if (rpm_hi - rpm_lo < 1e-9) rpm_hi = rpm_lo + 1e-6;  // one speed: rpm is constant, kept as a dummy
  const DesignRun train = run_design(unit_design(Sequence::kLatinHypercube, Scramble::kNone, ps.design_points, dim, ps.seed),
                                     ps.design_points, spec, *model, defs, rpm_lo, rpm_hi, "design", cli.quiet);
  DesignRun valid;
  if (ps.validation_points > 0)
    valid = run_design(unit_design(Sequence::kLatinHypercube, Scramble::kNone, ps.validation_points, dim, mix_seed(ps.seed, 1)),
                       ps.validation_points, spec, *model, defs, rpm_lo, rpm_hi, "validation", cli.quiet);
  const auto failed = [](const DesignRun& d) { return std::count(d.ok.begin(), d.ok.end(), false); };

  // 2. Emulators.
  GpOptions go;
  go.kernel = ps.kernel;
  go.fit_nugget = ps.fit_nugget;
  go.seed = ps.seed;
  std::vector<GaussianProcess> gps;
  json emu_scores = json::array();
  json emu_json = json::object();
  json inputs = json::array();
  for (const auto& p : spec.parameters) inputs.push_back(p.scale == inv::Scale::kLog ? "log(" + p.key + ")" : p.key);
  inputs.push_back("rpm");
  emu_json["inputs"] = inputs;
  emu_json["outputs"] = json::array();
  double min_q2 = std::numeric_limits<double>::infinity();
  for (std::size_t o = 0; o < defs.size(); ++o) {
    std::vector<double> x, y;
    usable(train, dim, o, x, y);
    if (static_cast<int>(y.size()) < std::max(3, dim + 1))
      throw std::runtime_error("design: only " + std::to_string(y.size()) + " of " + std::to_string(ps.design_points) +
                               " runs succeeded; too few to fit an emulator");
    gps.push_back(GaussianProcess::fit(x, y, dim, go));
    json sc = {{"output", defs[o].name}, {"training_points", y.size()},
               {"length_scales", gps.back().length_scales()}, {"nugget", gps.back().nugget()}};
    std::vector<double> vx, vy;
    if (ps.validation_points > 0) usable(valid, dim, o, vx, vy);
    if (vy.size() >= 2) {
      const ValidationScores s = validate(gps.back(), vx, vy);
      sc["q2"] = s.q2;
      sc["rmse"] = s.rmse;
      sc["validation_points"] = s.points;
      min_q2 = std::min(min_q2, s.q2);
    }
    emu_scores.push_back(sc);
    json g = gps.back().to_json();
    g["name"] = defs[o].name;
    emu_json["outputs"].push_back(g);
  }
  {
    std::ofstream f(tmp + "/emulator.json");
    f << emu_json.dump(1) << "\n";
  }
  {
    std::ofstream f(tmp + "/design.csv");
    f << std::setprecision(10) << "set";
    for (const auto& i : inputs) f << "," << i.get<std::string>();
    for (const auto& d : defs) f << "," << d.name;
    f << ",ok,reason\n";
    for (const DesignRun* d : std::vector<const DesignRun*>{&train, &valid})
      for (std::size_t i = 0; i < d->ok.size(); ++i) {
        f << (d == &train ? "training" : "validation");
        for (int j = 0; j < dim; ++j) f << "," << d->inputs[i * dim + j];
        for (double v : d->outputs[i]) f << "," << v;
        f << "," << (d->ok[i] ? 1 : 0) << ",\"" << d->reason[i] << "\"\n";
      }
  }

  // 3. Posterior on the emulator.
  PosteriorModel pm;
  pm.priors.clear();
  for (std::size_t j = 0; j < priors.size(); ++j) pm.priors.push_back(priors[j]);
  for (const auto& ob : obs) {
    pm.likelihood.observed.push_back(ob.y);
    pm.likelihood.sigma.push_back(ob.sigma);
  }
  pm.predict = [&](const std::vector<double>& x_values) {
    Prediction p;
    std::vector<double> in(dim);
    for (int j = 0; j < k; ++j) in[j] = to_chain(spec.parameters[j], x_values[j]);
    for (const auto& ob : obs) {
      in[k] = spec.speeds[ob.speed];
      double m = 0, v = 0;
      gps[ob.output].predict(in, m, v);
      p.mean.push_back(m);
      p.variance.push_back(v);
    }
    return p;
  };
  pm.discrepancy_prior = Prior::uniform(0.0, ps.discrepancy_max);
  // log density in the chain coordinates: log p(x) + log |dx/dw| (= w for a log-scale parameter).
  const auto log_density = [&](const std::vector<double>& w) {
    std::vector<double> state(w.size());
    double jac = 0;
    for (std::size_t j = 0; j < w.size(); ++j) {
      if (j < static_cast<std::size_t>(k)) {
        state[j] = from_chain(spec.parameters[j], w[j]);
        if (spec.parameters[j].scale == inv::Scale::kLog) jac += w[j];
      } else {
        state[j] = w[j];
      }
    }
    return pm.log_posterior(state) + jac;
  };
  auto run_chains = [&](bool with_discrepancy) {
    pm.discrepancy = with_discrepancy;
    McmcOptions mo;
    mo.chains = ps.chains;
    mo.burn_in = ps.burn_in;
    mo.draws = ps.draws;
    mo.seed = mix_seed(ps.seed, with_discrepancy ? 2 : 3);
    ProgressLine progress(with_discrepancy ? "chains (with discrepancy)" : "chains (no discrepancy)",
                          static_cast<double>(ps.chains) * ps.draws, "draws");
    progress.set_enabled(!cli.quiet);
    mo.progress = [&](int c, long done, long) { progress.update(static_cast<double>(c) * ps.draws + done); };
    mo.progress_every = 2000;
    // Dispersed starts: uniform on the bounds (and tau in [0, min(3, max)]).
    std::mt19937_64 rng(mix_seed(ps.seed, 4));
    std::vector<std::vector<double>> starts;
    std::vector<double> sd;
    for (const auto& p : spec.parameters) sd.push_back(0.05 * (to_chain(p, p.hi) - to_chain(p, p.lo)));
    if (with_discrepancy) sd.push_back(0.05 * std::min(3.0, ps.discrepancy_max));
    for (int c = 0; c < ps.chains; ++c) {
      std::vector<double> s;
      for (int attempt = 0; attempt < 1000; ++attempt) {
        s.clear();
        for (const auto& p : spec.parameters)
          s.push_back(to_chain(p, p.lo) + (0.05 + 0.9 * uniform01(rng)) * (to_chain(p, p.hi) - to_chain(p, p.lo)));
        if (with_discrepancy) s.push_back((0.05 + 0.9 * uniform01(rng)) * std::min(3.0, ps.discrepancy_max));
        if (std::isfinite(log_density(s))) break;
      }
      starts.push_back(s);
    }
    McmcResult r = adaptive_metropolis(log_density, starts, sd, mo);
    progress.finish();
    return r;
  };
  const McmcResult main_run = run_chains(ps.discrepancy);
  McmcResult other_run;
  if (ps.discrepancy) other_run = run_chains(false);

  std::vector<std::string> names = keys;
  std::vector<const inv::ParameterSpec*> pptr;
  for (const auto& p : spec.parameters) pptr.push_back(&p);
  if (ps.discrepancy) names.push_back("discrepancy_tau");

  // 4. Check of the emulator at posterior draws against the forward model.
  json check = json::array();
  int within2 = 0, checked = 0;
  if (ps.check_draws > 0) {
    std::vector<Case> cases;
    std::vector<std::vector<double>> ins;
    const long total = static_cast<long>(main_run.chains) * main_run.draws;
    for (int i = 0; i < ps.check_draws; ++i) {
      const long idx = (static_cast<long>(i) * total) / ps.check_draws + total / (2 * ps.check_draws);
      for (double rpm : spec.speeds) {
        Case c;
        std::vector<double> in(dim);
        for (int j = 0; j < k; ++j) {
          in[j] = main_run.samples[static_cast<std::size_t>(idx) * main_run.dim + j];
          c.parameters[spec.parameters[j].key] = from_chain(spec.parameters[j], in[j]);
        }
        in[k] = rpm;
        c.rpm = rpm;
        cases.push_back(c);
        ins.push_back(in);
      }
    }
    ProgressLine progress("check at posterior draws", static_cast<double>(cases.size()), "runs");
    progress.set_enabled(!cli.quiet);
    std::vector<CaseResult> res;
    const int batch = std::max(1, spec.threads);
    for (std::size_t i0 = 0; i0 < cases.size(); i0 += batch) {
      const std::vector<Case> part(cases.begin() + static_cast<long>(i0),
                                   cases.begin() + static_cast<long>(std::min(cases.size(), i0 + batch)));
      for (auto& r : model->evaluate(part, spec.fidelity, spec.threads)) res.push_back(r);
      progress.update(static_cast<double>(res.size()));
    }
    progress.finish();
    for (std::size_t i = 0; i < res.size(); ++i) {
      if (!res[i].ok) continue;
      const std::vector<double> y = outputs_of(res[i], defs);
      for (std::size_t o = 0; o < defs.size(); ++o) {
        if (!std::isfinite(y[o])) continue;
        double m = 0, v = 0;
        gps[o].predict(ins[i], m, v);
        const double z = (y[o] - m) / std::sqrt(std::max(v, 1e-300));
        ++checked;
        if (std::abs(z) <= 2) ++within2;
        if (defs[o].kind != OutputDef::kProfile)
          check.push_back({{"output", defs[o].name}, {"rpm", res[i].rpm}, {"forward", y[o]}, {"emulator", m},
                           {"emulator_sd", std::sqrt(v)}, {"z", z}});
      }
    }
  }

  // 5. Outputs.
  double max_rhat = 0, min_ess = 0;
  const bool ok = converged(main_run, max_rhat, min_ess);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  json j;
  j["spec"] = cli.spec;
  j["title"] = spec.title;
  j["model"] = model->name();
  j["targets"] = spec.targets_file;
  j["speeds"] = spec.speeds;
  json pri = json::array();
  for (std::size_t i = 0; i < priors.size(); ++i) pri.push_back({{"key", keys[i]}, {"prior", priors[i].describe()}});
  j["priors"] = pri;
  j["observations"] = json::array();
  for (const auto& ob : obs) j["observations"].push_back({{"name", ob.name}, {"value", ob.y}, {"sigma", ob.sigma}});
  j["parameters"] = summary_of(main_run, names, pptr);
  j["correlation"] = correlation_of(main_run);
  j["discrepancy"] = ps.discrepancy ? "scale (tau jointly estimated, uniform(0, " + std::to_string(ps.discrepancy_max) + "), in units of each sigma)" : "none";
  if (ps.discrepancy) j["without_discrepancy"] = {{"parameters", summary_of(other_run, keys, pptr)}};
  j["diagnostics"] = {{"chains", ps.chains}, {"burn_in", ps.burn_in}, {"draws", ps.draws},
                      {"acceptance", main_run.acceptance}, {"max_rhat", max_rhat}, {"min_ess", min_ess},
                      {"converged", ok}, {"rule", "R-hat <= 1.01 and ESS (bulk and tail) >= 1000 for every parameter"}};
  j["emulator"] = {{"kernel", ps.kernel == Kernel::kMatern52 ? "matern52" : "squared_exponential"},
                   {"nugget", ps.fit_nugget ? "fit" : "fixed"},
                   {"design_points", ps.design_points}, {"design_failed", failed(train)},
                   {"validation_points", ps.validation_points}, {"validation_failed", failed(valid)},
                   {"outputs", emu_scores}};
  if (std::isfinite(min_q2)) j["emulator"]["min_q2"] = min_q2;
  if (ps.check_draws > 0)
    j["check"] = {{"draws", ps.check_draws}, {"values_checked", checked}, {"within_2_sd", within2},
                  {"scalar_outputs", check}};
  // Posterior-predictive bands of the scalar outputs over the emulator's rpm range.
  json bands = json::array();
  std::vector<double> rpms;
  for (int i = 0; i <= 40; ++i) rpms.push_back(rpm_lo + (rpm_hi - rpm_lo) * i / 40.0);
  std::ofstream bands_csv(tmp + "/bands.csv");
  bands_csv << std::setprecision(8) << "output,discrepancy,rpm,q05,q50,q95\n";
  for (std::size_t o = 0; o < defs.size(); ++o) {
    if (defs[o].kind == OutputDef::kProfile) continue;
    std::vector<double> trpm, tsig, tval;
    for (const auto& ob : obs)
      if (ob.output == o) {
        trpm.push_back(spec.speeds[ob.speed]);
        tsig.push_back(ob.sigma);
        tval.push_back(ob.y);
      }
    for (int with : {1, 0}) {
      if (with && !ps.discrepancy) continue;
      const McmcResult& run = with || !ps.discrepancy ? main_run : other_run;
      const Band b = predictive_band(run, k, with == 1, gps[o], rpms, trpm, tsig, mix_seed(ps.seed, 10 + o));
      for (std::size_t i = 0; i < b.rpm.size(); ++i)
        bands_csv << defs[o].name << "," << (with ? "with" : "without") << "," << b.rpm[i] << "," << b.q05[i] << ","
                  << b.q50[i] << "," << b.q95[i] << "\n";
      // The band at each target speed, next to the target.
      json at_targets = json::array();
      for (std::size_t t = 0; t < trpm.size(); ++t) {
        const Band bt = predictive_band(run, k, with == 1, gps[o], {trpm[t]}, trpm, tsig, mix_seed(ps.seed, 20 + o));
        at_targets.push_back({{"rpm", trpm[t]}, {"target", tval[t]}, {"sigma", tsig[t]},
                              {"q05", bt.q05[0]}, {"q50", bt.q50[0]}, {"q95", bt.q95[0]}});
      }
      bands.push_back({{"output", defs[o].name}, {"discrepancy", with == 1}, {"at_targets", at_targets}});
    }
  }
  bands_csv.close();
  if (gnuplot_available()) {
    // One panel per scalar output: the bands with and without the discrepancy and the targets.
    std::ofstream tf(tmp + "/band_targets.dat");
    for (const auto& ob : obs)
      if (defs[ob.output].kind != OutputDef::kProfile)
        tf << defs[ob.output].name << "," << spec.speeds[ob.speed] << "," << ob.y << "," << ob.sigma << "\n";
    tf.close();
    int panels = 0;
    for (const auto& d : defs) panels += d.kind != OutputDef::kProfile ? 1 : 0;
    std::ostringstream gp;
    gp << "set terminal " << gnuplot_png_terminal() << " size 700," << 420 * panels << "\n"
       << "set output 'bands.png.tmp'\nset datafile separator ','\nset multiplot layout " << panels << ",1\n"
       << "set key top left\nset xlabel 'rpm'\nset style fill transparent solid 0.3 noborder\n";
    for (const auto& d : defs) {
      if (d.kind == OutputDef::kProfile) continue;
      gp << "set ylabel '" << d.name << "' noenhanced\n"
         << "plot 'bands.csv' using ($3):(strcol(1) eq '" << d.name << "' && strcol(2) eq 'with' ? $4 : NaN):($6) "
            "with filledcurves lc rgb '#e0a040' title '90 % predictive, with discrepancy', "
         << "'' using ($3):(strcol(1) eq '" << d.name << "' && strcol(2) eq 'without' ? $4 : NaN):($6) "
            "with filledcurves lc rgb '#4060a0' title '90 % predictive, emulator only', "
         << "'' using ($3):(strcol(1) eq '" << d.name << "' && strcol(2) eq 'without' ? $5 : NaN) with lines lc rgb '#203060' title 'median', "
         << "'band_targets.dat' using ($2):(strcol(1) eq '" << d.name << "' ? $3 : NaN):($4) "
            "with yerrorbars pt 7 lc rgb 'black' title 'targets'\n";
    }
    gp << "unset multiplot\n";
    std::ofstream(tmp + "/bands.gp") << gp.str();
    finish_png(tmp + "/bands.gp", tmp + "/bands.png.tmp", tmp + "/bands.png");
  }
  j["predictive_bands"] = {{"file", "bands.csv"},
                           {"rule", "5/50/95 % of emulator mean + emulator sd z1 (+ tau sigma z2 with the discrepancy)"},
                           {"outputs", bands}};
  j["wall_time_s"] = wall;
  std::vector<std::pair<std::string, std::string>> in_files = {{"fit_spec", cli.spec}, {"targets", spec.targets_file}};
  if (!spec.base_scene.empty()) in_files.emplace_back("base_scene", spec.base_scene);
  j["provenance"] = provenance_json(file_hashes(in_files));
  {
    std::ofstream f(tmp + "/posterior.json");
    f << j.dump(2) << "\n";
  }
  {
    std::ofstream f(tmp + "/samples.csv");
    f << std::setprecision(10) << "chain,draw";
    for (const auto& n : names) f << "," << n;
    f << ",log_posterior\n";
    for (int c = 0; c < main_run.chains; ++c)
      for (long t = 0; t < main_run.draws; ++t) {
        f << c << "," << t;
        for (int p = 0; p < main_run.dim; ++p)
          f << "," << (p < k ? from_chain(spec.parameters[p], main_run.at(c, t, p)) : main_run.at(c, t, p));
        f << "," << main_run.log_density[static_cast<std::size_t>(c) * main_run.draws + t] << "\n";
      }
  }
  write_corner(tmp, main_run, names, pptr);
  publish_folder(tmp, cli.out);
  guard.path.clear();

  if (!cli.quiet) {
    std::cout << "drumcal posterior " << cli.spec << "  (" << model->name() << ")\n";
    std::cout << "  emulator: " << defs.size() << " outputs, " << ps.design_points - failed(train) << " training runs";
    if (std::isfinite(min_q2)) std::cout << ", min held-out Q2 " << std::setprecision(4) << min_q2;
    std::cout << "\n";
    std::cout << std::setprecision(5);
    for (const auto& p : j["parameters"])
      std::cout << "  " << std::left << std::setw(28) << p["key"].get<std::string>() << std::right
                << " mean " << std::setw(10) << p["mean"].get<double>() << "  90% [" << p["q05"].get<double>()
                << ", " << p["q95"].get<double>() << "]  R-hat " << std::setprecision(4) << p["rhat"].get<double>()
                << "  ESS " << std::setprecision(5) << p["ess_bulk"].get<double>() << "\n";
    if (ps.check_draws > 0)
      std::cout << "  check: " << within2 << " of " << checked << " forward values within 2 emulator sd\n";
    std::cout << "  " << (ok ? "converged" : "NOT converged") << " (max R-hat " << std::setprecision(4) << max_rhat
              << ", min ESS " << std::setprecision(5) << min_ess << "); " << std::setprecision(3) << wall
              << " s; wrote " << cli.out << "/\n";
  }
  if (!ok) std::cerr << "drumcal: warning: chains not converged (R-hat <= 1.01 and ESS >= 1000 not met); raise posterior.draws\n";
  return 0;
}

}  // namespace

void register_posterior(CLI::App& app) {
  auto cli = std::make_shared<PosteriorCli>();
  auto* sub = app.add_subcommand("posterior",
                                 "Bayesian calibration of a fit spec's parameters: GP emulators on a Latin-hypercube "
                                 "design, MCMC with a discrepancy scale (docs/posterior.md)");
  sub->add_option("FITSPEC", cli->spec, "fit spec (TOML) with an optional [posterior] table")->required();
  sub->add_option("--out", cli->out, "output folder (replaced whole when the run completes)");
  sub->add_option("--set", cli->sets, "KEY=VALUE override of the model's base scene (repeatable)");
  sub->add_option("--threads", cli->threads, "threads of the forward runs (default: the spec's)")->check(CLI::Range(1, 1024));
  sub->add_flag("--quiet", cli->quiet, "no progress lines or summary");
  sub->callback([cli]() {
    const int rc = run_posterior(*cli);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace drumcal::app
