#include "pept/pept_targets.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <random>
#include <sstream>
#include <stdexcept>

#include "common/progress.hpp"
#include "common/provenance.hpp"
#include "common/sha256.hpp"
#include "common/input_error.hpp"
#include "common/number_format.hpp"

namespace drumcal::pept {
namespace {

double sd(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

std::string toml_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (c == '\n') { o += "\\n"; continue; }
    o += c;
  }
  return o + "\"";
}

std::string num(double v, int prec = 6) { return format_significant(v, prec); }

/// Half the width of the central 68.27 % interval (the 15.87 and 84.13 percentiles, linear
/// interpolation): the standard deviation for a normal distribution, but not inflated by the few
/// replicates of a short recording whose resampled field loses its surface (a leaking freeboard
/// gives an angle tens of degrees off, which would dominate a plain standard deviation).
double robust_sigma(std::vector<double> v) {
  if (v.size() < 2) return 0.0;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) {
    const double x = p * static_cast<double>(v.size() - 1);
    const size_t i = static_cast<size_t>(std::floor(x));
    const double w = x - static_cast<double>(i);
    return i + 1 < v.size() ? (1 - w) * v[i] + w * v[i + 1] : v.back();
  };
  return 0.5 * (q(0.841345) - q(0.158655));
}

}  // namespace

SpeedTargets build_speed_targets_impl(const std::vector<std::string>& files, const DrumHeader& header,
                                      const TargetsSettings& st, ProgressLine* progress);

void validate_settings(const TargetsSettings& st, const DrumHeader& header) {
  if (!(st.use_fraction > 0 && st.use_fraction <= 1))
    throw InputError("--use-fraction: must be in (0, 1], got " + num(st.use_fraction));
  if (!(st.cell_size_m > 0 && st.cell_size_m < header.radius_m()))
    throw InputError("--cell-size: " + num(st.cell_size_m) + " m must be in (0, R) with the drum radius R = " +
                     num(header.radius_m()) + " m (drum.radius = " + num(header.radius) + " " +
                     header.units + ")");
  // Upper end of the grid: R / cell size <= 1000 (about 3 million cells), so that a typo in
  // --cell-size or drum.radius is an error, not an exhausted memory.
  if (!(header.radius_m() / st.cell_size_m <= 1000.0))
    throw InputError("--cell-size: " + num(st.cell_size_m) + " m is too small for the drum radius R = " +
                     num(header.radius_m()) + " m (allowed: [R/1000, R))");
  if (!(std::isfinite(st.window_s) && st.window_s > 0 && st.window_s <= kMaxWindowS))
    throw InputError("--window-s: " + num(st.window_s) + " s is outside the allowed range (0, " +
                     num(kMaxWindowS) + "] s (the velocity fit window spans a few tens of samples)");
  if (!(std::isfinite(st.block_s) && st.block_s >= 0))
    throw InputError("--block-s: " + num(st.block_s) +
                     " s is outside the allowed range: 0 (one revolution) or a finite time > 0 s");
  if (st.spec.profile_points < 2 || st.spec.profile_points > 100000)
    throw InputError("--profile-points: " + std::to_string(st.spec.profile_points) +
                     " is outside the allowed range [2, 100000]");
  if (st.bootstrap < kMinBootstrap || st.bootstrap > kMaxBootstrap) {
    // Each replicate keeps its angle, layer, profile values and per-level angles (8 bytes each).
    const double bytes = static_cast<double>(st.bootstrap) *
                         (2.0 + st.spec.profile_points + static_cast<double>(st.options.extra_levels.size())) * 8.0;
    throw InputError("--bootstrap: " + std::to_string(st.bootstrap) + " replicates is outside the allowed range [" +
                     std::to_string(kMinBootstrap) + ", " + std::to_string(kMaxBootstrap) + "]" +
                     (st.bootstrap > kMaxBootstrap ? " (they would need " + num(bytes / 1e9, 3) +
                                                         " GB for the replicate values, and one diagnostics "
                                                         "pass each)"
                                                   : " (the sigmas are percentiles of the replicates)"));
  }
  if (!(std::isfinite(st.options.wall_margin_m) && st.options.wall_margin_m >= 0 &&
        st.options.wall_margin_m < header.radius_m()))
    throw InputError("--wall-margin: " + num(st.options.wall_margin_m) + " m is outside the allowed range: 0 "
                     "(max(3 mm, cell size)) or in (0, R) with R = " + num(header.radius_m()) + " m");
}

SpeedTargets build_speed_targets(const std::vector<std::string>& files, const DrumHeader& header,
                                 const TargetsSettings& st, ProgressLine* progress) {
  if (files.empty()) throw InputError("drumcal targets: no tracer files given");
  validate_settings(st, header);
  TargetsSettings st_copy = st;
  if (!(st_copy.options.wall_margin_m > 0)) st_copy.options.wall_margin_m = std::max(3e-3, st.cell_size_m);
  return build_speed_targets_impl(files, header, st_copy, progress);
}

SpeedTargets build_speed_targets_impl(const std::vector<std::string>& files, const DrumHeader& header,
                                      const TargetsSettings& st, ProgressLine* progress) {
  SpeedTargets out;
  out.header = header;
  out.omega = header.omega();
  out.mesh = DrumMesh::build(header.radius_m(), st.cell_size_m);
  std::vector<TrackSegment> segs;
  std::vector<double> dts;
  for (const auto& f : files) {
    TracerFileInfo info;
    auto s = read_tracer_csv(f, header, &info, 5.0, st.sort_times);
    segs.insert(segs.end(), s.begin(), s.end());
    out.files.push_back(info);
    out.sha256.push_back(sha256_file(f));
    dts.push_back(info.median_dt);
  }
  std::sort(dts.begin(), dts.end());
  out.median_dt = dts[dts.size() / 2];
  out.window_m = window_half_width(st.window_s, out.median_dt);
  const auto kin = estimate_kinematics(segs, out.window_m);
  if (kin.empty())
    throw InputError("drumcal targets: no trajectory segment is longer than the velocity window (" +
                     std::to_string(2 * out.window_m + 1) + " samples)");
  for (const auto& k : kin) out.samples += static_cast<long>(k.t.size());
  const double period = 2 * kPi / std::abs(out.omega);
  out.block_s = st.block_s > 0 ? st.block_s : period;
  // Each occupied block holds a copy of the cell sums: bound their number before binning.
  constexpr double kMaxBlocksPerTracerFile = 100000.0;
  for (const auto& f : out.files)
    if (!((f.t_last - f.t_first) * st.use_fraction / out.block_s <= kMaxBlocksPerTracerFile))
      throw InputError("--block-s: blocks of " + num(out.block_s) + " s cut " + f.file + " (" +
                       num(f.t_last - f.t_first) + " s) into more than 100000 blocks (allowed: a "
                       "block of at least the recording / 100000)");
  const BlockSet bs = bin_blocks(out.mesh, kin, out.block_s, st.use_fraction);
  out.n_blocks = static_cast<int>(bs.blocks.size());
  // The sigmas are the spread of the replicates: with fewer than 2 blocks there is none.
  if (out.n_blocks < 2)
    throw InputError("--block-s: blocks of " + num(out.block_s) + " s give " + std::to_string(out.n_blocks) +
                     " block(s) of the recording; the bootstrap needs at least 2 (allowed: a block "
                     "shorter than half the recording, or a longer recording)");
  CellSums total;
  total.resize(out.mesh.num_cells());
  for (const auto& b : bs.blocks) total += b;
  out.used_time_s = total.time.sum();
  out.outside_fraction = total.outside / std::max(1e-300, total.outside + out.used_time_s);
  out.field = eulerian_field(out.mesh, total, header.alpha_bulk, st.spec.iso_level);
  out.diag = compute_bed_diagnostics(out.mesh, out.field.alpha, out.field.ux, out.field.uy,
                                     out.omega, st.spec, st.options);
  // Bootstrap.
  std::mt19937_64 rng(st.seed);
  std::uniform_int_distribution<int> pick(0, std::max(0, out.n_blocks - 1));
  const size_t np = out.diag.profile.size();
  std::vector<std::vector<double>> prof_vals(np);
  std::vector<std::vector<double>> extra_vals(st.options.extra_levels.size());
  out.n_boot = out.n_blocks >= 2 ? st.bootstrap : 0;
  for (int r = 0; r < out.n_boot; ++r) {
    CellSums sum;
    sum.resize(out.mesh.num_cells());
    for (int k = 0; k < out.n_blocks; ++k) sum += bs.blocks[pick(rng)];
    const EulerianField f = eulerian_field(out.mesh, sum, header.alpha_bulk, st.spec.iso_level);
    const BedDiagnostics d = compute_bed_diagnostics(out.mesh, f.alpha, f.ux, f.uy, out.omega,
                                                     st.spec, st.options);
    if (d.surface.ok) { out.boot_angles_deg.push_back(d.surface.angle_deg); ++out.n_boot_angle_ok; }
    if (d.active_layer.ok) { out.boot_layers_m.push_back(d.active_layer.thickness_m); ++out.n_boot_layer_ok; }
    for (size_t k = 0; k < np && k < d.profile.size(); ++k)
      if (d.profile[k].valid) prof_vals[k].push_back(d.profile[k].u_t);
    for (size_t k = 0; k < extra_vals.size() && k < d.extra_levels.size(); ++k)
      if (d.extra_levels[k].ok) extra_vals[k].push_back(d.extra_levels[k].angle_deg);
    if (progress) progress->update(r + 1, "replicates");
  }
  out.angle_sigma_deg = robust_sigma(out.boot_angles_deg);
  out.layer_sigma_m = robust_sigma(out.boot_layers_m);
  out.angle_sd_deg = sd(out.boot_angles_deg);
  out.layer_sd_m = sd(out.boot_layers_m);
  for (const auto& v : extra_vals) out.extra_level_sigma_deg.push_back(robust_sigma(v));
  for (size_t k = 0; k < np; ++k) {
    const ProfilePoint& p = out.diag.profile[k];
    if (!p.valid) continue;
    ProfileTargetPoint t;
    t.r_over_R = p.r_over_R;
    t.u_t = p.u_t;
    t.alpha = p.alpha;
    t.in_bed = p.in_bed;
    t.n_valid = static_cast<int>(prof_vals[k].size());
    t.sigma = robust_sigma(prof_vals[k]);
    if (out.n_boot > 0 && t.n_valid < st.min_valid_fraction * out.n_boot) continue;
    out.profile.push_back(t);
  }
  return out;
}

std::string speed_json(const SpeedTargets& s, const TargetsSettings& st) {
  using nlohmann::json;
  json j;
  j["rpm"] = s.header.rpm;
  j["sense"] = s.header.sense;
  j["omega_rad_s"] = s.omega;
  j["ok"] = s.diag.surface.ok;
  j["reason"] = s.diag.reason;
  j["angle_of_repose_deg"] = s.diag.surface.ok ? json(s.diag.surface.angle_deg) : json(nullptr);
  j["angle_sigma_deg"] = s.angle_sigma_deg;
  j["angle_plain_sd_deg"] = s.angle_sd_deg;
  j["active_layer_plain_sd_m"] = s.layer_sd_m;
  j["angle_bootstrap_ok"] = s.n_boot_angle_ok;
  json levels = json::array();
  for (size_t k = 0; k < s.diag.extra_levels.size(); ++k) {
    const auto& f = s.diag.extra_levels[k];
    levels.push_back({{"level", f.level}, {"ok", f.ok},
                      {"angle_deg", f.ok ? json(f.angle_deg) : json(nullptr)},
                      {"sigma_deg", k < s.extra_level_sigma_deg.size() ? s.extra_level_sigma_deg[k] : 0.0}});
  }
  j["angle_by_level"] = levels;
  const auto& al = s.diag.active_layer;
  j["active_layer_ok"] = al.ok;
  j["active_layer_reason"] = al.reason;
  j["active_layer_m"] = al.ok ? json(al.thickness_m) : json(nullptr);
  j["active_layer_sigma_m"] = s.layer_sigma_m;
  j["active_layer_bootstrap_ok"] = s.n_boot_layer_ok;
  j["r_surface_m"] = al.r_surface_m;
  j["r_zero_m"] = al.r_zero_m;
  j["u_surface_m_s"] = al.u_surface_m_s;
  json prof = json::array();
  for (const auto& p : s.profile)
    prof.push_back({{"r_over_R", p.r_over_R}, {"u_t", p.u_t}, {"sigma", p.sigma},
                    {"alpha", p.alpha}, {"in_bed", p.in_bed}, {"n_valid", p.n_valid}});
  j["profile"] = prof;
  json files = json::array();
  for (size_t k = 0; k < s.files.size(); ++k)
    files.push_back({{"file", s.files[k].file}, {"sha256", s.sha256[k]}, {"rows", s.files[k].rows},
                     {"tracers", s.files[k].tracers}, {"t_first_s", s.files[k].t_first},
                     {"t_last_s", s.files[k].t_last}, {"median_dt_s", s.files[k].median_dt},
                     {"rows_out_of_order", s.files[k].out_of_order},
                     {"rows_repeated_time_dropped", s.files[k].repeated}});
  j["files"] = files;
  j["settings"] = {
      {"header", s.header.source},
      {"units", s.header.units},
      {"radius_m", s.header.radius_m()},
      {"centre", {s.header.centre.x(), s.header.centre.y(), s.header.centre.z()}},
      {"axis", {s.header.axis.x(), s.header.axis.y(), s.header.axis.z()}},
      {"up", {s.header.up.x(), s.header.up.y(), s.header.up.z()}},
      {"alpha_bulk", s.header.alpha_bulk},
      {"cell_size_m", st.cell_size_m},
      {"cells", s.mesh.num_cells()},
      {"velocity_method", "local quadratic least-squares fit (Savitzky-Golay type), centred window"},
      {"window_samples", 2 * s.window_m + 1},
      {"window_s", (2 * s.window_m) * s.median_dt},
      {"median_dt_s", s.median_dt},
      {"samples", s.samples},
      {"residence_time_s", s.used_time_s},
      {"outside_fraction", s.outside_fraction},
      {"use_fraction", st.use_fraction},
      {"normalisation", "alpha = kappa * occupancy, kappa: solids volume / area of cells with alpha >= iso_level = alpha_bulk"},
      {"kappa_m2_s", s.field.kappa},
      {"bed_area_m2", s.field.bed_area_m2},
      {"iso_level", st.spec.iso_level},
      {"fit_fraction", st.spec.fit_fraction},
      {"profile_angle_deg", st.spec.profile_angle_rad * 180.0 / kPi},
      {"profile_points", st.spec.profile_points},
      {"wall_margin_m", st.options.wall_margin_m > 0 ? st.options.wall_margin_m : std::max(3e-3, st.cell_size_m)},
      {"bootstrap_replicates", s.n_boot},
      {"bootstrap_blocks", s.n_blocks},
      {"block_s", s.block_s},
      {"seed", st.seed},
      {"min_valid_fraction", st.min_valid_fraction},
      {"sort_times", st.sort_times}};
  j["bootstrap_angles_deg"] = s.boot_angles_deg;
  j["bootstrap_active_layer_m"] = s.boot_layers_m;
  json line = {{"point", {s.diag.surface.line_point.x(), s.diag.surface.line_point.y()}},
               {"direction", {s.diag.surface.line_direction.x(), s.diag.surface.line_direction.y()}},
               {"chord_first", {s.diag.surface.chord_first.x(), s.diag.surface.chord_first.y()}},
               {"chord_last", {s.diag.surface.chord_last.x(), s.diag.surface.chord_last.y()}}};
  j["fitted_line"] = line;
  return j.dump(1);
}

std::string merge_speed_document(const std::string& doc, const std::string& speed,
                                 const std::string& label, const std::string& date) {
  using nlohmann::json;
  json d = doc.empty() ? json::object() : json::parse(doc);
  json sp = json::parse(speed);
  // A document holds targets only: a speed without an angle of repose is not merged.
  if (sp.value("angle_of_repose_deg", json()).is_null())
    throw std::invalid_argument("merge_speed_document: the speed at " + num(sp.value("rpm", 0.0)) +
                                " rpm has no angle of repose and is not a target");
  d["label"] = label;
  d["date"] = date;
  d["generator"] = "drumcal targets";
  d["provenance"] = provenance_json();  // of the last run that wrote the document
  if (!d.contains("speeds")) d["speeds"] = json::array();
  json keep = json::array();
  for (const auto& e : d["speeds"])
    if (std::abs(e.value("rpm", 0.0) - sp.value("rpm", 0.0)) > 1e-9) keep.push_back(e);
  keep.push_back(sp);
  std::sort(keep.begin(), keep.end(),
            [](const json& a, const json& b) { return a.value("rpm", 0.0) < b.value("rpm", 0.0); });
  d["speeds"] = keep;
  return d.dump(1);
}

std::string details_file_name(const std::string& stem, const std::string& doc) {
  return stem + ".details-" + sha256_hex(doc).substr(0, 12) + ".json";
}

std::string targets_toml(const std::string& doc_text, const std::string& details) {
  using nlohmann::json;
  const json d = json::parse(doc_text);
  std::ostringstream os;
  os << "# Calibration targets written by `drumcal targets` from tracer trajectories, with the\n"
        "# forward model's own diagnostics (solver/diagnostics). Format: inverse/targets.hpp.\n"
        "# Details (bootstrap replicates, per-level angles, settings): the .json beside this file\n"
        "# named by provenance.details.\n";
  os << "# Written by drumcal " << drumcal_version() << " (git " << git_revision()
     << "); the provenance block of the .json beside this file gives the libraries and command line.\n";
  os << "title = " << toml_string("targets from tracer trajectories: " + d.value("label", std::string())) << "\n\n";
  os << "[provenance]\n";
  os << "label = " << toml_string(d.value("label", std::string())) << "\n";
  if (!details.empty()) {
    os << "details = " << toml_string(details) << "\n";
    os << "details_sha256 = " << toml_string(sha256_hex(doc_text)) << "\n";
  }
  std::string sources, how;
  json files = json::array();
  for (const auto& s : d["speeds"]) {
    for (const auto& f : s["files"]) {
      files.push_back({{"file", f["file"]}, {"sha256", f["sha256"]}});
      sources += (sources.empty() ? "" : ", ") + f["file"].get<std::string>();
    }
    const json& st = s["settings"];
    std::ostringstream h;
    h << num(s["rpm"].get<double>()) << " rpm: " << s["files"].size() << " file(s), "
      << st["samples"].get<long>() << " samples, median dt " << num(st["median_dt_s"].get<double>()) << " s; velocity "
      << st["velocity_method"].get<std::string>() << " over " << st["window_samples"].get<int>()
      << " samples; occupancy on a DrumMesh of " << num(st["cell_size_m"].get<double>()) << " m cells ("
      << st["cells"].get<int>() << "), alpha_bulk " << num(st["alpha_bulk"].get<double>())
      << "; iso_level " << num(st["iso_level"].get<double>()) << ", fit_fraction " << num(st["fit_fraction"].get<double>())
      << ", profile angle " << num(st["profile_angle_deg"].get<double>()) << " deg, wall margin "
      << num(st["wall_margin_m"].get<double>()) << " m; use_fraction " << num(st["use_fraction"].get<double>())
      << "; block bootstrap: " << st["bootstrap_replicates"].get<int>() << " replicates of "
      << st["bootstrap_blocks"].get<int>() << " blocks of " << num(st["block_s"].get<double>(), 4) << " s, seed "
      << st["seed"].get<unsigned long>() << ". ";
    how += h.str();
  }
  os << "source = " << toml_string(sources) << "\n";
  os << "how = " << toml_string("drumcal targets (solver/pept + solver/diagnostics): " + how) << "\n";
  os << "date = " << toml_string(d.value("date", std::string())) << "\n";
  os << "uncertainty_policy = "
     << toml_string("sigmas are block-bootstrap spreads: half the central 68 % interval of the "
                    "replicates (sampling error of the recording only; add model and definition "
                    "uncertainty in the fit if needed)")
     << "\n";
  os << "files = [\n";
  for (const auto& f : files)
    os << "  { file = " << toml_string(f["file"].get<std::string>()) << ", sha256 = "
       << toml_string(f["sha256"].get<std::string>()) << " },\n";
  os << "]\n";
  for (const auto& s : d["speeds"]) {
    // A speed without an angle (in a document of an earlier version) is no target: a comment.
    if (s["angle_of_repose_deg"].is_null()) {
      os << "\n# " << num(s["rpm"].get<double>(), 10) << " rpm left out: no angle of repose ("
         << s.value("reason", std::string()) << ")\n";
      continue;
    }
    os << "\n[[speed]]\nrpm = " << num(s["rpm"].get<double>(), 10) << "\n";
    os << "angle_of_repose_deg = " << num(s["angle_of_repose_deg"].get<double>(), 8) << "\n";
    const double asig = s["angle_sigma_deg"].get<double>();
    os << "angle_sigma_deg = " << num(asig > 0 ? asig : 1e-6, 6)
       << (asig > 0 ? "" : "  # no bootstrap spread available (fewer than 2 blocks)") << "\n";
    if (!s["active_layer_m"].is_null()) {
      os << "active_layer_m = " << num(s["active_layer_m"].get<double>(), 6) << "\n";
      const double lsig = s["active_layer_sigma_m"].get<double>();
      if (lsig > 0) os << "active_layer_sigma_m = " << num(lsig, 6) << "\n";
    } else {
      os << "# no active layer: " << s.value("active_layer_reason", std::string()) << "\n";
    }
    os << "profile = [  # [r_over_R, u_t_m_s, sigma_m_s]\n";
    for (const auto& p : s["profile"]) {
      const double sg = p["sigma"].get<double>();
      os << "  [" << num(p["r_over_R"].get<double>(), 6) << ", " << num(p["u_t"].get<double>(), 6) << ", "
         << num(sg > 0 ? sg : 1e-6, 4) << "],"
         << (p["in_bed"].get<bool>() ? "" : "  # alpha below the iso-level (freeboard side)") << "\n";
    }
    os << "]\n";
  }
  return os.str();
}

}  // namespace drumcal::pept
