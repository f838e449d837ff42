#include "study.hpp"

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "common/provenance.hpp"
#include "estimators.hpp"
#include "common/atomic_file.hpp"
#include "common/gnuplot.hpp"
#include "sampling.hpp"
#include "common/input_error.hpp"
#include "common/number_format.hpp"

namespace drumcal::uq {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

namespace {

std::string fmt_g(double x, int prec = 10) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, x);
  return buf;
}

double profile_at(const std::vector<ProfileSample>& prof, double x, bool* found) {
  *found = false;
  if (prof.empty()) return NAN;
  std::vector<ProfileSample> p = prof;
  std::sort(p.begin(), p.end(), [](const auto& a, const auto& b) { return a.r_over_R < b.r_over_R; });
  if (x < p.front().r_over_R - 1e-12 || x > p.back().r_over_R + 1e-12) return NAN;
  for (size_t i = 0; i + 1 < p.size(); ++i) {
    if (x >= p[i].r_over_R - 1e-12 && x <= p[i + 1].r_over_R + 1e-12) {
      const double w = p[i + 1].r_over_R > p[i].r_over_R
                           ? (x - p[i].r_over_R) / (p[i + 1].r_over_R - p[i].r_over_R)
                           : 0.0;
      *found = std::isfinite(p[i].u_t) && std::isfinite(p[i + 1].u_t);
      return p[i].u_t + std::min(std::max(w, 0.0), 1.0) * (p[i + 1].u_t - p[i].u_t);
    }
  }
  *found = std::isfinite(p.back().u_t);
  return p.back().u_t;  // single point equal to x
}

ojson index_json(const SobolIndex& ix) {
  ojson o;
  o["S1"] = json_number<ojson>(ix.s1);
  o["S1_ci"] = {json_number<ojson>(ix.s1_lo), json_number<ojson>(ix.s1_hi)};
  o["ST"] = json_number<ojson>(ix.st);
  o["ST_ci"] = {json_number<ojson>(ix.st_lo), json_number<ojson>(ix.st_hi)};
  return o;
}

ojson summary_json(const Summary& s) {
  return ojson{{"n", s.n},         {"mean", json_number<ojson>(s.mean)}, {"std", json_number<ojson>(s.std)},
               {"q05", json_number<ojson>(s.q05)}, {"q50", json_number<ojson>(s.q50)},   {"q95", json_number<ojson>(s.q95)},
               {"min", json_number<ojson>(s.min)}, {"max", json_number<ojson>(s.max)}};
}

std::string csv_quote(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += "\"\"";
    else if (c == '\n' || c == '\r') q += ' ';
    else q += c;
  }
  return q + "\"";
}

std::string file_safe(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == '_') ? c : '_';
  return o;
}

}  // namespace

Study::Study(StudySpec spec, StudyInputs inputs) : spec_(std::move(spec)), inputs_(std::move(inputs)) {
  const int kk = k();
  if (kk < 1) throw InputError(spec_.file + ": no uncertain parameter");
  members_ = spec_.members(kk);
  switch (spec_.method) {
    case Method::kSobol: {
      const auto base = unit_design(spec_.sequence, spec_.scramble, spec_.samples, 2 * kk, spec_.seed);
      unit_ = saltelli_points(base, spec_.samples, kk);
      break;
    }
    case Method::kMorris: {
      const MorrisDesign d = morris_design(kk, spec_.samples, spec_.morris_levels, spec_.seed);
      morris_levels_ = d.levels;
      morris_delta_ = d.delta;
      morris_factor_ = d.factor;
      morris_step_ = d.step;
      unit_ = d.grid;
      // Grid value g in [0, 1] -> CDF coordinate u: bounded inputs use u = g (the grid spans the
      // support); unbounded ones (normal, lognormal, fit report) use the centres of p equal-
      // probability strata, u = (g (p - 1) + 1/2) / p, so no level sits at an infinite quantile.
      const double p = d.levels;
      for (long m = 0; m < members_; ++m)
        for (int i = 0; i < kk; ++i)
          if (!inputs_.params[i].bounded()) {
            double& g = unit_[m * kk + i];
            g = (g * (p - 1) + 0.5) / p;
          }
      break;
    }
    case Method::kPropagation:
      unit_ = unit_design(spec_.sequence, spec_.scramble, spec_.samples, kk, spec_.seed);
      break;
  }
  values_.resize(unit_.size());
  for (long m = 0; m < members_; ++m) {
    const auto x = inputs_.transform(&unit_[m * kk]);
    std::copy(x.begin(), x.end(), &values_[m * kk]);
  }
  fingerprint_ = study_fingerprint(spec_, inputs_);
}

std::vector<std::string> Study::output_names() const {
  std::vector<std::string> n;
  for (const auto& o : spec_.outputs) n.push_back(o.name());
  return n;
}

MemberResult Study::evaluate(const ForwardModel& model, long index, const double* x) const {
  const auto t0 = std::chrono::steady_clock::now();
  MemberResult r;
  r.index = index;
  r.inputs.assign(x, x + k());
  std::vector<Case> cases;
  for (double rpm : spec_.speeds_rpm) {
    Case c;
    c.rpm = rpm;
    for (int i = 0; i < k(); ++i) {
      const auto& p = inputs_.params[i];
      if (!p.rpm || *p.rpm == rpm) c.parameters[p.key] = x[i];
    }
    cases.push_back(std::move(c));
  }
  std::vector<CaseResult> res;
  std::string reason;
  try {
    res = model.evaluate(cases, spec_.fidelity, spec_.threads_per_member);
  } catch (const std::exception& e) {  // evaluate() already turns case exceptions into results
    res.assign(cases.size(), CaseResult{});
    reason = std::string("exception: ") + e.what();
  }
  for (size_t s = 0; s < res.size(); ++s)
    if (!res[s].ok) {
      if (!reason.empty()) reason += "; ";
      reason += fmt_g(spec_.speeds_rpm[s]) + " rpm: " + (res[s].reason.empty() ? "failed" : res[s].reason);
    }
  r.outputs.assign(spec_.outputs.size(), NAN);
  for (size_t o = 0; o < spec_.outputs.size(); ++o) {
    const OutputSpec& os = spec_.outputs[o];
    const size_t s = std::find(spec_.speeds_rpm.begin(), spec_.speeds_rpm.end(), os.rpm) - spec_.speeds_rpm.begin();
    if (s >= res.size() || !res[s].ok) continue;
    double v = NAN;
    switch (os.kind) {
      case OutputKind::kAngleOfRepose: v = res[s].angle_of_repose_deg; break;
      case OutputKind::kActiveLayer: v = res[s].active_layer_thickness_m; break;
      case OutputKind::kProfile: {
        bool found = false;
        v = profile_at(res[s].profile, os.r_over_R, &found);
        if (!found) {
          v = NAN;
          if (!reason.empty()) reason += "; ";
          reason += os.name() + ": no profile value at r/R = " + fmt_g(os.r_over_R, 4);
        }
        break;
      }
    }
    if (!std::isfinite(v) && os.kind != OutputKind::kProfile) {
      if (!reason.empty()) reason += "; ";
      reason += os.name() + ": not finite";
    }
    r.outputs[o] = std::isfinite(v) ? v : NAN;
  }
  r.ok = reason.empty();
  r.reason = reason;
  r.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

std::string Study::to_journal(const MemberResult& r) const {
  ojson j;
  j["index"] = r.index;
  ojson in = ojson::object();
  for (int i = 0; i < k(); ++i) in[inputs_.params[i].name] = r.inputs[i];
  j["inputs"] = in;
  ojson out = ojson::object();
  const auto names = output_names();
  for (size_t o = 0; o < names.size(); ++o) out[names[o]] = json_number<ojson>(r.outputs[o]);
  j["outputs"] = out;
  j["status"] = r.ok ? "ok" : "failed";
  j["reason"] = r.reason;
  j["time_s"] = r.time_s;
  j["rank"] = r.rank;
  return j.dump();
}

MemberResult Study::from_journal(const std::string& line) const {
  const ojson j = ojson::parse(line);
  MemberResult r;
  r.index = j.at("index").get<long>();
  if (r.index < 0 || r.index >= members_)
    throw std::runtime_error("member index " + std::to_string(r.index) + " is outside the design (0.." +
                             std::to_string(members_ - 1) + ")");
  const auto& in = j.at("inputs");
  for (int i = 0; i < k(); ++i) {
    const double v = in.at(inputs_.params[i].name).get<double>();
    if (v != values(r.index)[i])
      throw std::runtime_error("member " + std::to_string(r.index) + ": input '" + inputs_.params[i].name +
                               "' = " + fmt_g(v, 17) + " differs from the design's " +
                               fmt_g(values(r.index)[i], 17));
    r.inputs.push_back(v);
  }
  const auto& out = j.at("outputs");
  for (const auto& name : output_names()) {
    const auto& v = out.at(name);
    r.outputs.push_back(v.is_number() ? v.get<double>() : NAN);
  }
  r.ok = j.at("status").get<std::string>() == "ok";
  r.reason = j.at("reason").get<std::string>();
  r.time_s = j.at("time_s").get<double>();
  r.rank = j.value("rank", 0);
  return r;
}

// Over 120 lines: one study.json document written section by section (members, values, bands, indices).
std::string Study::analyse(const std::vector<MemberResult>& results, const RunInfo& info) const {
  const int kk = k();
  const auto names = output_names();
  const size_t no = names.size();
  ojson j;
  ojson st;
  st["file"] = spec_.file;
  st["title"] = spec_.title;
  st["model"] = spec_.model_name();
  st["method"] = spec_.method_name();
  st["samples"] = spec_.samples;
  st["seed"] = spec_.seed;
  st["sequence"] = spec_.sequence == Sequence::kSobol ? "sobol" : spec_.sequence == Sequence::kLatinHypercube ? "lhs" : "mc";
  st["scramble"] = spec_.scramble == Scramble::kNone ? "none" : spec_.scramble == Scramble::kDigitalShift ? "digital_shift" : "owen";
  st["bootstrap"] = spec_.bootstrap;
  st["speeds_rpm"] = spec_.speeds_rpm;
  st["fingerprint"] = fingerprint_;
  j["study"] = st;
  j["provenance"] = provenance_json(file_hashes({{"study_spec", spec_.file}}));
  for (const auto& p : inputs_.params) {
    ojson q;
    q["name"] = p.name;
    q["key"] = p.key;
    q["rpm"] = p.rpm ? ojson(*p.rpm) : ojson(nullptr);
    if (p.group < 0) q["distribution"] = p.marginal.describe();
    else {
      const auto& g = inputs_.groups[p.group];
      const int m = g.size(), s = p.group_slot;
      q["distribution"] = "multivariate normal (fit report): mean " + fmt_g(g.mean[s], 6) + ", std " +
                          fmt_g(std::sqrt(g.covariance[s * m + s]), 6);
      if (p.clip) q["clipped_to"] = {p.clip->first, p.clip->second};
    }
    j["parameters"].push_back(q);
  }
  j["outputs"] = names;

  // Members and failures.
  long failed = 0;
  std::map<std::string, long> reasons;
  for (const auto& r : results)
    if (!r.ok) {
      ++failed;
      std::string key = r.reason.substr(0, 120);
      ++reasons[key];
    }
  j["members"] = {{"total", members_}, {"done", static_cast<long>(results.size())},
                  {"ok", static_cast<long>(results.size()) - failed}, {"failed", failed},
                  {"resumed_from_journal", info.resumed}};
  ojson fail;
  fail["count"] = failed;
  fail["fraction"] = results.empty() ? 0.0 : static_cast<double>(failed) / results.size();
  {
    std::vector<std::pair<long, std::string>> top;
    for (const auto& [r, c] : reasons) top.emplace_back(-c, r);
    std::sort(top.begin(), top.end());
    ojson rs = ojson::array();
    for (size_t i = 0; i < top.size() && i < 10; ++i) rs.push_back({{"reason", top[i].second}, {"count", -top[i].first}});
    fail["reasons"] = rs;
  }
  if (failed > 0) {
    ojson bp;
    for (int i = 0; i < kk; ++i) {
      double lo = INFINITY, hi = -INFINITY, flo = INFINITY, fhi = -INFINITY;
      for (const auto& r : results) {
        lo = std::min(lo, r.inputs[i]);
        hi = std::max(hi, r.inputs[i]);
        if (!r.ok) flo = std::min(flo, r.inputs[i]), fhi = std::max(fhi, r.inputs[i]);
      }
      constexpr int kBins = 10;
      std::vector<long> all(kBins, 0), bad(kBins, 0);
      std::vector<double> edges;
      for (int b = 0; b <= kBins; ++b) edges.push_back(lo + (hi - lo) * b / kBins);
      for (const auto& r : results) {
        int b = hi > lo ? static_cast<int>((r.inputs[i] - lo) / (hi - lo) * kBins) : 0;
        b = std::min(std::max(b, 0), kBins - 1);
        ++all[b];
        if (!r.ok) ++bad[b];
      }
      bp[inputs_.params[i].name] = {{"failed_range", {flo, fhi}}, {"sampled_range", {lo, hi}},
                                    {"edges", edges}, {"failed", bad}, {"members", all}};
    }
    fail["by_parameter"] = bp;
  }
  j["failures"] = fail;

  // Per-output values of every member (NaN where missing), indexed by member.
  auto value = [&](long m, size_t o) { return results[m].outputs[o]; };
  const bool complete = static_cast<long>(results.size()) == members_;

  if (spec_.method == Method::kSobol && complete) {
    const int per = kk + 2;
    const long rows = spec_.samples;
    ojson idx, conv, rowinfo;
    std::vector<long> levels;
    for (long n : {rows / 8, rows / 4, rows / 2, rows})
      if (n >= 2 && (levels.empty() || levels.back() != n)) levels.push_back(n);
    for (size_t o = 0; o < no; ++o) {
      ojson conv_o = ojson::array();
      for (size_t li = 0; li < levels.size(); ++li) {
        const long n = levels[li];
        std::vector<double> fa, fb;
        std::vector<std::vector<double>> fab(kk);
        long dropped = 0;
        for (long r = 0; r < n; ++r) {
          bool ok = true;
          for (int s = 0; s < per; ++s) ok = ok && std::isfinite(value(r * per + s, o));
          if (!ok) {
            ++dropped;
            continue;
          }
          fa.push_back(value(r * per, o));
          fb.push_back(value(r * per + 1, o));
          for (int i = 0; i < kk; ++i) fab[i].push_back(value(r * per + 2 + i, o));
        }
        const SobolEstimate e = sobol_indices(fa, fb, fab, spec_.bootstrap, mix_seed(spec_.seed, 1000 + 16 * o + li));
        ojson pi;
        for (int i = 0; i < kk; ++i) pi[inputs_.params[i].name] = index_json(e.indices[i]);
        conv_o.push_back({{"rows", n}, {"rows_used", e.rows}, {"indices", pi}});
        if (n == rows) {
          idx[names[o]] = pi;
          rowinfo[names[o]] = {{"rows", rows}, {"used", e.rows}, {"dropped", dropped},
                               {"mean", json_number<ojson>(e.mean)}, {"variance", json_number<ojson>(e.variance)}};
        }
      }
      conv[names[o]] = conv_o;
    }
    j["indices"] = idx;
    j["index_rows"] = rowinfo;
    j["convergence"] = conv;
  }

  if (spec_.method == Method::kMorris && complete) {
    ojson mo;
    for (size_t o = 0; o < no; ++o) {
      std::vector<std::vector<double>> ee(kk);
      for (long t = 0; t < spec_.samples; ++t)
        for (int s = 0; s < kk; ++s) {
          const double y0 = value(t * (kk + 1) + s, o), y1 = value(t * (kk + 1) + s + 1, o);
          if (!std::isfinite(y0) || !std::isfinite(y1)) continue;
          ee[morris_factor_[t * kk + s]].push_back((y1 - y0) / morris_step_[t * kk + s]);
        }
      const auto stats = morris_statistics(ee);
      ojson po;
      for (int i = 0; i < kk; ++i)
        po[inputs_.params[i].name] = {{"mu_star", json_number<ojson>(stats[i].mu_star)}, {"mu", json_number<ojson>(stats[i].mu)},
                                      {"sigma", json_number<ojson>(stats[i].sigma)}, {"effects", stats[i].count}};
      mo[names[o]] = po;
    }
    j["morris"] = {{"levels", morris_levels_}, {"delta", morris_delta_}, {"trajectories", spec_.samples},
                   {"units", "output change per unit step of the factor's CDF (unit-grid) coordinate"},
                   {"effects", mo}};
  }

  // Bands: propagation uses every member; sobol uses the A and B members (a sample of the input
  // distribution); morris has no random sample (grid points), so no bands.
  if (spec_.method != Method::kMorris) {
    ojson bands;
    std::vector<Summary> sums(no);
    for (size_t o = 0; o < no; ++o) {
      std::vector<double> v;
      for (long m = 0; m < static_cast<long>(results.size()); ++m) {
        if (spec_.method == Method::kSobol && (m % (kk + 2)) >= 2) continue;
        v.push_back(value(m, o));
      }
      sums[o] = summarize(v);
      bands[names[o]] = summary_json(sums[o]);
    }
    j["bands"] = bands;
    ojson ab = ojson::array(), pb = ojson::array();
    for (double rpm : spec_.speeds_rpm) {
      ojson prof;
      for (size_t o = 0; o < no; ++o) {
        const auto& os = spec_.outputs[o];
        if (os.rpm != rpm) continue;
        if (os.kind == OutputKind::kAngleOfRepose) {
          ojson e = summary_json(sums[o]);
          e["rpm"] = rpm;
          ab.push_back(e);
        } else if (os.kind == OutputKind::kProfile) {
          prof["r_over_R"].push_back(os.r_over_R);
          for (const char* key : {"mean", "std", "q05", "q50", "q95"}) {
            const Summary& s = sums[o];
            const double v = std::string(key) == "mean" ? s.mean : std::string(key) == "std" ? s.std
                           : std::string(key) == "q05" ? s.q05 : std::string(key) == "q50" ? s.q50 : s.q95;
            prof[key].push_back(json_number<ojson>(v));
          }
        }
      }
      if (!prof.empty()) {
        prof["rpm"] = rpm;
        pb.push_back(prof);
      }
    }
    j["angle_of_repose_bands"] = ab;
    j["profile_bands"] = pb;
  }
  ojson tg = ojson::array();
  for (const auto& t : load_target_points(spec_))
    tg.push_back({{"rpm", t.rpm}, {"angle_deg", t.angle_deg}, {"sigma_deg", t.sigma_deg}});
  j["targets"] = tg;
  double member_time = 0;
  for (const auto& r : results) member_time += r.time_s;
  j["run"] = {{"wall_time_s", info.wall_time_s}, {"ranks", info.ranks},
              {"member_time_s_total", member_time}, {"journal", info.journal}};
  return j.dump(1);
}

namespace {

/// The pictures of study.json: one script, plots.gp, in a temporary folder beside the PNGs; it
/// names its data and outputs relative to that folder (common/gnuplot.hpp runs it there).
void write_plots(const std::string& dir, const ojson& j) {
  if (!gnuplot_available()) {
    std::cerr << "drumcal: warning: gnuplot not found; PNG plots skipped\n";
    return;
  }
  const std::string tmp = (fs::path(dir) / (".plots.tmp." + std::to_string(::getpid()))).string();
  fs::create_directories(tmp);
  std::ostringstream gp;
  gp << "set terminal " << gnuplot_png_terminal() << " size 900,600 noenhanced\n";
  std::vector<std::pair<std::string, std::string>> pngs;  // tmp, final
  auto out = [&](const std::string& name) {
    pngs.emplace_back(tmp + "/" + name, (fs::path(dir) / name).string());
    gp << "set output '" << name << "'\nreset\n";
  };
  auto dat = [&](const std::string& name, const std::string& text) {
    std::ofstream(tmp + "/" + name) << text;
    return name;
  };
  // Angle of repose against rpm with bands and targets.
  if (j.contains("angle_of_repose_bands") && !j["angle_of_repose_bands"].empty()) {
    std::ostringstream d, t;
    for (const auto& e : j["angle_of_repose_bands"])
      if (e["mean"].is_number())
        d << e["rpm"].get<double>() << " " << e["mean"].get<double>() << " " << e["q05"].get<double>()
          << " " << e["q50"].get<double>() << " " << e["q95"].get<double>() << "\n";
    for (const auto& e : j["targets"]) t << e["rpm"].get<double>() << " " << e["angle_deg"].get<double>() << " " << e["sigma_deg"].get<double>() << "\n";
    const std::string fd = dat("angle.dat", d.str()), ft = dat("targets.dat", t.str());
    if (d.str().empty()) goto profile;  // every member failed: nothing to draw
    out("angle_of_repose.png");
    gp << "set xlabel 'drum speed [rpm]'\nset ylabel 'dynamic angle of repose [deg]'\nset key top left\n"
       << "set title 'Angle of repose: mean, median and 5-95 % band'\nset offsets graph 0.05, graph 0.05, graph 0.1, graph 0.1\n"
       << "plot '" << fd << "' u 1:3:5 w filledcurves lc rgb '#b0c8e8' title '5-95 %', '' u 1:4:3:5 w yerrorbars lc rgb '#3060a0' pt 7 title 'median, 5-95 %', '' u 1:2 w lp lc rgb '#103070' pt 5 title 'mean'";
    if (!t.str().empty()) gp << ", '" << ft << "' u 1:2:3 w yerrorbars lc rgb '#c03020' pt 9 ps 1.5 title 'targets'";
    gp << "\n";
  }
profile:
  // Profile bands.
  if (j.contains("profile_bands") && !j["profile_bands"].empty()) {
    std::string plot;
    int n = 0;
    for (const auto& e : j["profile_bands"]) {
      std::ostringstream d;
      for (size_t i = 0; i < e["r_over_R"].size(); ++i)
        if (e["mean"][i].is_number())
          d << e["r_over_R"][i].get<double>() << " " << e["mean"][i].get<double>() << " " << e["q05"][i].get<double>()
            << " " << e["q50"][i].get<double>() << " " << e["q95"][i].get<double>() << "\n";
      if (d.str().empty()) continue;
      const std::string f = dat("profile" + std::to_string(n) + ".dat", d.str());
      const std::string rpm = fmt_g(e["rpm"].get<double>());
      plot += std::string(plot.empty() ? "plot " : ", ") + "'" + f + "' u 1:3:5 w filledcurves lc " + std::to_string(n + 1) +
              " fs transparent solid 0.25 title '" + rpm + " rpm 5-95 %', '' u 1:4 w lp lc " + std::to_string(n + 1) +
              " title '" + rpm + " rpm median'";
      ++n;
    }
    if (plot.empty()) goto indices;
    out("profile_bands.png");
    gp << "set xlabel 'r / R along the 30-degree line'\nset ylabel 'u_t [m/s]'\nset key bottom right\n"
       << "set title 'Tangential velocity profile bands'\nset style fill transparent solid 0.25\n" << plot << "\n";
  }
indices:
  // Index bar charts.
  if (j.contains("indices")) {
    for (auto it = j["indices"].begin(); it != j["indices"].end(); ++it) {
      std::ostringstream d;
      bool any = false;
      for (auto p = it.value().begin(); p != it.value().end(); ++p) {
        const auto& v = p.value();
        if (!v["S1"].is_number() || !v["ST"].is_number()) continue;
        any = true;
        d << "\"" << p.key() << "\" " << v["S1"].get<double>() << " " << v["S1_ci"][0].get<double>() << " "
          << v["S1_ci"][1].get<double>() << " " << v["ST"].get<double>() << " " << v["ST_ci"][0].get<double>()
          << " " << v["ST_ci"][1].get<double>() << "\n";
      }
      if (!any) continue;
      const std::string f = dat("idx_" + file_safe(it.key()) + ".dat", d.str());
      out("indices_" + file_safe(it.key()) + ".png");
      gp << "set title 'Sobol indices of " << it.key() << " (95 % bootstrap intervals)'\nset ylabel 'index'\n"
         << "set style data histograms\nset style histogram errorbars gap 1 lw 1\nset style fill solid 0.6 border -1\n"
         << "set yrange [*:*]\nset xtics rotate by -20\nset grid ytics\nset key top right\n"
         << "plot '" << f << "' u 2:3:4:xtic(1) title 'S1 (first order)' lc rgb '#3060a0', '' u 5:6:7 title 'ST (total)' lc rgb '#c06020'\n";
    }
  }
  // Morris mu* against sigma.
  if (j.contains("morris")) {
    const auto& eff = j["morris"]["effects"];
    for (auto it = eff.begin(); it != eff.end(); ++it) {
      std::ostringstream d;
      for (auto p = it.value().begin(); p != it.value().end(); ++p)
        if (p.value()["mu_star"].is_number())
          d << "\"" << p.key() << "\" " << p.value()["mu_star"].get<double>() << " " << p.value()["sigma"].get<double>() << "\n";
      const std::string f = dat("morris_" + file_safe(it.key()) + ".dat", d.str());
      out("morris_" + file_safe(it.key()) + ".png");
      gp << "set title 'Morris screening of " << it.key() << "'\nset xlabel 'mu*'\nset ylabel 'sigma'\nset grid\n"
         << "set offsets graph 0.1, graph 0.2, graph 0.1, graph 0.1\n"
         << "plot '" << f << "' u 2:3 w p pt 7 ps 1.5 notitle, '' u 2:3:1 w labels offset 1,1 notitle\n";
    }
  }
  if (pngs.empty()) {
    fs::remove_all(tmp);
    return;
  }
  gp << "unset output\n";
  dat("plots.gp", gp.str());
  finish_pngs(tmp + "/plots.gp", pngs);
  fs::remove_all(tmp);
}

}  // namespace

void Study::write_outputs(const std::string& dir, const std::vector<MemberResult>& results,
                          const std::string& study_json) const {
  ensure_writable_directory(dir);
  write_text_atomically((fs::path(dir) / "study.json").string(), study_json + "\n");
  write_file_atomically((fs::path(dir) / "members.csv").string(), [&](std::ostream& os) {
    os << "index";
    for (const auto& p : inputs_.params) os << "," << p.name;
    for (const auto& n : output_names()) os << "," << n;
    os << ",status,reason,time_s,rank\n";
    char buf[64];
    for (const auto& r : results) {
      os << r.index;
      for (double v : r.inputs) {
        std::snprintf(buf, sizeof buf, "%.17g", v);
        os << "," << buf;
      }
      for (double v : r.outputs) {
        if (std::isfinite(v)) {
          std::snprintf(buf, sizeof buf, "%.17g", v);
          os << "," << buf;
        } else {
          os << ",";
        }
      }
      std::snprintf(buf, sizeof buf, "%.6g", r.time_s);
      os << "," << (r.ok ? "ok" : "failed") << "," << csv_quote(r.reason) << "," << buf << "," << r.rank << "\n";
    }
  });
  try {
    write_plots(dir, ojson::parse(study_json));
  } catch (const std::exception& e) {
    std::cerr << "drumcal: warning: plots skipped: " << e.what() << "\n";
  }
}

std::string run_study_in_process(const Study& study, const ForwardModel& model, int threads,
                                 std::vector<MemberResult>* results_out) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<MemberResult> results(study.members());
  std::atomic<long> next{0};
  auto worker = [&] {
    for (long i = next++; i < study.members(); i = next++) results[i] = study.evaluate(model, i, study.values(i));
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  RunInfo info;
  info.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string js = study.analyse(results, info);
  if (results_out) *results_out = std::move(results);
  return js;
}

}  // namespace drumcal::uq
