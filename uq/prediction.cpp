#include "prediction.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "sampling.hpp"
#include "study_spec.hpp"
#include "common/number_format.hpp"

namespace drumcal::uq {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string g(double v, int prec = 8) { return format_g_or_empty(v, prec); }

std::vector<double> profile_grid() {
  std::vector<double> r;
  for (int i = 0; i <= 16; ++i) r.push_back(0.2 + 0.05 * i);
  return r;
}

/// u_t of a profile at r (linear interpolation inside its range; NaN outside).
double profile_at(std::vector<ProfileSample> p, double r) {
  std::sort(p.begin(), p.end(), [](const ProfileSample& a, const ProfileSample& b) { return a.r_over_R < b.r_over_R; });
  if (p.empty() || r < p.front().r_over_R - 1e-12 || r > p.back().r_over_R + 1e-12) return kNaN;
  for (size_t i = 1; i < p.size(); ++i)
    if (r <= p[i].r_over_R) {
      const double w = (r - p[i - 1].r_over_R) / (p[i].r_over_R - p[i - 1].r_over_R);
      return p[i - 1].u_t + w * (p[i].u_t - p[i - 1].u_t);
    }
  return p.back().u_t;
}

}  // namespace

std::vector<std::vector<double>> fit_report_draws(const std::string& fit_json,
                                                  const std::vector<double>& fit_speeds,
                                                  long members, std::uint64_t seed) {
  StudySpec s;
  s.file = fit_json;
  s.model = ModelKind::kDrum;  // any model: only the fit report is read (no key checks)
  s.method = Method::kPropagation;
  s.fit_report = fit_json;
  s.fit_full_covariance = true;
  s.fit_clip = true;
  s.speeds_rpm = fit_speeds;
  const StudyInputs in = resolve_inputs(s, {});
  std::vector<std::vector<double>> out;
  if (members <= 0) return out;
  const std::vector<double> u =
      unit_design(Sequence::kLatinHypercube, Scramble::kNone, members, in.k(), seed);
  for (long i = 0; i < members; ++i) out.push_back(in.transform(&u[static_cast<size_t>(i) * in.k()]));
  return out;
}

std::vector<SpeedPrediction> run_prediction(const ForwardModel& model, const PredictionInput& in,
                                            int threads) {
  const size_t ns = in.rpms.size(), nm = in.members.size();
  std::vector<Case> cases;
  for (size_t m = 0; m <= nm; ++m)
    for (double rpm : in.rpms) {
      Case c;
      c.rpm = rpm;
      c.parameters = in.point(m == 0 ? in.nominal : in.members[m - 1], rpm);
      cases.push_back(std::move(c));
    }
  const std::vector<CaseResult> res = model.evaluate(cases, Fidelity{}, threads);
  const std::vector<double> grid = profile_grid();
  std::vector<SpeedPrediction> out(ns);
  for (size_t s = 0; s < ns; ++s) {
    SpeedPrediction& p = out[s];
    p.rpm = in.rpms[s];
    p.r_over_R = grid;
    const CaseResult& nom = res[s];
    p.nominal_ok = nom.ok;
    p.nominal_reason = nom.reason;
    p.angle_nominal = nom.ok ? nom.angle_of_repose_deg : kNaN;
    p.active_layer_nominal = nom.ok ? nom.active_layer_thickness_m : kNaN;
    for (double r : grid) p.profile_nominal.push_back(nom.ok ? profile_at(nom.profile, r) : kNaN);
    std::vector<double> angle, al;
    std::vector<std::vector<double>> prof(grid.size());
    for (size_t m = 1; m <= nm; ++m) {
      const CaseResult& c = res[m * ns + s];
      if (!c.ok) {
        ++p.members_failed;
        ++p.failure_reasons[c.reason.empty() ? "failed (no reason given)" : c.reason.substr(0, 200)];
        continue;
      }
      ++p.members_ok;
      angle.push_back(c.angle_of_repose_deg);
      al.push_back(c.active_layer_thickness_m);
      for (size_t i = 0; i < grid.size(); ++i) prof[i].push_back(profile_at(c.profile, grid[i]));
    }
    p.angle = summarize(angle);
    p.active_layer = summarize(al);
    for (auto& v : prof) p.profile.push_back(summarize(v));
  }
  return out;
}

std::string prediction_csv(const std::vector<SpeedPrediction>& p) {
  std::ostringstream os;
  os << "rpm,quantity,r_over_R,nominal,mean,std,q05,q50,q95,members_with_value,members_failed\n";
  auto row = [&](double rpm, const char* q, const std::string& r, double nominal, const Summary& s,
                 long failed) {
    const bool have = s.n > 0;
    os << g(rpm) << "," << q << "," << r << "," << g(nominal) << "," << (have ? g(s.mean) : "")
       << "," << (s.n > 1 ? g(s.std) : "") << "," << (have ? g(s.q05) : "") << ","
       << (have ? g(s.q50) : "") << "," << (have ? g(s.q95) : "") << "," << s.n << "," << failed
       << "\n";
  };
  for (const auto& s : p) {
    row(s.rpm, "angle_of_repose_deg", "", s.angle_nominal, s.angle, s.members_failed);
    row(s.rpm, "active_layer_m", "", s.active_layer_nominal, s.active_layer, s.members_failed);
    for (size_t i = 0; i < s.r_over_R.size(); ++i)
      row(s.rpm, "u_t_m_s", g(s.r_over_R[i], 4), s.profile_nominal[i], s.profile[i], s.members_failed);
  }
  return os.str();
}

}  // namespace drumcal::uq
