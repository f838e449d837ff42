/// drumcal targets TRACERS... [--drum FILE] --out FILE: PEPT tracer trajectories in, calibration
/// targets out, measured with the forward model's own diagnostics (issue 8).
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "core/flow_field.hpp"
#include "common/atomic_file.hpp"
#include "output/plots.hpp"
#include "common/progress.hpp"
#include "output/vtk_writer.hpp"
#include "pept/pept_targets.hpp"
#include "common/input_error.hpp"
#include "common/input_file.hpp"
#include "scene/schema.hpp"

namespace drumcal::app {
namespace {

namespace fs = std::filesystem;

/// The details document of an existing targets file: the file its provenance.details names, or
/// `<stem>.json` beside it for a targets file without that key (written before it existed, or
/// by hand). An unreadable TOML gives the `<stem>.json` name; the fit's reader reports its errors.
fs::path details_of(const fs::path& toml_path) {
  const fs::path folder = toml_path.parent_path().empty() ? fs::path(".") : toml_path.parent_path();
  try {
    const toml::table t = toml::parse_file(toml_path.string());
    if (const auto name = t["provenance"]["details"].value<std::string>(); name && !name->empty())
      return folder / *name;
  } catch (const std::exception&) {
  }
  return fs::path(toml_path).replace_extension(".json");
}

/// Removes the details files of `toml_path` other than `keep`: `<stem>.details-<12 hex>.json`,
/// and `<stem>.json` when it is a document written by drumcal targets. Returns how many.
int remove_unnamed_details(const fs::path& toml_path, const std::string& keep) {
  const fs::path folder = toml_path.parent_path().empty() ? fs::path(".") : toml_path.parent_path();
  const std::string stem = toml_path.stem().string(), prefix = stem + ".details-";
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    bool ours = false;
    if (name.size() == prefix.size() + 12 + 5 && name.compare(0, prefix.size(), prefix) == 0 &&
        name.compare(name.size() - 5, 5, ".json") == 0)
      ours = std::all_of(name.begin() + prefix.size(), name.end() - 5,
                         [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; });
    else if (name == stem + ".json") {
      std::ifstream in(e.path());
      std::stringstream ss;
      ss << in.rdbuf();
      const auto j = nlohmann::json::parse(ss.str(), nullptr, false);
      ours = j.is_object() && j.value("generator", std::string()) == "drumcal targets";
    }
    if (ours && name != keep && fs::remove(e.path(), ec)) ++n;
  }
  return n;
}

struct TargetsOptions {
  std::vector<std::string> tracers;
  std::string drum, out, units, sense, plots, reference_profile, label = "tracer trajectories";
  double rpm = 0, radius = 0, alpha_bulk = 0;
  std::vector<double> centre, axis, up;
  bool append = false, no_plots = false;
  bool rpm_given = false, radius_given = false, alpha_bulk_given = false;  ///< on the command line
  pept::TargetsSettings settings;
};

/// A reference profile for the picture: CSV with a header naming r_over_R and u_t_m_s (and
/// optionally u_t_stderr_m_s), e.g. the DEM targets' profile_*rpm.csv.
ProfileSeries read_reference_profile(const std::string& path) {
  if (const std::string why = input_file_problem(path); !why.empty())
    throw InputError(path + ": cannot open reference profile (--reference-profile): " + why);
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> cols;
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cols.push_back(c);
  }
  int cr = -1, cu = -1, cs = -1;
  for (int i = 0; i < static_cast<int>(cols.size()); ++i) {
    if (cols[i] == "r_over_R") cr = i;
    if (cols[i] == "u_t_m_s" || cols[i] == "u_t") cu = i;
    if (cols[i] == "u_t_stderr_m_s") cs = i;
  }
  if (cr < 0 || cu < 0) throw InputError(path + ":1: the header must name r_over_R and u_t_m_s");
  ProfileSeries s;
  s.label = "reference: " + std::filesystem::path(path).filename().string();
  s.points_only = true;
  int n = 1;
  while (std::getline(in, line)) {
    ++n;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) f.push_back(c);
    try {
      s.r_over_R.push_back(std::stod(f.at(cr)));
      s.u_t.push_back(std::stod(f.at(cu)));
    } catch (const std::exception&) {
      throw InputError(path + ":" + std::to_string(n) + ": not a number in r_over_R or u_t_m_s");
    }
  }
  (void)cs;
  return s;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

std::string rpm_tag(double rpm) {
  std::ostringstream os;
  os << rpm;
  return os.str() + "rpm";
}

Eigen::Vector3d vec(const std::vector<double>& v, const std::string& opt) {
  if (v.size() != 3) throw InputError(opt + ": give three numbers, e.g. " + opt + " 0,0,1");
  return {v[0], v[1], v[2]};
}

/// Output folders this run creates: removed again (while empty) if the run fails before writing
/// into them, so that a bad input or a failure in the processing leaves no empty folders behind.
class NewFolders {
 public:
  /// Creates `dir` like ensure_writable_directory; --out/--plots name it in the error.
  void ensure(const std::string& dir, const std::string& option) {
    fs::path p = fs::absolute(dir).lexically_normal();
    std::vector<fs::path> missing;
    for (fs::path q = p; !q.empty() && !fs::exists(q); q = q.parent_path()) {
      missing.push_back(q);
      if (q == q.parent_path()) break;
    }
    created_.insert(created_.end(), missing.begin(), missing.end());  // deepest first
    try {
      ensure_writable_directory(dir);
    } catch (const std::runtime_error& e) {
      throw InputError(option + ": " + e.what());
    }
  }
  void keep() { created_.clear(); }
  ~NewFolders() {
    std::error_code ec;
    // Deepest first, so that a parent goes after the folders made inside it.
    std::sort(created_.begin(), created_.end(), [](const fs::path& a, const fs::path& b) {
      return a.native().size() > b.native().size();
    });
    for (const auto& d : created_)
      if (fs::is_directory(d, ec) && fs::is_empty(d, ec)) fs::remove(d, ec);
  }

 private:
  std::vector<fs::path> created_;
};

void run(const TargetsOptions& o) {
  pept::DrumHeader h;
  std::string where = "command line";
  if (!o.drum.empty()) {
    h = pept::read_drum_header(o.drum);
    where = o.drum + " / command line";
  }
  if (!o.units.empty()) h.units = o.units;
  // A value given on the command line is checked as given (0 is not "use the header").
  if (o.rpm_given) {
    if (!(o.rpm > 0 && o.rpm <= 1000))
      throw InputError("--rpm: " + format_double(o.rpm) +
                       " is outside the allowed range (0, 1000] rpm (the sense is --sense ccw|cw)");
    h.rpm = o.rpm;
  }
  if (!o.sense.empty()) h.sense = o.sense;
  if (o.radius_given) {
    if (!(o.radius > 0 && std::isfinite(o.radius)))
      throw InputError("--radius: " + format_double(o.radius) +
                       " is outside the allowed range (0, inf) (in --units / drum.units)");
    h.radius = o.radius;
  }
  if (o.alpha_bulk_given) {
    if (!(o.alpha_bulk > 0 && o.alpha_bulk < 1))
      throw InputError("--alpha-bulk: " + format_double(o.alpha_bulk) + " is outside the allowed range (0, 1)");
    h.alpha_bulk = o.alpha_bulk;
  }
  if (!o.centre.empty()) h.centre = vec(o.centre, "--centre");
  if (!o.axis.empty()) h.axis = vec(o.axis, "--axis");
  if (!o.up.empty()) h.up = vec(o.up, "--up");
  pept::validate_header(h, where);
  pept::validate_settings(o.settings, h);
  for (const auto& f : o.tracers)
    if (const std::string why = input_file_problem(f); !why.empty())
      throw InputError(f + ": tracer file " + why);

  const fs::path out(o.out);
  // The output paths are checked before the computation: files, not folders; an append has the
  // document (the details file) that holds the speeds already in the TOML.
  std::error_code ec;
  if (o.out.empty() || o.out.back() == '/' || fs::is_directory(out, ec))
    throw InputError("--out: '" + o.out + "' is a folder; give the targets file to write, e.g. " +
                     (out / "targets.toml").string());
  if (out.extension() == ".json")
    throw InputError("--out: '" + o.out + "' ends in .json, the extension of the details file beside it; "
                     "give a .toml name");
  const fs::path out_folder = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  const fs::path previous_details = fs::exists(out, ec) ? details_of(out) : fs::path();
  if (o.append && fs::exists(out, ec) && !fs::exists(previous_details, ec))
    throw InputError("--append: " + previous_details.string() + " (the document of the speeds in " + o.out +
                     ") is missing; appending would drop the speeds already in " + o.out +
                     " (allowed: --append beside its details file, or a new --out without --append)");
  std::string doc;
  if (o.append && fs::exists(out, ec)) {
    if (fs::is_directory(previous_details, ec))
      throw InputError("--append: the details file '" + previous_details.string() + "' is a folder");
    std::ifstream in(previous_details);
    std::stringstream ss;
    ss << in.rdbuf();
    doc = ss.str();
    try {
      (void)pept::targets_toml(doc);  // a readable document of speeds
    } catch (const std::exception& e) {
      throw InputError("--append: " + previous_details.string() + " is not a document written by drumcal targets (" +
                       e.what() + ")");
    }
  }
  // The reference profile drawn on the picture is read now, not after the computation.
  if (!o.reference_profile.empty() && !o.no_plots) (void)read_reference_profile(o.reference_profile);
  const std::string out_dir = out_folder.string();
  NewFolders folders;
  folders.ensure(out_dir, "--out");
  const std::string plots_dir =
      o.plots.empty() ? (out.parent_path() / (out.stem().string() + "_plots")).string() : o.plots;
  if (!o.no_plots) folders.ensure(plots_dir, o.plots.empty() ? "--out (its _plots folder)" : "--plots");

  ProgressLine progress("targets " + rpm_tag(h.rpm) + " bootstrap", o.settings.bootstrap, "rep");
  const auto t0 = std::chrono::steady_clock::now();
  pept::SpeedTargets s = pept::build_speed_targets(o.tracers, h, o.settings, &progress);
  progress.finish();
  // The targets file names its tracer files relative to its own folder, where the fit's reader
  // looks for them to verify their checksums (inverse/targets.hpp).
  std::vector<std::string> given;
  for (auto& f : s.files) {
    given.push_back(f.file);
    f.file = fs::absolute(f.file).lexically_normal().lexically_relative(fs::absolute(out_dir).lexically_normal()).string();
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::string tag = rpm_tag(h.rpm);
  if (!o.no_plots) {
    FlowField ff;
    ff.resize(s.mesh.num_cells());
    ff.alpha_s = s.field.alpha;
    ff.us_x = s.field.ux;
    ff.us_y = s.field.uy;
    write_vtu((fs::path(plots_dir) / ("occupancy_" + tag + ".vtu")).string(), s.mesh, ff, 0.0,
              {{"occupancy_s_per_m2", s.field.occupancy}});
    FlowPlotOptions po;
    po.title = o.label + "\\n" + tag + ": solids fraction from occupancy (" +
               std::to_string(s.files.size()) + " file(s), " + std::to_string(s.samples) + " samples)";
    po.field_label = "alpha_s from occupancy (colours saturate at 1)";
    po.colour_max = std::max(0.63, std::min(1.0, s.field.alpha.maxCoeff()));
    plot_flow_pattern(plots_dir, "occupancy_" + tag, s.mesh, s.field.alpha, s.field.ux, s.field.uy,
                      s.diag, po);
    ProfileSeries ps;
    ps.label = "u_t from trajectories (+- 1 bootstrap sd)";
    for (const auto& p : s.profile) {
      ps.r_over_R.push_back(p.r_over_R);
      ps.u_t.push_back(p.u_t);
      ps.sigma.push_back(p.sigma);
    }
    std::vector<ProfileSeries> series{ps};
    if (!o.reference_profile.empty()) series.push_back(read_reference_profile(o.reference_profile));
    std::ostringstream title;
    title << o.label << "\\n" << tag << ": velocity profile on the 30-degree line";
    plot_profiles(plots_dir, "profile_" + tag, series, s.omega, s.mesh.radius(), title.str());
  }

  std::ostringstream msg;
  msg.precision(4);
  msg << "drumcal targets: " << tag << ", " << s.samples << " samples in " << s.n_blocks
      << " blocks of " << s.block_s << " s, window " << 2 * s.window_m + 1 << " samples, "
      << s.mesh.num_cells() << " cells, " << wall << " s\n";
  if (s.diag.surface.ok)
    msg << "  angle of repose " << s.diag.surface.angle_deg << " +- " << s.angle_sigma_deg
        << " deg (bootstrap sigma, " << s.n_boot_angle_ok << "/" << s.n_boot << " replicates ok)\n";
  if (s.diag.active_layer.ok)
    msg << "  active layer " << s.diag.active_layer.thickness_m * 1e3 << " +- " << s.layer_sigma_m * 1e3
        << " mm (" << s.n_boot_layer_ok << "/" << s.n_boot << ")\n";
  else
    msg << "  no active layer: " << s.diag.active_layer.reason << "\n";
  for (size_t k = 0; k < s.files.size(); ++k)
    if (const auto& f = s.files[k]; f.out_of_order > 0 || f.repeated > 0)
      msg << "  " << given[k] << ": --sort-times moved " << f.out_of_order << " row(s) into time order and dropped "
          << f.repeated << " repeated time stamp(s)\n";
  if (!s.diag.surface.ok) {
    // No target: the document and the targets file stay as they were; the details of this
    // attempt go to a failure record beside them.
    const fs::path failed = fs::path(out).replace_extension("").string() + "_" + tag + ".failed.json";
    write_text_atomically(failed.string(), pept::speed_json(s, o.settings));
    std::cerr << msg.str();
    throw std::runtime_error("no angle of repose from the trajectories (" + s.diag.surface.reason +
                             "); " + o.out + " and its details left as they were; this attempt's details in " +
                             failed.string());
  }
  doc = pept::merge_speed_document(doc, pept::speed_json(s, o.settings), o.label, utc_now());
  // One commit point: the details file has a new, content-addressed name and is complete on disk
  // before the targets file that names it replaces the old one. A kill before the second rename
  // leaves the previous pair and an unnamed details file; after it, the new pair and the previous
  // details file, which the lines below remove (and the next run, if they do not get to it).
  const std::string details = pept::details_file_name(out.stem().string(), doc);
  const fs::path details_path = out_folder / details;
  write_text_atomically(details_path.string(), doc);
  // Test hook (as DRUMCAL_ENSEMBLE_STOP_AFTER): end as a kill between the two writes would.
  if (std::getenv("DRUMCAL_TARGETS_EXIT_BEFORE_COMMIT") != nullptr) std::_Exit(137);
  write_text_atomically(o.out, pept::targets_toml(doc, details));
  folders.keep();
  const int removed = remove_unnamed_details(out, details);
  msg << "  profile: " << s.profile.size() << " points; details in " << details_path.string() << "\n";
  if (removed > 0) msg << "  removed " << removed << " earlier details file(s) of " << o.out << "\n";
  std::cerr << msg.str();
  std::cerr << "  wrote " << o.out << "\n";
}

}  // namespace

void register_targets(CLI::App& app) {
  auto o = std::make_shared<TargetsOptions>();
  auto* cmd = app.add_subcommand(
      "targets",
      "Process PEPT tracer trajectories (CSV t_s,x,y,z[,id]) into calibration targets with the "
      "forward model's own diagnostics: angle of repose at the alpha_s = 0.3 iso-line of the "
      "occupancy field, the 30-degree velocity profile and the active layer, with block-bootstrap "
      "standard deviations. Writes a targets TOML that 'drumcal fit' reads, a JSON with all "
      "details beside it, and PNG/VTU pictures. One speed per run; --append adds a speed to an "
      "existing output.");
  cmd->add_option("tracers", o->tracers, "tracer CSV files (one speed)")->required();
  cmd->add_option("--drum", o->drum, "drum header TOML ([drum] units, centre, radius, axis, up, rpm, sense, alpha_bulk)");
  cmd->add_option("--out", o->out, "targets TOML to write (its details, a .json named in its provenance.details, go beside it)")->required();
  cmd->add_option("--units", o->units, "units of the positions, centre and radius")->check(CLI::IsMember({"m", "mm"}));
  auto* rpm_opt = cmd->add_option("--rpm", o->rpm, "rotation speed [rpm], in (0, 1000]");
  cmd->add_option("--sense", o->sense, "rotation sense seen from the +axis side")->check(CLI::IsMember({"ccw", "cw"}));
  auto* radius_opt = cmd->add_option("--radius", o->radius, "drum radius (in --units), > 0");
  cmd->add_option("--centre", o->centre, "drum centre x,y,z (in --units)")->delimiter(',')->expected(3);
  cmd->add_option("--axis", o->axis, "drum axis x,y,z")->delimiter(',')->expected(3);
  cmd->add_option("--up", o->up, "vertical x,y,z")->delimiter(',')->expected(3);
  auto* alpha_opt = cmd->add_option("--alpha-bulk", o->alpha_bulk, "bulk solids fraction of the bed, in (0, 1) (default 0.6)");
  cmd->add_option("--cell-size", o->settings.cell_size_m, "occupancy grid cell size [m] (default 0.005)");
  cmd->add_option("--window-s", o->settings.window_s, "velocity fit window [s], in (0, 1] (default 0.021)");
  cmd->add_option("--block-s", o->settings.block_s, "bootstrap block length [s], > 0 (default 0: one revolution)");
  cmd->add_option("--bootstrap", o->settings.bootstrap, "bootstrap replicates, in [20, 100000] (default 200)");
  cmd->add_flag("--sort-times", o->settings.sort_times,
                "sort each tracer's rows by time and drop repeated time stamps (default: such rows are an error)");
  cmd->add_option("--seed", o->settings.seed, "bootstrap random seed, >= 0 (default 1)")
      ->check(finite_number_above_zero(true));
  cmd->add_option("--use-fraction", o->settings.use_fraction, "use the first fraction of each recording, (0,1]");
  cmd->add_option("--profile-points", o->settings.spec.profile_points, "profile samples from r = 0 to R (default 21)");
  cmd->add_option("--wall-margin", o->settings.options.wall_margin_m,
                  "the surface iso-line is cut at r = R - margin [m] (default max(0.003, cell size))");
  cmd->add_option("--label", o->label, "what the data are (goes into provenance.label)");
  cmd->add_option("--plots", o->plots, "folder for PNG/VTU pictures (default: <out stem>_plots)");
  cmd->add_option("--reference-profile", o->reference_profile,
                  "CSV (r_over_R,u_t_m_s) drawn on the profile picture for comparison");
  cmd->add_flag("--no-plots", o->no_plots, "skip pictures");
  cmd->add_flag("--append", o->append, "add/replace this speed in an existing --out (via its details file)");
  cmd->callback([o, rpm_opt, radius_opt, alpha_opt] {
    o->rpm_given = rpm_opt->count() > 0;
    o->radius_given = radius_opt->count() > 0;
    o->alpha_bulk_given = alpha_opt->count() > 0;
    run(*o);
  });
}

}  // namespace drumcal::app
