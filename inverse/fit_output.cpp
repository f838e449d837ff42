#include "fit_output.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "common/provenance.hpp"
#include "fit_adequacy.hpp"
#include "common/atomic_file.hpp"
#include "common/gnuplot.hpp"
#include "common/number_format.hpp"

namespace drumcal::inverse {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string g(double v, int prec = 6) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, v);
  return buf;
}

std::string csv_quote(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) {
    if (c == '"') o += "\"\"";
    else if (c == '\n') o += ' ';
    else o += c;
  }
  return o + "\"";
}

json matrix(const Eigen::MatrixXd& m) {
  json a = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(json_number(m(i, j)));
    a.push_back(row);
  }
  return a;
}

std::string rpm_tag(double rpm) { return g(rpm) + "rpm"; }

/// Best misfit so far against points and time.
struct CurvePoint {
  long index;
  double time_s, best;
};
std::vector<CurvePoint> best_curve(const FitResult& r) {
  std::vector<CurvePoint> c;
  double best = std::numeric_limits<double>::infinity();
  for (const auto& e : r.history) {
    if (e->ok && e->misfit < best) best = e->misfit;
    if (std::isfinite(best)) c.push_back({e->index, e->time_s, best});
  }
  return c;
}

std::string replace_all(std::string s, const std::string& a, const std::string& b) {
  for (size_t p = s.find(a); p != std::string::npos; p = s.find(a, p + b.size())) s.replace(p, a.size(), b);
  return s;
}

std::string gp_escape(std::string s) { return replace_all(s, "\"", "'"); }

}  // namespace

// Over 120 lines: one fit.json document written section by section.
std::string fit_json_text(const FitResult& r, const FitSpec& spec, const Targets& targets) {
  json j;
  j["status"] = r.status;
  j["message"] = r.message;
  j["title"] = spec.title;
  j["fit_spec"] = spec.file;
  j["model"] = r.model_name;
  j["model_kind"] = spec.model;  // [model].name: "drum" or an analytic test model
  j["optimizer"] = r.optimizer;
  j["optimizer_options"] = {
      {"max_evaluations", spec.optimizer.max_evaluations},
      {"max_iterations", spec.optimizer.max_iterations},
      {"function_tolerance", spec.optimizer.function_tolerance},
      {"parameter_tolerance", spec.optimizer.parameter_tolerance},
      {"gradient_tolerance", spec.optimizer.gradient_tolerance},
      {"fd_step_scaled", spec.optimizer.fd_step},
      {"derivatives", spec.optimizer.derivatives},
      {"initial_trust_region_radius", spec.optimizer.initial_trust_region_radius},
      {"multistart", spec.optimizer.multistart},
      {"multistart_design", spec.optimizer.multistart_design},
      {"seed", spec.optimizer.seed}};
  json params = json::array();
  for (size_t i = 0; i < r.parameters.size(); ++i) {
    const auto& p = r.parameters[i];
    json e;
    e["name"] = p.key;
    e["rpm"] = p.rpm ? json(*p.rpm) : json(nullptr);
    e["value"] = json_number(r.x.at(i));
    const bool have_std = r.ident.ok && static_cast<Eigen::Index>(i) < r.ident.std.size();
    e["std"] = have_std ? json_number(r.ident.std(static_cast<Eigen::Index>(i))) : json(nullptr);
    e["bounds"] = {p.lo, p.hi};
    e["start"] = p.start;
    e["scale"] = p.scale == Scale::kLog ? "log" : "linear";
    e["scaled_value"] = json_number(r.u.at(i));
    e["poorly_determined"] =
        r.ident.ok && i < r.ident.poorly_determined_parameter.size() && r.ident.poorly_determined_parameter[i];
    e["sensitivity_unknown"] =
        r.ident.ok && i < r.ident.unknown_parameter.size() && r.ident.unknown_parameter[i];
    params.push_back(e);
  }
  j["parameters"] = params;
  j["parameter_order"] = json::array();
  for (const auto& p : r.parameters) j["parameter_order"].push_back(p.label());
  if (r.ident.ok) {
    j["covariance"] = matrix(r.ident.covariance);
    j["covariance_scaled"] = matrix(r.ident.covariance_scaled);
    j["correlation"] = matrix(r.ident.correlation);
    j["covariance_method"] = r.ident.covariance_method +
                             "; Gauss-Newton (J^T J)^-1 with J the Jacobian of the scaled residuals (" +
                             r.ident.jacobian_method + "), not rescaled by the reduced chi^2" +
                             std::string(spec.normalise_groups
                                             ? "; the residuals carry the group normalisation "
                                               "1/sqrt(n_group) of [weights].normalise_groups, so "
                                               "this is the covariance of the weighted problem, "
                                               "wider than that of the data's own sigmas"
                                             : "");
    json sv = json::array();
    for (const auto& c : r.ident.combinations) {
      json e;
      e["value"] = json_number(c.singular_value);
      e["ratio"] = json_number(c.ratio);
      e["poorly_determined"] = c.poorly_determined;
      e["combination_text"] = c.text;
      json comp = json::object();
      for (size_t k = 0; k < c.vector.size(); ++k) comp[r.parameters[k].label()] = c.vector[k];
      e["combination"] = comp;
      sv.push_back(e);
    }
    j["singular_values"] = sv;
    if (r.ident_central.ok) {
      // The same analysis on the central-difference Jacobian at the optimum, beside the exact one.
      json c;
      c["jacobian_method"] = "central differences, half-width fd_step = " + g(spec.optimizer.covariance_fd_step > 0
                                                                                   ? spec.optimizer.covariance_fd_step
                                                                                   : spec.optimizer.fd_step, 4) +
                             " (scaled)";
      c["jacobian_max_relative_difference_to_exact"] = json_number(r.jacobian_exact_vs_central);
      c["std"] = json::array();
      for (Eigen::Index i = 0; i < r.ident_central.std.size(); ++i) c["std"].push_back(json_number(r.ident_central.std(i)));
      c["covariance"] = matrix(r.ident_central.covariance);
      c["correlation"] = matrix(r.ident_central.correlation);
      json csv = json::array();
      for (const auto& cb : r.ident_central.combinations)
        csv.push_back({{"value", json_number(cb.singular_value)}, {"ratio", json_number(cb.ratio)},
                       {"combination_text", cb.text}});
      c["singular_values"] = csv;
      j["central_difference_analysis"] = c;
    }
    j["identifiability_flags"] = r.ident.flags;
    j["jacobian_one_sided_columns"] = r.ident.one_sided_columns;
    j["reduced_chi2"] = json_number(r.ident.reduced_chi2);
    j["dof"] = r.ident.dof;
  } else {
    j["covariance"] = nullptr;
    j["correlation"] = nullptr;
    j["singular_values"] = nullptr;
    j["identifiability_flags"] = json::array({r.ident.message.empty() ? "not computed" : r.ident.message});
  }
  j["misfit"] = json_number(r.misfit);
  j["misfit_definition"] = "0.5 * sum(r_i^2), r_i = w_i * (simulated - target) / sigma_i";
  j["initial_misfit"] = json_number(r.initial_misfit);
  j["weights"] = {{"angle", spec.weight_angle}, {"profile", spec.weight_profile},
                  {"active_layer", spec.weight_active_layer},
                  {"normalise_groups", spec.normalise_groups}};
  if (r.best && r.best->ok)
    j["adequacy"] = json::parse(adequacy_json(assess_adequacy(
        r.residual_info, r.best->residuals, spec.reduced_chi2_threshold, spec.slope_sigmas)));
  json res = json::array();
  for (size_t k = 0; k < r.residual_info.size(); ++k) {
    const auto& ri = r.residual_info[k];
    json e;
    e["name"] = ri.name;
    e["kind"] = ri.kind;
    e["rpm"] = ri.rpm;
    if (ri.kind == "profile") e["r_over_R"] = ri.r_over_R;
    e["target"] = ri.target;
    e["sigma"] = ri.sigma;
    e["weight"] = ri.weight;
    if (r.best && k < r.best->residuals.size()) {
      const double rv = r.best->residuals[k];
      e["residual"] = rv;
      e["simulated"] = ri.target + rv * ri.sigma / ri.weight;
    } else {
      e["residual"] = nullptr;
      e["simulated"] = nullptr;
    }
    res.push_back(e);
  }
  j["residuals"] = res;
  j["evaluations"] = r.points;
  j["evaluation_counts"] = {{"points", r.points},
                            {"forward_solves", r.case_solves},
                            {"case_cache_hits", r.case_cache_hits},
                            {"point_cache_hits", r.point_cache_hits},
                            {"failed_points", r.failed_points},
                            {"exact_jacobians", r.exact_jacobians},
                            {"central_fallback_jacobians", r.fallback_jacobians},
                            {"first_fallback_reason", r.first_fallback_reason}};
  j["wall_time_s"] = r.wall_time_s;
  j["threads"] = r.threads;
  json runs = json::array();
  for (const auto& lr : r.runs) {
    json e;
    e["stage"] = lr.stage;
    e["status"] = lr.status;
    e["message"] = lr.message;
    e["iterations"] = lr.iterations;
    e["points_requested"] = lr.points_requested;
    e["misfit"] = json_number(lr.misfit);
    std::vector<double> x0, x1;
    for (size_t i = 0; i < r.parameters.size() && i < lr.u0.size(); ++i) x0.push_back(r.parameters[i].from_scaled(lr.u0[i]));
    for (size_t i = 0; i < r.parameters.size() && i < lr.u.size(); ++i) x1.push_back(r.parameters[i].from_scaled(lr.u[i]));
    e["start"] = x0;
    e["end"] = x1;
    runs.push_back(e);
  }
  j["runs"] = runs;
  json prov;
  prov["label"] = targets.provenance.label;
  prov["source"] = targets.provenance.source;
  prov["how"] = targets.provenance.how;
  prov["date"] = targets.provenance.date;
  prov["uncertainty_policy"] = targets.provenance.uncertainty_policy;
  json files = json::array();
  for (const auto& f : targets.provenance.files) files.push_back({{"file", f.file}, {"sha256", f.sha256}});
  prov["files"] = files;
  prov["checksums_verified"] = targets.checksums_verified;
  prov["checksum_warnings"] = targets.warnings;
  j["targets"] = {{"file", targets.file}, {"speeds", spec.speeds}, {"provenance", prov}};
  json fo = json::array();
  for (const auto& [k, v] : spec.fidelity.overrides) fo.push_back(k + "=" + v);
  std::vector<std::string> fc;
  for (const auto& [k, v] : spec.fidelity.cold_overrides) fc.push_back(k + "=" + v);
  j["fidelity"] = {{"name", spec.fidelity.name}, {"overrides", fo}, {"cold_overrides", fc},
                   {"warm_starts", spec.warm_starts}};
  json mo = json::array();
  for (const auto& [k, v] : spec.model_overrides) mo.push_back(k + "=" + v);
  j["model_overrides"] = mo;
  if (!spec.base_scene.empty()) j["base_scene"] = spec.base_scene;
  std::vector<std::pair<std::string, std::string>> inputs = {{"fit_spec", spec.file}, {"targets", targets.file}};
  if (!spec.base_scene.empty()) inputs.emplace_back("base_scene", spec.base_scene);
  j["provenance"] = provenance_json(file_hashes(inputs));
  return j.dump(2) + "\n";
}

std::string history_csv_header(const std::vector<FitParameter>& parameters,
                               const std::vector<double>& speeds) {
  std::ostringstream os;
  os << "index,time_s,stage,status,misfit";
  for (const auto& p : parameters) os << "," << p.label();
  for (double rpm : speeds) {
    const std::string t = rpm_tag(rpm);
    os << ",angle_deg@" << t << ",active_layer_m@" << t << ",ok@" << t << ",solve_wall_time_s@"
       << t << ",warm_start@" << t << ",extrapolated_profile_points@" << t;
  }
  os << ",reason\n";
  return os.str();
}

std::string history_csv_row(const PointEvaluation& e) {
  std::ostringstream os;
  os << e.index << "," << g(e.time_s, 6) << "," << csv_quote(e.stage) << ","
     << (e.ok ? "ok" : "failed") << "," << (e.ok ? g(e.misfit, 10) : "");
  for (double x : e.x) os << "," << g(x, 10);
  for (const auto& c : e.cases) {
    const CaseResult& r = *c.result;
    os << "," << (r.ok ? g(r.angle_of_repose_deg, 8) : "") << "," << (r.ok ? g(r.active_layer_thickness_m, 8) : "")
       << "," << (r.ok ? 1 : 0) << "," << g(r.wall_time_s, 4) << "," << (c.warm_started ? 1 : 0)
       << "," << c.extrapolated_profile_points;
  }
  os << "," << csv_quote(e.reason) << "\n";
  return os.str();
}

std::string history_csv_text(const FitResult& r, const FitSpec& spec) {
  std::string s = history_csv_header(r.parameters, spec.speeds);
  for (const auto& e : r.history) s += history_csv_row(*e);
  return s;
}

LiveHistory::LiveHistory(std::string path, const FitSpec& spec)
    : path_(std::move(path)), file_(std::make_shared<std::ofstream>(path_, std::ios::trunc)) {
  *file_ << history_csv_header(ParameterSpace(spec).parameters(), spec.speeds) << std::flush;
  if (!*file_) throw std::runtime_error("cannot write " + path_);
}

Engine::PointObserver LiveHistory::observer() const {
  // The observer holds the stream (shared), so it stays valid however long the engine keeps it.
  return [f = file_, path = path_](const PointEvaluation& e) {
    *f << history_csv_row(e) << std::flush;  // flushed per row: a killed fit keeps every row
    if (!*f) throw std::runtime_error("cannot append to " + path);
  };
}

void LiveHistory::remove() {
  file_->close();
  std::error_code ec;
  fs::remove(path_, ec);
}

void write_fit_outputs(const std::string& dir, const FitResult& r, const FitSpec& spec,
                       const Targets& targets, std::vector<std::string>* warnings) {
  ensure_writable_directory(dir);
  write_text_atomically((fs::path(dir) / "fit.json").string(), fit_json_text(r, spec, targets));
  write_text_atomically((fs::path(dir) / "history.csv").string(), history_csv_text(r, spec));
  std::string w;
  auto plot = [&](const std::string& name, const std::string& script) {
    if (!render_png(script, (fs::path(dir) / name).string(), &w)) warnings->push_back(w);
  };
  const std::string title = gp_escape(spec.title.empty() ? spec.file : spec.title);

  // Misfit against points and against wall time (every ok point, and the best so far).
  std::ostringstream all, best;
  for (const auto& e : r.history)
    if (e->ok && e->misfit > 0) all << e->index << " " << g(e->time_s, 8) << " " << g(e->misfit, 10) << "\n";
  for (const auto& c : best_curve(r))
    if (c.best > 0) best << c.index << " " << g(c.time_s, 8) << " " << g(c.best, 10) << "\n";
  if (!r.best) {
    warnings->push_back("no successful evaluation: misfit pictures skipped (" + dir + ")");
  } else {
    const std::string data = "$all << EOD\n" + all.str() + "EOD\n$best << EOD\n" + best.str() + "EOD\n";
    const std::string head = "set terminal @TERMINAL@\nset output @OUTPUT@\nset logscale y\nset grid\n"
                             "set key top right\nset ylabel 'misfit = 0.5 sum r^2'\n";
    plot("misfit_vs_evaluations.png",
         data + head + "set title \"" + title + ": " + r.optimizer + "\" noenhanced font ',10'\n"
         "set xlabel 'evaluation (parameter point)'\n"
         "plot $all using 1:3 with points pt 7 ps 0.5 title 'evaluated', "
         "$best using 1:3 with steps lw 2 title 'best so far'\n");
    plot("misfit_vs_wall_time.png",
         data + head + "set title \"" + title + ": " + r.optimizer + "\" noenhanced font ',10'\n"
         "set xlabel 'wall time [s]'\n"
         "plot $all using 2:3 with points pt 7 ps 0.5 title 'evaluated', "
         "$best using 2:3 with steps lw 2 title 'best so far'\n");
  }

  // Angle of repose per speed: target +- sigma, fitted, start.
  std::ostringstream ang;
  for (size_t s = 0; s < spec.speeds.size(); ++s) {
    const SpeedTarget& st = targets.at(spec.speeds[s], spec.file);
    ang << spec.speeds[s] << " " << st.angle_deg << " " << st.angle_sigma_deg << " "
        << (r.best && r.best->cases[s].result->ok ? g(r.best->cases[s].result->angle_of_repose_deg, 8) : "NaN") << " "
        << (r.start && r.start->cases[s].result->ok ? g(r.start->cases[s].result->angle_of_repose_deg, 8) : "NaN")
        << "\n";
  }
  plot("angle_fit.png",
       "$a << EOD\n" + ang.str() + "EOD\nset terminal @TERMINAL@\nset output @OUTPUT@\nset grid\n"
       "set title \"" + title + ": angle of repose\" noenhanced font ',10'\nset xlabel 'drum speed [rpm]'\n"
       "set ylabel 'dynamic angle of repose [deg]'\nset key top left\nset offsets 5,5,1,1\n"
       "plot $a using 1:2:3 with yerrorbars pt 7 lc rgb 'black' title 'target +- sigma', "
       "$a using 1:4 with linespoints pt 5 lw 2 lc rgb 'red' title 'fitted', "
       "$a using 1:5 with points pt 4 lc rgb 'gray50' title 'start'\n");

  // Profile per speed.
  for (size_t s = 0; s < spec.speeds.size(); ++s) {
    const SpeedTarget& st = targets.at(spec.speeds[s], spec.file);
    if (st.profile.empty()) continue;
    std::ostringstream tg, fit, start;
    for (const auto& p : st.profile) tg << p.r_over_R << " " << p.u_t << " " << p.sigma << "\n";
    auto dump = [](std::ostringstream& o, const Engine::EvalPtr& e, size_t k) {
      if (!e || !e->cases[k].result->ok) {
        o << "NaN NaN\n";
        return;
      }
      for (const auto& p : e->cases[k].result->profile) o << p.r_over_R << " " << g(p.u_t, 8) << "\n";
    };
    dump(fit, r.best, s);
    dump(start, r.start, s);
    plot("profile_" + rpm_tag(spec.speeds[s]) + ".png",
         "$t << EOD\n" + tg.str() + "EOD\n$f << EOD\n" + fit.str() + "EOD\n$s << EOD\n" +
             start.str() +
             "EOD\nset terminal @TERMINAL@\nset output @OUTPUT@\nset grid\n"
             "set title \"" + title + ": profile at " + g(spec.speeds[s]) + " rpm\" noenhanced font ',10'\n"
             "set xlabel 'r/R along the 30-degree line'\nset ylabel 'u_t [m/s]'\n"
             "set key top left\nset xrange [0:1]\n"
             "plot $t using 1:2:3 with yerrorbars pt 7 lc rgb 'black' title 'target +- sigma', "
             "$f using 1:2 with lines lw 2 lc rgb 'red' title 'fitted', "
             "$s using 1:2 with lines dt 2 lc rgb 'gray50' title 'start'\n");
  }
}

std::string brief_report(const FitResult& r, const FitSpec& spec) {
  std::ostringstream os;
  os << "\ndrumcal fit: " << (spec.title.empty() ? spec.file : spec.title) << "\n";
  os << "  model        " << r.model_name << "\n";
  os << "  optimizer    " << r.optimizer << "   status: " << r.status
     << (r.message.empty() ? "" : " (" + r.message + ")") << "\n";
  os << "  evaluations  " << r.points << " points, " << r.case_solves << " forward solves, "
     << r.case_cache_hits << " cached cases, " << r.failed_points << " failed points\n";
  if (spec.optimizer.derivatives == "exact")
    os << "  derivatives  exact: " << r.exact_jacobians << " Jacobians from the model's derivatives, "
       << r.fallback_jacobians << " by central differences (exact ones not available"
       << (r.first_fallback_reason.empty() ? "" : "; the first: " + r.first_fallback_reason.substr(0, 200)) << ")\n";
  os << "  wall time    " << g(r.wall_time_s, 4) << " s on " << r.threads << " thread(s)\n";
  os << "  misfit       initial " << g(r.initial_misfit, 6) << " -> final " << g(r.misfit, 6)
     << "   (0.5 sum r^2 over " << r.residual_info.size() << " residuals";
  if (r.ident.ok && std::isfinite(r.ident.reduced_chi2))
    os << (spec.normalise_groups ? "; 2 misfit / (m - n) of the group-normalised residuals "
                                 : "; reduced chi^2 ")
       << g(r.ident.reduced_chi2, 4);
  os << ")\n\n";
  char line[256];
  std::snprintf(line, sizeof line, "  %-30s %7s %14s %12s   %s\n", "parameter", "rpm", "value",
                "std", "bounds");
  os << line;
  for (size_t i = 0; i < r.parameters.size(); ++i) {
    const auto& p = r.parameters[i];
    const bool unknown = r.ident.ok && i < r.ident.unknown_parameter.size() && r.ident.unknown_parameter[i];
    const std::string sd = !r.ident.ok ? "-" : unknown ? "unknown" : g(r.ident.std(static_cast<Eigen::Index>(i)), 4);
    const bool poor = r.ident.ok && r.ident.poorly_determined_parameter[i];
    std::snprintf(line, sizeof line, "  %-30s %7s %14s %12s   [%s, %s] %s%s\n", p.key.c_str(),
                  p.rpm ? g(*p.rpm).c_str() : "all", g(r.x[i], 6).c_str(), sd.c_str(),
                  g(p.lo).c_str(), g(p.hi).c_str(), p.scale == Scale::kLog ? "log" : "linear",
                  poor ? "  (poorly determined)" : "");
    os << line;
  }
  if (r.ident.ok) {
    os << "\n  singular values of the scaled Jacobian, with their parameter combinations "
          "(scaled units):\n";
    for (size_t i = 0; i < r.ident.combinations.size(); ++i) {
      const auto& c = r.ident.combinations[i];
      std::snprintf(line, sizeof line, "    s%-2zu %11s  ratio %9s  %s", i + 1,
                    g(c.singular_value, 4).c_str(), g(c.ratio, 3).c_str(),
                    c.poorly_determined ? "POORLY DETERMINED  " : "");
      os << line << c.text << "\n";
    }
    if (r.ident_central.ok) {
      os << "\n  beside it, the central-difference Jacobian at the optimum (max relative difference to the exact one "
         << g(r.jacobian_exact_vs_central, 3) << "):\n    std        ";
      for (Eigen::Index i = 0; i < r.ident_central.std.size(); ++i) os << " " << g(r.ident_central.std(i), 4);
      os << "\n    singular values";
      for (const auto& c : r.ident_central.combinations) os << " " << g(c.singular_value, 4);
      os << "\n";
    }
    if (!r.ident.flags.empty()) {
      os << "\n  findings:\n";
      for (const auto& f : r.ident.flags) os << "    - " << f << "\n";
    }
  } else {
    os << "\n  no uncertainty analysis: " << r.ident.message << "\n";
  }
  if (r.best && r.best->ok)
    os << adequacy_text(assess_adequacy(r.residual_info, r.best->residuals,
                                        spec.reduced_chi2_threshold, spec.slope_sigmas));
  return os.str();
}

std::string compare_table(const std::vector<CompareEntry>& entries) {
  std::ostringstream os;
  char line[256];
  std::snprintf(line, sizeof line, "  %-14s %-16s %8s %8s %10s %14s\n", "optimizer", "status",
                "points", "solves", "wall_s", "final misfit");
  os << line;
  for (const auto& e : entries) {
    std::snprintf(line, sizeof line, "  %-14s %-16s %8ld %8ld %10s %14s\n", e.optimizer.c_str(),
                  e.result.status.c_str(), e.result.points, e.result.case_solves,
                  g(e.result.wall_time_s, 4).c_str(), g(e.result.misfit, 6).c_str());
    os << line;
  }
  return os.str();
}

void write_compare_outputs(const std::string& dir, const std::vector<CompareEntry>& entries,
                           const FitSpec& spec, std::vector<std::string>* warnings) {
  ensure_writable_directory(dir);
  std::ostringstream csv, curves;
  csv << "optimizer,status,points,forward_solves,failed_points,wall_time_s,initial_misfit,final_misfit";
  for (const auto& p : entries.empty() ? std::vector<FitParameter>{} : entries.front().result.parameters)
    csv << "," << p.label();
  csv << "\n";
  curves << "optimizer,point,time_s,best_misfit\n";
  json j = json::object();
  j["fit_spec"] = spec.file;
  j["title"] = spec.title;
  j["optimizers"] = json::array();
  for (const auto& e : entries) {
    const auto& r = e.result;
    csv << e.optimizer << "," << r.status << "," << r.points << "," << r.case_solves << ","
        << r.failed_points << "," << g(r.wall_time_s, 6) << "," << g(r.initial_misfit, 10) << ","
        << g(r.misfit, 10);
    for (double x : r.x) csv << "," << g(x, 10);
    csv << "\n";
    json o;
    o["optimizer"] = e.optimizer;
    o["status"] = r.status;
    o["evaluations"] = r.points;
    o["forward_solves"] = r.case_solves;
    o["failed_points"] = r.failed_points;
    o["wall_time_s"] = r.wall_time_s;
    o["initial_misfit"] = json_number(r.initial_misfit);
    o["final_misfit"] = json_number(r.misfit);
    json vals = json::object();
    for (size_t i = 0; i < r.parameters.size(); ++i) vals[r.parameters[i].label()] = r.x[i];
    o["parameters"] = vals;
    json curve = json::array();
    for (const auto& c : best_curve(r)) {
      curves << e.optimizer << "," << c.index << "," << g(c.time_s, 8) << "," << g(c.best, 10) << "\n";
      curve.push_back({{"point", c.index}, {"time_s", c.time_s}, {"best_misfit", c.best}});
    }
    o["misfit_vs_wall_time"] = curve;
    j["optimizers"].push_back(o);
  }
  write_text_atomically((fs::path(dir) / "compare.csv").string(), csv.str());
  write_text_atomically((fs::path(dir) / "compare_curves.csv").string(), curves.str());
  write_text_atomically((fs::path(dir) / "compare.json").string(), j.dump(2) + "\n");

  // Distinct colours and dash types (gnuplot's default cycle repeats after 8).
  static const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                  "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  std::string script, plots_t, plots_n;
  for (size_t k = 0; k < entries.size(); ++k) {
    script += "$c" + std::to_string(k) + " << EOD\n";
    for (const auto& c : best_curve(entries[k].result))
      if (c.best > 0 && c.time_s > 0)
        script += g(c.time_s, 8) + " " + g(c.best, 10) + " " + std::to_string(c.index + 1) + "\n";
    script += "EOD\n";
    const std::string style = " with steps lw 2 lc rgb '" + std::string(kColors[k % 10]) + "' dt " +
                              std::to_string(1 + static_cast<int>(k / 10)) + " title '" +
                              entries[k].optimizer + "'";
    plots_t += std::string(k ? ", " : "") + "$c" + std::to_string(k) + " using 1:2" + style;
    plots_n += std::string(k ? ", " : "") + "$c" + std::to_string(k) + " using 3:2" + style;
  }
  const std::string ttl = gp_escape(spec.title.empty() ? spec.file : spec.title);
  const std::string common = "set terminal @TERMINAL@\nset output @OUTPUT@\nset logscale xy\nset grid\n"
                             "set ylabel 'best misfit so far (0.5 sum r^2)'\nset key top right noenhanced\n";
  std::string script_n = script + common + "set title \"" + ttl +
                         ":\\nmisfit reached against evaluations\" noenhanced font ',10'\n"
                         "set xlabel 'parameter points evaluated'\nplot " + plots_n + "\n";
  script += common + "set title \"" + ttl + ":\\nmisfit reached against wall time\" noenhanced font ',10'\n"
            "set xlabel 'wall time [s]'\nplot " + plots_t + "\n";
  {
    std::string w2;
    if (!render_png(script_n, (fs::path(dir) / "compare_points.png").string(), &w2)) warnings->push_back(w2);
  }
  std::string w;
  if (!render_png(script, (fs::path(dir) / "compare.png").string(), &w)) warnings->push_back(w);
}

}  // namespace drumcal::inverse
