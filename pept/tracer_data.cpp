#include "pept/tracer_data.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "common/input_error.hpp"
#include "common/toml_input.hpp"
#include "common/input_file.hpp"
#include "scene/scene.hpp"

namespace drumcal::pept {
namespace {

/// Upper end of drum.rpm: far above any drum experiment, and it keeps one revolution (the default
/// bootstrap block) long enough that a recording is not cut into millions of blocks.
constexpr double kMaxHeaderRpm = 1000.0;

double number(const toml::node& n, const std::string& file, const std::string& key) {
  if (auto v = n.value<double>()) {
    if (!std::isfinite(*v)) throw_input_error(file, toml_line(&n), key, "must be a finite number");
    return *v;
  }
  throw_input_error(file, toml_line(&n), key, "must be a number");
}

Eigen::Vector3d vec3(const toml::node& n, const std::string& file, const std::string& key) {
  const toml::array* a = n.as_array();
  if (!a || a->size() != 3) throw_input_error(file, toml_line(&n), key, "must be an array of 3 numbers [x, y, z]");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = number(*a->get(i), file, key);
  return v;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\"");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\"");
  return s.substr(a, b - a + 1);
}

/// Cross-section basis: ey = up minus its axial part, ex = ey x a (so that (ex, ey, a) is
/// right-handed and a looks toward the viewer).
void basis(const DrumHeader& h, Eigen::Vector3d& ex, Eigen::Vector3d& ey) {
  const Eigen::Vector3d a = h.axis.normalized();
  ey = (h.up - h.up.dot(a) * a).normalized();
  ex = ey.cross(a);
}

}  // namespace

double DrumHeader::omega() const {
  const double w = rpm * 2.0 * kPi / 60.0;
  return sense == "cw" ? -w : w;
}

DrumHeader read_drum_header(const std::string& path) {
  return parse_drum_header(read_input_file(path, input_location(path, 0, "") + ": cannot open drum header"), path);
}

DrumHeader parse_drum_header(const std::string& text, const std::string& path) {
  const toml::table root = parse_toml_input(text, path, "cannot read drum header");
  DrumHeader h;
  h.source = path;
  for (const auto& [k, v] : root)
    if (k.str() != "drum") throw_input_error(path, toml_line(&v), std::string(k.str()), "unknown table or key (allowed: [drum])");
  const toml::table* d = root["drum"].as_table();
  if (!d) throw_input_error(path, 0, "drum", "missing [drum] table");
  for (const auto& [k, v] : *d) {
    const std::string key = "drum." + std::string(k.str());
    const std::string name(k.str());
    if (name == "units") {
      auto s = v.value<std::string>();
      if (!s || (*s != "m" && *s != "mm")) throw_input_error(path, toml_line(&v), key, "must be \"m\" or \"mm\"");
      h.units = *s;
    } else if (name == "centre") {
      h.centre = vec3(v, path, key);
    } else if (name == "axis") {
      h.axis = vec3(v, path, key);
    } else if (name == "up") {
      h.up = vec3(v, path, key);
    } else if (name == "radius") {
      h.radius = number(v, path, key);
      if (!(h.radius > 0)) throw_input_error(path, toml_line(&v), key, "must be > 0");
    } else if (name == "rpm") {
      h.rpm = number(v, path, key);
      if (!(h.rpm > 0)) throw_input_error(path, toml_line(&v), key, "must be > 0 (give the sense with drum.sense)");
    } else if (name == "sense") {
      auto s = v.value<std::string>();
      if (!s || (*s != "ccw" && *s != "cw")) throw_input_error(path, toml_line(&v), key, "must be \"ccw\" or \"cw\"");
      h.sense = *s;
    } else if (name == "alpha_bulk") {
      h.alpha_bulk = number(v, path, key);
      if (!(h.alpha_bulk > 0 && h.alpha_bulk < 1)) throw_input_error(path, toml_line(&v), key, "must be in (0, 1)");
    } else {
      throw_input_error(path, toml_line(&v), key,
           "unknown key (allowed: units, centre, radius, axis, up, rpm, sense, alpha_bulk)");
    }
  }
  return h;
}

void validate_header(const DrumHeader& h, const std::string& where) {
  if (h.units != "m" && h.units != "mm")
    throw InputError(where + ": key 'drum.units': the position units are not declared; give "
                             "drum.units = \"m\" or \"mm\" in the header or --units m|mm");
  if (!(h.radius > 0)) throw InputError(where + ": key 'drum.radius': missing or not > 0 (give it in the header or --radius)");
  if (!(h.rpm > 0)) throw InputError(where + ": key 'drum.rpm': missing or not > 0 (give it in the header or --rpm)");
  if (!(h.alpha_bulk > 0 && h.alpha_bulk < 1))
    throw InputError(where + ": key 'drum.alpha_bulk': must be in (0, 1)");
  if (!(h.rpm <= kMaxHeaderRpm)) {
    std::ostringstream os;
    os << where << ": key 'drum.rpm': " << h.rpm << " rpm is outside the allowed range (0, "
       << kMaxHeaderRpm << "] rpm";
    throw InputError(os.str());
  }
  if (!h.centre.allFinite())
    throw InputError(where + ": key 'drum.centre': must be three finite numbers (--centre x,y,z)");
  if (!(h.axis.norm() > 0 && std::isfinite(h.axis.norm())))
    throw InputError(where + ": key 'drum.axis': must be a non-zero vector of finite length");
  if (!(h.up.norm() > 0 && std::isfinite(h.up.norm())))
    throw InputError(where + ": key 'drum.up': must be a non-zero vector of finite length");
  const Eigen::Vector3d a = h.axis.normalized();
  if ((h.up - h.up.dot(a) * a).norm() < 1e-6 * std::max(1e-300, h.up.norm()))
    throw InputError(where + ": key 'drum.up': must not be parallel to drum.axis");
}

Eigen::Vector2d project(const DrumHeader& h, const Eigen::Vector3d& p) {
  Eigen::Vector3d ex, ey;
  basis(h, ex, ey);
  const Eigen::Vector3d d = (p - h.centre) * h.unit_scale();
  return {d.dot(ex), d.dot(ey)};
}

namespace {

/// The columns a tracer file's header row names: t_s, x, y, z (optionally x_m / x_mm, ... in
/// the declared units) and an optional tracer id; -1 for an absent one.
struct TracerColumns {
  std::vector<std::string> names;
  int t = -1, x = -1, y = -1, z = -1, id = -1;
};

TracerColumns tracer_columns(const std::string& path, const std::string& line, const DrumHeader& h) {
  TracerColumns tc;
  std::vector<std::string>& cols = tc.names;
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cols.push_back(trim(c));
  }
  int& ct = tc.t;
  int& cx = tc.x;
  int& cy = tc.y;
  int& cz = tc.z;
  int& cid = tc.id;
  for (int i = 0; i < static_cast<int>(cols.size()); ++i) {
    const std::string& c = cols[i];
    auto coord = [&](char axis, int& slot) {
      const std::string a(1, axis);
      if (c == a || c == a + "_m" || c == a + "_mm") {
        if (c != a) {
          const std::string u = c.substr(2);
          if (u != h.units)
            throw_input_error(path, 1, c, "column is in " + u + " but the declared units are " + h.units +
                                 " (drum.units / --units)");
        }
        slot = i;
        return true;
      }
      return false;
    };
    if (c == "t_s" || c == "t") ct = i;
    else if (c == "id" || c == "tracer" || c == "tracer_id") cid = i;
    else if (coord('x', cx) || coord('y', cy) || coord('z', cz)) {}
    else if (c == "t_ms") throw_input_error(path, 1, c, "time must be in seconds (column t_s)");
  }
  if (ct < 0 || cx < 0 || cy < 0 || cz < 0)
    throw_input_error(path, 1, "", "header row '" + line + "' must name the columns t_s, x, y, z (optionally "
                      "x_m/x_mm, ..., and id)");
  return tc;
}

}  // namespace

std::vector<TrackSegment> read_tracer_csv(const std::string& path, const DrumHeader& h,
                                          TracerFileInfo* info, double gap_factor, bool sort_times) {
  if (const std::string why = input_file_problem(path); !why.empty())
    throw InputError(path + ": cannot open tracer file: " + why);
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) throw_input_error(path, 1, "", "empty tracer file (need a header row t_s,x,y,z[,id])");
  const TracerColumns tc = tracer_columns(path, line, h);
  const std::vector<std::string>& cols = tc.names;
  const int ct = tc.t, cx = tc.x, cy = tc.y, cz = tc.z, cid = tc.id;
  struct Row { double t; Eigen::Vector3d p; int line; };
  std::map<std::string, std::vector<Row>> by_id;
  long n = 0;
  int lineno = 1;
  const size_t ncol = cols.size();
  while (std::getline(in, line)) {
    ++lineno;
    if (trim(line).empty()) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) f.push_back(trim(c));
    if (f.size() != ncol)
      throw_input_error(path, lineno, "", "has " + std::to_string(f.size()) + " fields, the header has " + std::to_string(ncol));
    auto num = [&](int k) {
      char* end = nullptr;
      const double v = std::strtod(f[k].c_str(), &end);
      if (f[k].empty() || *end != '\0' || !std::isfinite(v))
        throw_input_error(path, lineno, cols[k], "'" + f[k] + "' is not a finite number");
      return v;
    };
    Row r{num(ct), {num(cx), num(cy), num(cz)}, lineno};
    std::vector<Row>& rows = by_id[cid >= 0 ? f[cid] : std::string()];
    if (!sort_times && !rows.empty() && !(r.t > rows.back().t)) {
      std::ostringstream os;
      os.precision(17);
      os << "time " << r.t << " s is " << (r.t == rows.back().t ? "the same as" : "before") << " the "
         << rows.back().t << " s of line " << rows.back().line << " of the same tracer"
         << (cid >= 0 ? " (id '" + f[cid] + "')" : std::string())
         << "; the rows of each tracer must have strictly increasing time stamps (allowed: "
            "sorted rows, or --sort-times to sort them and drop repeated time stamps)";
      throw_input_error(path, lineno, cols[ct], os.str());
    }
    rows.push_back(r);
    ++n;
  }
  if (n == 0) throw_input_error(path, lineno, "", "no data rows");
  std::vector<TrackSegment> segs;
  std::vector<double> all_dt;
  double t_first = 1e300, t_last = -1e300;
  long out_of_order = 0, repeated = 0;
  for (auto& [id, rows] : by_id) {
    // Without sort_times the rows are already strictly increasing (checked above).
    for (size_t i = 1; i < rows.size(); ++i)
      if (rows[i].t < rows[i - 1].t) ++out_of_order;
    std::stable_sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.t < b.t; });
    for (size_t i = 1; i < rows.size(); ++i)
      if (rows[i].t == rows[i - 1].t) ++repeated;
    std::vector<double> dts;
    for (size_t i = 1; i < rows.size(); ++i) dts.push_back(rows[i].t - rows[i - 1].t);
    std::vector<double> tmp = dts;
    double med = 0;
    if (!tmp.empty()) {
      std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
      med = tmp[tmp.size() / 2];
    }
    all_dt.insert(all_dt.end(), dts.begin(), dts.end());
    TrackSegment cur;
    cur.file = path;
    cur.id = id;
    for (size_t i = 0; i < rows.size(); ++i) {
      if (i > 0 && (rows[i].t - rows[i - 1].t > gap_factor * med || rows[i].t == rows[i - 1].t)) {
        if (rows[i].t == rows[i - 1].t) continue;  // duplicate time stamp: keep the first
        if (!cur.t.empty()) segs.push_back(cur);
        cur.t.clear();
        cur.xy.clear();
      }
      cur.t.push_back(rows[i].t);
      cur.xy.push_back(project(h, rows[i].p));
    }
    if (!cur.t.empty()) segs.push_back(cur);
    t_first = std::min(t_first, rows.front().t);
    t_last = std::max(t_last, rows.back().t);
  }
  if (info) {
    info->file = path;
    info->rows = n;
    info->tracers = static_cast<int>(by_id.size());
    info->t_first = t_first;
    info->t_last = t_last;
    info->out_of_order = out_of_order;
    info->repeated = repeated;
    if (!all_dt.empty()) {
      std::nth_element(all_dt.begin(), all_dt.begin() + all_dt.size() / 2, all_dt.end());
      info->median_dt = all_dt[all_dt.size() / 2];
    }
  }
  return segs;
}

}  // namespace drumcal::pept
