#include "common/provenance.hpp"
#include "fidelity/ladder.hpp"

#include <algorithm>
#include <cctype>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "common/atomic_file.hpp"
#include "common/gnuplot.hpp"
#include "common/progress.hpp"
#include "common/input_error.hpp"
#include "forward/drum_model.hpp"
#include "scene/scene_io.hpp"
#include "scene/schema.hpp"

namespace drumcal {

namespace {

namespace fs = std::filesystem;

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string o;
  for (size_t i = 0; i < v.size(); ++i) o += (i ? sep : "") + v[i];
  return o;
}

/// "NAME: a=b, c=d" as the user would write it again (for messages).
std::string rung_text(const RungSpec& r) { return r.name + ": " + join(r.overrides, ", "); }

/// Folder name of a run: "NN-" and the name in lower-case letters, digits and '-'.
std::string run_folder(size_t index, const std::string& name) {
  char num[16];
  std::snprintf(num, sizeof num, "%02zu-", index);
  std::string slug;
  for (char c : name) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isalnum(u)) slug += static_cast<char>(std::tolower(u));
    else if (c == '.') slug += 'p';
    else if (!slug.empty() && slug.back() != '-') slug += '-';
  }
  while (!slug.empty() && slug.back() == '-') slug.pop_back();
  return num + (slug.empty() ? std::string("run") : slug);
}

std::string fmt(double v, int prec) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

std::string fmt_g(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

/// One CSV field (RFC 4180: quoted when it holds a comma, a quote or a line break).
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

std::string csv_opt(const std::optional<double>& v) { return v ? fmt_g(*v) : ""; }

nlohmann::json json_opt(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

/// A single-quoted gnuplot string.
std::string gp_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += (c == '\'') ? std::string("''") : std::string(1, c);
  return o + "'";
}

/// True when `dir` holds a finished run (result.json) of exactly this resolved scene.
bool same_run(const std::string& dir, const Scene& scene) {
  const fs::path d(dir);
  if (!fs::exists(d / "result.json")) return false;
  std::ifstream in(d / "scene.resolved.toml");
  if (!in) return false;
  std::stringstream text;
  text << in.rdbuf();
  return text.str() == scene_to_toml(scene);
}

/// One run of the ladder: the model's case and fidelity (the rung's overrides) and the scene
/// they resolve to (for --resume: an earlier folder of the same resolved scene is reused).
struct Task {
  Scene scene;
  Fidelity fidelity;
  Case run;       ///< rpm, the noise parameter, output_dir
  LadderRow row;  ///< name, overrides, output_dir, is_reference filled in
  long noise_of = -1;  ///< index of the task whose noise probe this is (-1: a row of the table)
};

/// The float key `key` of the scene multiplied by (1 + rel), in the key's file unit
/// (InputError naming --noise).
double perturbed_value(const Scene& scene, const std::string& key, double rel) {
  const KeyInfo* k = find_key(key);
  if (!k)
    throw InputError("--noise " + key + ": not a scene key (" + key_hint(key) + ")");
  if (k->type != KeyType::kFloat)
    throw InputError("--noise " + key + ": a " + std::string(k->type_name()) +
                     " key; the noise probe needs a float key");
  if (!(rel >= 0.0 && rel <= 0.5))
    throw InputError("--noise " + key + "=" + fmt_g(rel) + ": the relative change must be in [0, 0.5]");
  Scene s = scene;
  const double file_value = *k->f(s) / k->to_si;
  return file_value * (1.0 + rel);
}

}  // namespace

// --- rung text and the default ladder ----------------------------------------------------------

RungSpec parse_rung(const std::string& text) {
  const std::string where = "--rung '" + text + "'";
  const auto colon = text.find(':');
  if (colon == std::string::npos)
    throw InputError(where + ": expected \"NAME: key=value, key=value\" (no ':' after the name)");
  RungSpec r;
  r.name = trim(text.substr(0, colon));
  if (r.name.empty()) throw InputError(where + ": the rung name before ':' is empty");
  const std::string rest = text.substr(colon + 1);
  if (trim(rest).empty()) return r;  // the scene as it is
  std::vector<std::string> items;
  std::string cur;
  int depth = 0;
  char quote = 0;
  for (char c : rest) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '[') {
      ++depth;
    } else if (c == ']') {
      --depth;
    } else if (c == ',' && depth == 0) {
      items.push_back(cur);
      cur.clear();
      continue;
    }
    cur += c;
  }
  items.push_back(cur);
  for (size_t i = 0; i < items.size(); ++i) {
    const std::string item = trim(items[i]);
    const std::string which = where + ": override " + std::to_string(i + 1);
    if (item.empty()) throw InputError(which + " is empty (a stray ',')");
    const auto eq = item.find('=');
    if (eq == std::string::npos) throw InputError(which + " '" + item + "': expected key=value (no '=')");
    const std::string key = trim(item.substr(0, eq)), value = trim(item.substr(eq + 1));
    if (key.empty()) throw InputError(which + " '" + item + "': the key before '=' is empty");
    if (value.empty()) throw InputError(which + " '" + item + "': no value after '='");
    r.overrides.push_back(key + "=" + value);
  }
  return r;
}

std::vector<RungSpec> default_ladder() {
  const std::string g10 = "numerics.cell_size_m=0.01", g75 = "numerics.cell_size_m=0.0075",
                    g5 = "numerics.cell_size_m=0.005", g25 = "numerics.cell_size_m=0.0025";
  const std::string auto_on = "numerics.auto_steady=true", quarter = "numerics.steady_window_revolutions=0.25";
  const std::string two_rev = "numerics.revolutions=2", last_one = "numerics.average_revolutions=1";
  return {
      {"10mm auto-steady 1/4 rev", {g10, auto_on, quarter}},
      {"10mm auto-steady 1/2 rev", {g10, auto_on}},
      {"10mm 6 rev", {g10}},
      {"10mm 6 rev Theta transport", {g10, "models.granular_temperature.model=transport"}},
      {"10mm steady", {g10, "numerics.mode=steady"}},
      {"7.5mm auto-steady 1/4 rev", {g75, auto_on, quarter}},
      {"7.5mm 6 rev", {g75}},
      {"5mm auto-steady 1/4 rev", {g5, auto_on, quarter}},
      {"5mm 2 rev, last 1 averaged", {g5, two_rev, last_one}},
      {"5mm steady", {g5, "numerics.mode=steady"}},
      // a finer grid than the reference's: the reference's own grid error (a candidate reference)
      {"2.5mm auto-steady 1/4 rev", {g25, auto_on, quarter}},
      {"2.5mm 2 rev, last 1 averaged", {g25, two_rev, last_one}},
  };
}

// --- errors and the Pareto front ----------------------------------------------------------------

std::optional<double> profile_rms_difference(const std::vector<ProfileSample>& rung,
                                             const std::vector<ProfileSample>& reference) {
  std::vector<ProfileSample> a = rung;
  std::sort(a.begin(), a.end(), [](const auto& x, const auto& y) { return x.r_over_R < y.r_over_R; });
  if (a.size() < 2) return std::nullopt;
  double sum = 0.0;
  int n = 0;
  for (const auto& q : reference) {
    const double x = q.r_over_R;
    if (x < a.front().r_over_R || x > a.back().r_over_R) continue;  // no extrapolation
    // the segment [x0, x1] that holds x
    size_t k = 0;
    while (k + 2 < a.size() && x >= a[k + 1].r_over_R) ++k;
    const double x0 = a[k].r_over_R, x1 = a[k + 1].r_over_R;
    const double u = x == x1   ? a[k + 1].u_t  // exact at the nodes (a run against itself gives 0)
                     : x1 > x0 ? a[k].u_t + (a[k + 1].u_t - a[k].u_t) * (x - x0) / (x1 - x0)
                               : a[k].u_t;
    sum += (u - q.u_t) * (u - q.u_t);
    ++n;
  }
  if (n == 0) return std::nullopt;
  return std::sqrt(sum / n);
}

std::vector<bool> pareto_front(const std::vector<ParetoPoint>& points) {
  std::vector<bool> front(points.size(), false);
  for (size_t i = 0; i < points.size(); ++i) {
    const ParetoPoint& p = points[i];
    if (!p.eligible) continue;
    bool dominated = false;
    for (size_t j = 0; j < points.size() && !dominated; ++j) {
      const ParetoPoint& o = points[j];
      if (j == i || !o.eligible) continue;
      const bool no_worse = o.wall_time_s <= p.wall_time_s && o.angle_error_deg <= p.angle_error_deg &&
                            o.profile_rms_m_s <= p.profile_rms_m_s;
      const bool better = o.wall_time_s < p.wall_time_s || o.angle_error_deg < p.angle_error_deg ||
                          o.profile_rms_m_s < p.profile_rms_m_s;
      dominated = no_worse && better;
    }
    front[i] = !dominated;
  }
  return front;
}

void evaluate_ladder(std::vector<LadderRow>& rows, const LadderRow& reference) {
  std::vector<ParetoPoint> pts;
  for (auto& r : rows) {
    r.angle_error_deg.reset();
    r.profile_rms_m_s.reset();
    r.active_layer_error_m.reset();
    if (r.status == "ok" && reference.status == "ok") {
      if (r.angle_deg() && reference.angle_deg())
        r.angle_error_deg = std::abs(*r.angle_deg() - *reference.angle_deg());
      r.profile_rms_m_s = profile_rms_difference(r.run.profile, reference.run.profile);
      if (r.active_layer_m() && reference.active_layer_m())
        r.active_layer_error_m = std::abs(*r.active_layer_m() - *reference.active_layer_m());
    }
    ParetoPoint p;
    const double wall = r.run.wall_time_s;
    p.eligible = r.angle_error_deg && r.profile_rms_m_s && std::isfinite(wall) && wall > 0;
    if (p.eligible) {
      p.wall_time_s = wall;
      p.angle_error_deg = *r.angle_error_deg;
      p.profile_rms_m_s = *r.profile_rms_m_s;
    }
    pts.push_back(p);
  }
  const auto front = pareto_front(pts);
  for (size_t i = 0; i < rows.size(); ++i) rows[i].pareto = front[i];
}

// --- the reference from a run folder ------------------------------------------------------------

LadderRow read_run_row(const std::string& dir, const std::string& where) {
  if (!fs::is_directory(dir)) throw InputError(where + ": no such folder (a `drumcal run` --out folder)");
  const std::string path = (fs::path(dir) / "result.json").string();
  std::ifstream in(path);
  if (!in) throw InputError(where + ": cannot read " + path + " (written by `drumcal run`)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw InputError(where + ": " + path + " is not JSON (" + e.what() + ")");
  }
  LadderRow row;
  row.output_dir = dir;
  CaseResult& run = row.run;
  try {
    row.status = j.at("status").get<std::string>();
    row.reason = j.value("reason", j.value("diagnostics_reason", ""));
    run.rpm = j.value("rpm", 0.0);
    run.mode = j.value("mode", "transient");
    run.mode_reason = j.value("mode_reason", "");
    run.steadiness = j.value("steadiness", "");
    run.wall_time_s = j.at("wall_time_s").get<double>();
    run.cells = j.at("cells").get<int>();
    run.steps = j.value("steps", 0L);
    // As the drum model reports it: ok when the run finished with an angle of repose.
    run.ok = row.status == "ok" && j.contains("angle_of_repose_deg") && j["angle_of_repose_deg"].is_number();
    if (run.ok) run.angle_of_repose_deg = j["angle_of_repose_deg"].get<double>();
    run.reason = run.ok ? "" : row.reason;
    if (j.contains("active_layer_thickness_m") && j["active_layer_thickness_m"].is_number())
      run.active_layer_thickness_m = j["active_layer_thickness_m"].get<double>();
    for (const auto& p : j.at("profile"))
      if (p.value("valid", true))
        run.profile.push_back({p.at("r_over_R").get<double>(), p.at("u_t").get<double>()});
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where + ": " + path + ": missing or malformed key (" + e.what() + ")");
  }
  return row;
}

LadderRow read_reference_run(const std::string& dir) {
  const std::string where = "--reference " + dir;
  LadderRow row = read_run_row(dir, where);
  row.name = "reference";
  row.is_reference = true;
  if (row.status != "ok") throw InputError(where + ": the reference run failed: " + row.reason);
  if (!row.angle_deg()) throw InputError(where + ": the reference run has no angle of repose: " + row.reason);
  return row;
}

// --- running the ladder ---------------------------------------------------------------------------

namespace {

/// "key=value" as a (key, value) pair, both trimmed (the form Fidelity::overrides takes).
std::pair<std::string, std::string> split_set(const std::string& kv) {
  const auto eq = kv.find('=');
  if (eq == std::string::npos) return {trim(kv), ""};
  return {trim(kv.substr(0, eq)), trim(kv.substr(eq + 1))};
}

/// What every run of the ladder shares: the forward model (the scene with the common overrides)
/// and the scene itself, for the checks and the reference's description.
struct LadderBase {
  std::vector<std::string> sets;  ///< no pictures or VTK (the table is the product), then --set
  Scene scene;
  std::unique_ptr<ForwardModel> model;
};

LadderBase ladder_base(const LadderSpec& spec) {
  LadderBase b;
  b.sets = {"outputs.png=false", "outputs.vtk=false"};
  b.sets.insert(b.sets.end(), spec.sets.begin(), spec.sets.end());
  b.scene = load_scene(spec.scene_file, b.sets);  // InputError naming --set KEY=VALUE
  std::vector<std::pair<std::string, std::string>> pairs;
  for (const auto& kv : b.sets) pairs.push_back(split_set(kv));
  b.model = make_drum_model(spec.scene_file, pairs);
  return b;
}

/// The rungs' tasks, each scene checked now (InputError naming the `--rung` text), the reference
/// first unless it is read from a folder (then lad.reference_source is already set).
std::vector<Task> rung_tasks(const LadderSpec& spec, const LadderBase& base, Ladder& lad) {
  std::vector<std::string> names{"reference"};
  std::vector<Task> tasks;
  for (const auto& rung : spec.rungs) {
    if (std::find(names.begin(), names.end(), rung.name) != names.end())
      throw InputError("--rung '" + rung_text(rung) + "': the name '" + rung.name +
                       "' is already used" + (rung.name == "reference" ? " (by the reference row)" : ""));
    names.push_back(rung.name);
    std::vector<std::string> sets = base.sets;
    sets.insert(sets.end(), rung.overrides.begin(), rung.overrides.end());
    Task t;
    try {
      t.scene = load_scene(spec.scene_file, sets);
    } catch (const InputError& e) {
      throw InputError("--rung '" + rung_text(rung) + "': " + e.what());
    }
    t.row.name = rung.name;
    t.row.overrides = rung.overrides;
    t.fidelity.name = rung.name;
    for (const auto& kv : rung.overrides) t.fidelity.overrides.push_back(split_set(kv));
    tasks.push_back(std::move(t));
  }
  if (spec.jobs < 1) throw InputError("--jobs " + std::to_string(spec.jobs) + ": must be >= 1");
  if (spec.reference_dir.empty()) {
    const Scene& s = base.scene;
    Task t;
    t.scene = s;
    t.row.name = "reference";
    t.row.is_reference = true;
    tasks.insert(tasks.begin(), std::move(t));
    char src[200];
    std::snprintf(src, sizeof src, "the scene itself: %g mm grid, %s", s.numerics.cell_size_m * 1e3,
                  s.numerics.end_time_s > 0
                      ? (fmt_g(s.numerics.end_time_s) + " s").c_str()
                      : (fmt_g(s.numerics.revolutions) + " rev, last " +
                         fmt_g(s.numerics.average_revolutions) + " averaged").c_str());
    lad.reference_source = src;
  }
  const size_t first = spec.reference_dir.empty() ? 0 : 1;  // folder index of tasks[0]
  for (size_t k = 0; k < tasks.size(); ++k) {
    Task& t = tasks[k];
    t.row.output_dir = (fs::path(spec.out_dir) / "runs" / run_folder(k + first, t.row.name)).string();
    t.run.rpm = t.scene.operation.rpm;  // a rung may set its own speed
    t.run.output_dir = t.row.output_dir;
  }
  return tasks;
}

/// The noise probe of each task (spec.noise_key multiplied by 1 + spec.noise_rel), appended.
void add_noise_tasks(const LadderSpec& spec, std::vector<Task>& tasks) {
  if (spec.noise_key.empty()) return;
  const size_t n_rows = tasks.size();
  for (size_t k = 0; k < n_rows; ++k) {
    Task t = tasks[k];
    const double value = perturbed_value(t.scene, spec.noise_key, spec.noise_rel);  // InputError
    apply_parameter(t.scene, spec.noise_key, value, "--noise " + spec.noise_key);
    t.run.parameters[spec.noise_key] = value;
    t.row.name += " (noise)";
    t.row.output_dir += "-noise";
    t.run.output_dir = t.row.output_dir;
    t.row.is_reference = false;
    t.noise_of = static_cast<long>(k);
    tasks.push_back(std::move(t));
  }
}

/// One task's row: its earlier folder (--resume) or a new run of the model into its folder, read
/// back from the folder's result.json like a resumed or a reference run. A failed run or an
/// exception is a failed row with its reason.
LadderRow run_task(const LadderSpec& spec, const ForwardModel& model, const Task& t) {
  LadderRow row;
  try {
    if (spec.resume && same_run(t.row.output_dir, t.scene)) {
      row = read_run_row(t.row.output_dir, "--resume " + t.row.output_dir);
      row.reused = true;
    } else {
      std::error_code ec;
      fs::remove_all(t.row.output_dir, ec);  // no stale files of an earlier ladder
      model.evaluate_case(t.run, t.fidelity);
      row = read_run_row(t.row.output_dir, t.row.output_dir);
    }
  } catch (const std::exception& e) {  // a failed rung stays in the table
    row.status = "failed";
    row.reason = e.what();
  }
  row.name = t.row.name;
  row.is_reference = t.row.is_reference;
  row.overrides = t.row.overrides;
  row.output_dir = t.row.output_dir;
  return row;
}

/// Runs every task, up to spec.jobs at a time (each run is independent: its own scene and
/// solver), with a progress line per finished run; the rows in task order.
std::vector<LadderRow> run_tasks(const LadderSpec& spec, const ForwardModel& model, const std::vector<Task>& tasks) {
  ProgressLine progress("fidelity", static_cast<double>(tasks.size()), "runs", 0.0);
  progress.set_enabled(spec.progress);
  std::vector<LadderRow> rows(tasks.size());
  std::atomic<size_t> next{0}, done{0};
  std::mutex last_mutex;
  std::string last_extra;
  auto worker = [&] {
    for (size_t k = next++; k < tasks.size(); k = next++) {
      LadderRow row = run_task(spec, model, tasks[k]);
      const auto angle = row.angle_deg();
      std::string extra = row.name + ": " + row.status + ", " + fmt(row.run.wall_time_s, 1) + " s" +
                          (row.reused ? " (reused)" : "");
      if (angle) extra += ", " + fmt(*angle, 2) + " deg";
      if (row.status != "ok") extra += " (" + row.reason + ")";
      rows[k] = std::move(row);
      const size_t n_done = ++done;
      if (n_done < tasks.size()) {
        progress.update(static_cast<double>(n_done), extra);
      } else {
        std::lock_guard<std::mutex> lock(last_mutex);
        last_extra = extra;  // the final line, below
      }
    }
  };
  const int n_threads = std::min<int>(spec.jobs, static_cast<int>(tasks.size()));
  if (n_threads <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int i = 0; i < n_threads; ++i) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  }
  progress.finish(last_extra);
  return rows;
}

}  // namespace

Ladder run_fidelity_ladder(const LadderSpec& spec) {
  const LadderBase base = ladder_base(spec);
  Ladder lad;
  lad.scene_file = spec.scene_file;
  lad.rpm = base.scene.operation.rpm;
  lad.sets = spec.sets;

  // 1. Check everything before running anything: the reference folder, the rungs' scenes.
  if (!spec.reference_dir.empty()) {
    lad.reference = read_reference_run(spec.reference_dir);
    const double ref_rpm = [&] {
      std::ifstream in(fs::path(spec.reference_dir) / "result.json");
      return nlohmann::json::parse(in).value("rpm", lad.rpm);
    }();
    if (std::abs(ref_rpm - lad.rpm) > 1e-9)
      throw InputError("--reference " + spec.reference_dir + ": the reference ran at " + fmt_g(ref_rpm) +
                       " rpm, the ladder runs at " + fmt_g(lad.rpm) + " rpm (--rpm or --set operation.rpm)");
    lad.reference_source = spec.reference_dir;
  }
  std::vector<Task> tasks = rung_tasks(spec, base, lad);
  lad.noise_key = spec.noise_key;
  lad.noise_rel = spec.noise_rel;
  add_noise_tasks(spec, tasks);
  ensure_writable_directory(spec.out_dir);

  // 2. Run.
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<LadderRow> done_rows = run_tasks(spec, *base.model, tasks);
  lad.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // 3. The noise probes into their rows, then the table: reference first, then the rungs.
  for (size_t k = 0; k < tasks.size(); ++k) {
    if (tasks[k].noise_of < 0) continue;
    LadderRow& row = done_rows[static_cast<size_t>(tasks[k].noise_of)];
    const LadderRow& probe = done_rows[k];
    row.noise_status = probe.status;
    if (row.angle_deg() && probe.angle_deg()) row.noise_angle_deg = std::abs(*probe.angle_deg() - *row.angle_deg());
    if (row.status == "ok" && probe.status == "ok")
      row.noise_profile_rms_m_s = profile_rms_difference(probe.run.profile, row.run.profile);
  }
  std::vector<LadderRow> rows_only;
  for (size_t k = 0; k < tasks.size(); ++k)
    if (tasks[k].noise_of < 0) rows_only.push_back(std::move(done_rows[k]));
  done_rows = std::move(rows_only);
  if (spec.reference_dir.empty()) {
    lad.reference = done_rows.front();
  } else {
    done_rows.insert(done_rows.begin(), lad.reference);
  }
  lad.rows = std::move(done_rows);
  evaluate_ladder(lad.rows, lad.reference);
  return lad;
}

// --- outputs --------------------------------------------------------------------------------------

// Over 120 lines: ladder.csv, ladder.json and the picture (its gnuplot data and script) written one after the other.
bool write_ladder_outputs(const std::string& out_dir, const Ladder& lad) {
  ensure_writable_directory(out_dir);
  const fs::path dir(out_dir);

  write_file_atomically((dir / "ladder.csv").string(), [&](std::ostream& o) {
    o << "rung,role,overrides,status,reason,mode,mode_reason,wall_time_s,cells,steps,"
         "angle_of_repose_deg,angle_error_deg,profile_rms_m_s,active_layer_m,active_layer_error_m,pareto,"
         "steadiness,reused,output_dir,noise_angle_deg,noise_profile_rms_m_s,noise_status\n";
    for (const auto& r : lad.rows)
      o << csv_field(r.name) << ',' << (r.is_reference ? "reference" : "rung") << ','
        << csv_field(join(r.overrides, " ")) << ',' << r.status << ',' << csv_field(r.reason) << ','
        << csv_field(r.run.mode) << ',' << csv_field(r.run.mode_reason) << ',' << fmt_g(r.run.wall_time_s)
        << ',' << r.run.cells << ',' << r.run.steps << ',' << csv_opt(r.angle_deg()) << ','
        << csv_opt(r.angle_error_deg) << ',' << csv_opt(r.profile_rms_m_s) << ',' << csv_opt(r.active_layer_m()) << ','
        << csv_opt(r.active_layer_error_m) << ',' << (r.pareto ? "true" : "false") << ','
        << csv_field(r.run.steadiness) << ',' << (r.reused ? "true" : "false") << ',' << csv_field(r.output_dir)
        << ',' << csv_opt(r.noise_angle_deg) << ',' << csv_opt(r.noise_profile_rms_m_s) << ','
        << csv_field(r.noise_status) << '\n';
  });

  nlohmann::json j;
  j["command"] = "drumcal fidelity";
  j["scene"] = lad.scene_file;
  j["provenance"] = provenance_json(file_hashes({{"scene", lad.scene_file}}));
  j["rpm"] = lad.rpm;
  j["sets"] = lad.sets;
  j["wall_time_s"] = lad.wall_time_s;
  j["reference"] = {{"source", lad.reference_source},
                    {"status", lad.reference.status},
                    {"reason", lad.reference.reason},
                    {"angle_of_repose_deg", json_opt(lad.reference.angle_deg())},
                    {"active_layer_m", json_opt(lad.reference.active_layer_m())},
                    {"wall_time_s", lad.reference.run.wall_time_s},
                    {"cells", lad.reference.run.cells},
                    {"mode", lad.reference.run.mode}};
  j["definitions"] = {
      {"angle_error_deg", "|angle of repose of the rung - of the reference| [deg]"},
      {"profile_rms_m_s", "RMS of u_t(rung) - u_t(reference) on the reference's valid r/R points, the rung's "
                          "valid profile linearly interpolated (no extrapolation) [m/s]"},
      {"active_layer_error_m", "|active layer thickness of the rung - of the reference| [m]"},
      {"pareto", "not dominated in (wall_time_s, angle_error_deg, profile_rms_m_s) by another row with all three"},
      {"noise_angle_deg", "|angle of repose of the run with noise.key * (1 + noise.rel) - of the run| [deg]"},
      {"noise_profile_rms_m_s", "profile RMS difference of those two runs [m/s]"}};
  j["noise"] = lad.noise_key.empty() ? nlohmann::json(nullptr)
                                     : nlohmann::json{{"key", lad.noise_key}, {"rel", lad.noise_rel}};
  nlohmann::json rows = nlohmann::json::array(), front = nlohmann::json::array();
  for (const auto& r : lad.rows) {
    rows.push_back({{"rung", r.name},
                    {"role", r.is_reference ? "reference" : "rung"},
                    {"overrides", r.overrides},
                    {"status", r.status},
                    {"reason", r.reason},
                    {"mode", r.run.mode},
                    {"mode_reason", r.run.mode_reason},
                    {"steadiness", r.run.steadiness},
                    {"wall_time_s", r.run.wall_time_s},
                    {"cells", r.run.cells},
                    {"steps", r.run.steps},
                    {"angle_of_repose_deg", json_opt(r.angle_deg())},
                    {"angle_error_deg", json_opt(r.angle_error_deg)},
                    {"profile_rms_m_s", json_opt(r.profile_rms_m_s)},
                    {"active_layer_m", json_opt(r.active_layer_m())},
                    {"active_layer_error_m", json_opt(r.active_layer_error_m)},
                    {"pareto", r.pareto},
                    {"reused", r.reused},
                    {"output_dir", r.output_dir},
                    {"noise_angle_deg", json_opt(r.noise_angle_deg)},
                    {"noise_profile_rms_m_s", json_opt(r.noise_profile_rms_m_s)},
                    {"noise_status", r.noise_status}});
    if (r.pareto) front.push_back(r.name);
  }
  j["rungs"] = rows;
  j["pareto_front"] = front;
  write_text_atomically((dir / "ladder.json").string(), j.dump(1) + "\n");

  // The picture: the rows with both errors, against wall time. Log scales on both axes: the
  // errors span three decades (a 10 mm rung is degrees off, the 5 mm rungs hundredths), and on a
  // linear axis the cheap-and-accurate rungs pile up on the zero line. A zero error (the
  // reference) is drawn on the bottom line of its panel, at a floor a third of the smallest
  // nonzero error. Each point carries its number; the names are listed under the panels.
  std::vector<const LadderRow*> plotted;
  for (const auto& r : lad.rows)
    if (r.angle_error_deg && r.profile_rms_m_s && r.run.wall_time_s > 0) plotted.push_back(&r);
  double floor_angle = std::numeric_limits<double>::infinity(), floor_rms = floor_angle;
  for (const LadderRow* rp : plotted) {
    const LadderRow& r = *rp;
    if (*r.angle_error_deg > 0) floor_angle = std::min(floor_angle, *r.angle_error_deg / 3);
    if (*r.profile_rms_m_s > 0) floor_rms = std::min(floor_rms, *r.profile_rms_m_s / 3);
  }
  if (!std::isfinite(floor_angle)) floor_angle = 1e-3;
  if (!std::isfinite(floor_rms)) floor_rms = 1e-5;
  std::ostringstream dat;
  std::vector<std::string> names;
  for (const LadderRow* rp : plotted) {
    const LadderRow& r = *rp;
    std::string label = r.name;
    std::replace(label.begin(), label.end(), '\'', '"');
    names.push_back(label);
    dat << fmt_g(r.run.wall_time_s) << ' ' << fmt_g(std::max(*r.angle_error_deg, floor_angle)) << ' '
        << fmt_g(std::max(*r.profile_rms_m_s, floor_rms)) << ' ' << (r.pareto ? 1 : 0) << ' ' << names.size()
        << '\n';
  }
  const int n = static_cast<int>(names.size());
  const auto short_g = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.2g", v);
    return std::string(b);
  };
  const std::string dat_path = (dir / "ladder.dat").string(), gp_path = (dir / "ladder.gp").string();
  const std::string png = (dir / "ladder.png").string(), png_tmp = png + ".tmp";
  if (n == 0) {
    std::cerr << "drumcal fidelity: warning: no row has both errors; no " << png << "\n";
    return false;
  }
  write_text_atomically(dat_path, dat.str());
  const std::string term = gnuplot_png_terminal().empty() ? "pngcairo" : gnuplot_png_terminal();
  const int list_rows = (n + 1) / 2, height = 560 + 18 * list_rows;
  const double list_top = (18.0 * list_rows + 12.0) / height;  // screen fraction under the panels
  std::ostringstream g;
  g << "# drumcal fidelity: angle error and profile RMS against wall time (columns of ladder.dat:\n"
    << "# wall_time_s angle_error_deg profile_rms_m_s pareto number; a zero error is drawn at the floor\n"
    << "# " << fmt_g(floor_angle) << " deg / " << fmt_g(floor_rms) << " m/s)\n"
    << "set terminal " << term << " size 1300," << height << " noenhanced"
    << (term == "pngcairo" ? " font 'Sans,10'" : "") << "\nset output " << gp_quote("ladder.png.tmp") << "\n";  // relative to the script
  std::string title = fs::path(lad.scene_file).stem().string() + ", " + fmt_g(lad.rpm) +
                      " rpm: fidelity ladder against the reference (" + lad.reference_source;
  if (lad.reference.angle_deg()) title += ", " + fmt(*lad.reference.angle_deg(), 2) + " deg";
  title += "); filled = Pareto front (wall time, angle error, profile RMS)";
  for (int k = 0; k < n; ++k) {
    const double x = k < list_rows ? 0.06 : 0.53;
    const double y = list_top - (18.0 * (k % list_rows) + 14.0) / height;
    g << "set label " << k + 1 << " " << gp_quote(std::to_string(k + 1) + "  " + names[k]) << " at screen " << x
      << "," << fmt_g(y) << " font ',9'\n";
  }
  g << "set multiplot layout 1,2 title " << gp_quote(title) << "\n"
    << "set logscale xy\nset format y '%g'\nset xlabel 'wall time [s]'\nset grid\nset key top right\n"
    << "set bmargin at screen " << fmt_g(list_top + 60.0 / height) << "\n"
    << "set offsets graph 0.08, graph 0.12, graph 0.1, graph 0.04\n";
  const std::string d = gp_quote("ladder.dat");  // gnuplot runs in the script's folder
  for (int col : {2, 3}) {
    const std::string c = "$" + std::to_string(col);
    const double fl = col == 2 ? floor_angle : floor_rms;
    g << "set ylabel '" << (col == 2 ? "angle of repose error [deg]" : "profile RMS difference [m/s]")
      << " (0 drawn at " << short_g(fl) << ")'\n"
      << "plot " << d << " u 1:" << col << " w p pt 6 ps 1.4 lc rgb '#666666' t 'rung', \\\n"
      << "     " << d << " u 1:($4>0?" << c << ":1/0) w p pt 7 ps 1.5 lc rgb '#c0392b' t 'Pareto front', \\\n"
      << "     " << d << " u 1:" << col << ":(sprintf('%d', $5)) w labels offset char 1.2,0.6 tc rgb '#333333' notitle\n";
    if (col == 2) g << "unset label\n";  // the list once, under the panels
  }
  g << "unset multiplot\n";
  write_text_atomically(gp_path, g.str());
  return finish_png(gp_path, png_tmp, png);
}

std::string ladder_markdown(const Ladder& lad) {
  std::vector<const LadderRow*> rows;
  for (const auto& r : lad.rows) rows.push_back(&r);
  std::stable_sort(rows.begin(), rows.end(),
                   [](const LadderRow* a, const LadderRow* b) { return a->run.wall_time_s < b->run.wall_time_s; });
  auto opt = [](const std::optional<double>& v, int prec, double scale = 1.0) {
    return v ? fmt(*v * scale, prec) : std::string("-");
  };
  const bool noise = !lad.noise_key.empty();
  std::ostringstream o;
  o << "| rung | status | mode | wall [s] | cells | angle [deg] | angle error [deg] | profile RMS [m/s] "
       "| active layer error [mm] | Pareto |"
    << (noise ? " noise angle [deg] | noise profile RMS [m/s] |" : "") << "\n"
    << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |" << (noise ? " --- | --- |" : "") << "\n";
  for (const LadderRow* r : rows) {
    o << "| " << r->name << " | " << r->status << " | " << (r->run.mode.empty() ? "-" : r->run.mode) << " | "
      << fmt(r->run.wall_time_s, 1) << " | " << r->run.cells << " | " << opt(r->angle_deg(), 2) << " | "
      << opt(r->angle_error_deg, 2) << " | " << opt(r->profile_rms_m_s, 4) << " | "
      << opt(r->active_layer_error_m, 2, 1e3) << " | " << (r->pareto ? "yes" : "") << " |";
    if (noise) o << " " << opt(r->noise_angle_deg, 3) << " | " << opt(r->noise_profile_rms_m_s, 4) << " |";
    o << "\n";
  }
  if (noise)
    o << "\nnoise: each run repeated with " << lad.noise_key << " x (1 + " << fmt_g(lad.noise_rel) << ")\n";
  return o.str();
}

}  // namespace drumcal
