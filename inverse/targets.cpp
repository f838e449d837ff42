#include "targets.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/sha256.hpp"
#include "common/input_error.hpp"
#include "common/number_format.hpp"
#include "common/toml_input.hpp"
#include "common/input_file.hpp"

namespace drumcal::inverse {

namespace {

namespace fs = std::filesystem;

double get_number(const toml::table& t, const std::string& key, const std::string& file,
                  const std::string& path, int table_line) {
  const toml::node* n = t.get(key);
  if (!n) throw_input_error(file, table_line, path, "missing (a number is required)");
  if (auto v = n->value<double>()) {
    if (!std::isfinite(*v)) throw_input_error(file, toml_line(n), path, "must be a finite number");
    return *v;
  }
  throw_input_error(file, toml_line(n), path, "must be a number");
}

std::optional<double> get_optional_number(const toml::table& t, const std::string& key,
                                          const std::string& file, const std::string& path) {
  const toml::node* n = t.get(key);
  if (!n) return std::nullopt;
  if (auto v = n->value<double>()) {
    if (!std::isfinite(*v)) throw_input_error(file, toml_line(n), path, "must be a finite number");
    return *v;
  }
  throw_input_error(file, toml_line(n), path, "must be a number");
}

std::string get_string(const toml::table& t, const std::string& key, const std::string& file,
                       const std::string& path, bool required, int table_line) {
  const toml::node* n = t.get(key);
  if (!n) {
    if (required) throw_input_error(file, table_line, path, "missing (a string is required)");
    return {};
  }
  if (auto v = n->value<std::string>()) return *v;
  if (n->is_date()) {  // TOML dates are allowed for provenance.date
    std::ostringstream os;
    os << *n->as_date();
    return os.str();
  }
  throw_input_error(file, toml_line(n), path, "must be a string");
}

/// Shortest text of a number for messages ("-0.5", not std::to_string's "-0.500000").
std::string num(double v) { return format_significant(v, 10); }

struct SigmaPolicy {
  double abs_m_s = 0.01;
  double rel = 0.05;
  bool use_stderr = true;
};

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream is(line);
  while (std::getline(is, cell, ',')) {
    while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
    while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
    out.push_back(cell);
  }
  return out;
}

/// Profile CSV: a header naming columns r_over_R, u_t_m_s and optionally u_t_stderr_m_s (other
/// columns, e.g. r_m, are ignored).
std::vector<ProfileTarget> read_profile_csv(const std::string& csv_path, const std::string& file,
                                            int line, const std::string& key,
                                            const SigmaPolicy& policy) {
  if (const std::string why = input_file_problem(csv_path); !why.empty())
    throw_input_error(file, line, key, "cannot open profile CSV '" + csv_path + "': " + why);
  std::ifstream in(csv_path);
  std::string header;
  if (!std::getline(in, header)) throw_input_error(file, line, key, "profile CSV '" + csv_path + "' is empty");
  const auto cols = split_csv_line(header);
  int c_r = -1, c_u = -1, c_se = -1;
  for (size_t i = 0; i < cols.size(); ++i) {
    if (cols[i] == "r_over_R") c_r = static_cast<int>(i);
    if (cols[i] == "u_t_m_s") c_u = static_cast<int>(i);
    if (cols[i] == "u_t_stderr_m_s") c_se = static_cast<int>(i);
  }
  if (c_r < 0 || c_u < 0)
    throw_input_error(file, line, key,
         "profile CSV '" + csv_path +
             "' needs header columns r_over_R and u_t_m_s (optional u_t_stderr_m_s), got '" +
             header + "'");
  std::vector<ProfileTarget> out;
  std::string row;
  int row_no = 1;
  while (std::getline(in, row)) {
    ++row_no;
    if (row.empty() || row == "\r") continue;
    const auto cells = split_csv_line(row);
    auto cell = [&](int c) {
      if (c >= static_cast<int>(cells.size()))
        throw_input_error(file, line, key, csv_path + ":" + std::to_string(row_no) + ": missing column");
      try {
        size_t pos = 0;
        const double v = std::stod(cells[c], &pos);
        if (pos != cells[c].size() || !std::isfinite(v)) throw std::invalid_argument("x");
        return v;
      } catch (const std::exception&) {
        throw_input_error(file, line, key,
             csv_path + ":" + std::to_string(row_no) + ": '" + cells[c] + "' is not a number");
      }
    };
    ProfileTarget p;
    p.r_over_R = cell(c_r);
    p.u_t = cell(c_u);
    // Uncertainty policy of ../shared/targets/README.md: at least abs m/s or rel*|u_t|,
    // whichever is larger; the block-to-block standard error is included if it is larger still.
    p.sigma = std::max(policy.abs_m_s, policy.rel * std::fabs(p.u_t));
    if (policy.use_stderr && c_se >= 0) p.sigma = std::max(p.sigma, cell(c_se));
    out.push_back(p);
  }
  if (out.empty()) throw_input_error(file, line, key, "profile CSV '" + csv_path + "' has no data rows");
  return out;
}

void validate_profile(const std::vector<ProfileTarget>& prof, const std::string& file, int line,
                      const std::string& key) {
  for (size_t i = 0; i < prof.size(); ++i) {
    const auto& p = prof[i];
    const std::string at = " (point " + std::to_string(i + 1) + ")";
    if (!(p.r_over_R >= 0.0 && p.r_over_R <= 1.0))
      throw_input_error(file, line, key,
           "r_over_R = " + num(p.r_over_R) + " is outside [0, 1], the allowed range of r/R" + at);
    if (!(p.sigma > 0.0))
      throw_input_error(file, line, key,
           "sigma = " + num(p.sigma) + " must be > 0 (allowed: (0, inf) m/s)" + at);
    if (i > 0 && !(p.r_over_R > prof[i - 1].r_over_R))
      throw_input_error(file, line, key, "r_over_R must be strictly increasing, but " +
                                num(p.r_over_R) + " follows " + num(prof[i - 1].r_over_R) + at);
  }
}

}  // namespace

const SpeedTarget& Targets::at(double rpm, const std::string& requested_by) const {
  for (const auto& s : speeds)
    if (std::fabs(s.rpm - rpm) < 1e-9) return s;
  std::string have;
  for (const auto& s : speeds) {
    std::ostringstream os;
    os << s.rpm;
    have += (have.empty() ? "" : ", ") + os.str();
  }
  std::ostringstream os;
  os << rpm;
  throw InputError(requested_by + ": speed " + os.str() + " rpm is not in targets file '" + file +
                   "' (speeds there: " + (have.empty() ? "none" : have) + ")");
}

// Over 120 lines: the provenance, uncertainty and [[speed]] tables of a targets file, each value with its own error message.
Targets parse_targets(const std::string& text, const std::string& file,
                      const std::string& base_dir) {
  const toml::table root = parse_toml_input(text, file);
  check_toml_keys(root, {"provenance", "uncertainty", "speed", "title"}, file, "");
  Targets t;
  t.file = file;

  if (const toml::table* pv = optional_toml_table(root, "provenance", file)) {
    check_toml_keys(*pv, {"label", "source", "how", "date", "files", "uncertainty_policy", "details", "details_sha256"}, file,
               "provenance.");
    const int l = toml_line(pv);
    t.provenance.label = get_string(*pv, "label", file, "provenance.label", false, l);
    t.provenance.source = get_string(*pv, "source", file, "provenance.source", true, l);
    t.provenance.how = get_string(*pv, "how", file, "provenance.how", true, l);
    t.provenance.date = get_string(*pv, "date", file, "provenance.date", false, l);
    t.provenance.uncertainty_policy =
        get_string(*pv, "uncertainty_policy", file, "provenance.uncertainty_policy", false, l);
    t.provenance.details = get_string(*pv, "details", file, "provenance.details", false, l);
    t.provenance.details_sha256 = get_string(*pv, "details_sha256", file, "provenance.details_sha256", false, l);
    if (t.provenance.details.empty() != t.provenance.details_sha256.empty())
      throw_input_error(file, l, t.provenance.details.empty() ? "provenance.details" : "provenance.details_sha256",
                        "missing: details and details_sha256 go together (allowed: both or neither)");
    if (const toml::node* fn = pv->get("files")) {
      const toml::array* arr = fn->as_array();
      if (!arr) throw_input_error(file, toml_line(fn), "provenance.files", "must be an array of tables");
      for (const auto& el : *arr) {
        const toml::table* ft = el.as_table();
        if (!ft) throw_input_error(file, toml_line(&el), "provenance.files", "entries must be { file, sha256 }");
        check_toml_keys(*ft, {"file", "sha256"}, file, "provenance.files.");
        TargetFile f;
        f.file = get_string(*ft, "file", file, "provenance.files.file", true, toml_line(ft));
        f.sha256 = get_string(*ft, "sha256", file, "provenance.files.sha256", false, toml_line(ft));
        t.provenance.files.push_back(f);
      }
    }
  } else {
    throw_input_error(file, 0, "provenance", "missing: a [provenance] table with source and how is required");
  }

  SigmaPolicy policy;
  if (const toml::table* u = optional_toml_table(root, "uncertainty", file)) {
    check_toml_keys(*u, {"profile_sigma_abs_m_s", "profile_sigma_rel", "profile_use_stderr"}, file,
               "uncertainty.");
    if (auto v = get_optional_number(*u, "profile_sigma_abs_m_s", file,
                                     "uncertainty.profile_sigma_abs_m_s"))
      policy.abs_m_s = *v;
    if (auto v = get_optional_number(*u, "profile_sigma_rel", file, "uncertainty.profile_sigma_rel"))
      policy.rel = *v;
    if (const toml::node* n = u->get("profile_use_stderr")) {
      auto b = n->value<bool>();
      if (!b) throw_input_error(file, toml_line(n), "uncertainty.profile_use_stderr", "must be true or false");
      policy.use_stderr = *b;
    }
    if (policy.abs_m_s < 0 || policy.rel < 0 || (policy.abs_m_s == 0 && policy.rel == 0 &&
                                                 !policy.use_stderr))
      throw_input_error(file, toml_line(u), "uncertainty",
           "profile_sigma_abs_m_s and profile_sigma_rel must be >= 0 and not both zero");
  }

  const toml::node* spn = root.get("speed");
  const toml::array* sp = spn ? spn->as_array() : nullptr;
  if (spn && !sp) throw_input_error(file, toml_line(spn), "speed", "must be [[speed]] tables");
  if (!sp || sp->empty())
    throw_input_error(file, 0, "speed", "missing: at least one [[speed]] table is required");
  for (size_t i = 0; i < sp->size(); ++i) {
    const toml::table* st = (*sp)[i].as_table();
    const std::string pre = "speed[" + std::to_string(i) + "].";
    if (!st) throw_input_error(file, toml_line(&(*sp)[i]), "speed", "must be an array of tables ([[speed]])");
    check_toml_keys(*st,
               {"rpm", "angle_of_repose_deg", "angle_sigma_deg", "active_layer_m",
                "active_layer_sigma_m", "profile", "profile_csv"},
               file, pre);
    const int l = toml_line(st);
    SpeedTarget s;
    s.line = l;
    s.rpm = get_number(*st, "rpm", file, pre + "rpm", l);
    if (!(s.rpm > 0))
      throw_input_error(file, toml_line(st->get("rpm")), pre + "rpm",
                        "= " + num(s.rpm) + " must be > 0 (allowed: (0, inf) rpm)");
    for (const auto& o : t.speeds)
      if (std::fabs(o.rpm - s.rpm) < 1e-9)
        throw_input_error(file, l, pre + "rpm", "speed " + num(s.rpm) + " rpm appears twice");
    {
      const toml::node* an = st->get("angle_of_repose_deg");
      if (!an) throw_input_error(file, l, pre + "angle_of_repose_deg", "missing (a number, or nan for none)");
      auto v = an->value<double>();
      if (!v) throw_input_error(file, toml_line(an), pre + "angle_of_repose_deg", "must be a number (or nan)");
      s.angle_deg = *v;
    }
    if (!std::isnan(s.angle_deg) && !(s.angle_deg > -90 && s.angle_deg < 90))
      throw_input_error(file, toml_line(st->get("angle_of_repose_deg")), pre + "angle_of_repose_deg",
           "= " + num(s.angle_deg) + " is outside the allowed range (-90, 90) degrees (or nan for none)");
    s.angle_sigma_deg = get_number(*st, "angle_sigma_deg", file, pre + "angle_sigma_deg", l);
    if (!(s.angle_sigma_deg > 0))
      throw_input_error(file, toml_line(st->get("angle_sigma_deg")), pre + "angle_sigma_deg",
           "= " + num(s.angle_sigma_deg) + " must be > 0 (allowed: (0, inf) degrees)");
    s.active_layer_m = get_optional_number(*st, "active_layer_m", file, pre + "active_layer_m");
    s.active_layer_sigma_m =
        get_optional_number(*st, "active_layer_sigma_m", file, pre + "active_layer_sigma_m");
    if (s.active_layer_m && !(*s.active_layer_m > 0))
      throw_input_error(file, toml_line(st->get("active_layer_m")), pre + "active_layer_m",
                        "= " + num(*s.active_layer_m) + " must be > 0 (allowed: (0, inf) m)");
    if (s.active_layer_sigma_m && !(*s.active_layer_sigma_m > 0))
      throw_input_error(file, toml_line(st->get("active_layer_sigma_m")), pre + "active_layer_sigma_m",
           "= " + num(*s.active_layer_sigma_m) +
               " must be > 0 (allowed: (0, inf) m)");
    if (s.active_layer_sigma_m && !s.active_layer_m)
      throw_input_error(file, l, pre + "active_layer_sigma_m", "given without active_layer_m");

    const toml::node* pin = st->get("profile");
    const toml::node* pcsv = st->get("profile_csv");
    if (pin && pcsv)
      throw_input_error(file, toml_line(pcsv), pre + "profile_csv", "give either profile or profile_csv, not both");
    if (pin) {
      const toml::array* arr = pin->as_array();
      if (!arr) throw_input_error(file, toml_line(pin), pre + "profile", "must be [[r_over_R, u_t, sigma], ...]");
      for (const auto& el : *arr) {
        const toml::array* row = el.as_array();
        if (!row || row->size() != 3)
          throw_input_error(file, toml_line(&el), pre + "profile",
               "each point must be [r_over_R, u_t_m_s, sigma_m_s]");
        ProfileTarget p;
        double* dst[3] = {&p.r_over_R, &p.u_t, &p.sigma};
        for (int c = 0; c < 3; ++c) {
          auto v = (*row)[static_cast<size_t>(c)].value<double>();
          if (!v || !std::isfinite(*v))
            throw_input_error(file, toml_line(&el), pre + "profile", "entries must be finite numbers");
          *dst[c] = *v;
        }
        s.profile.push_back(p);
      }
      s.profile_source = "inline";
      validate_profile(s.profile, file, toml_line(pin), pre + "profile");
    } else if (pcsv) {
      auto name = pcsv->value<std::string>();
      if (!name) throw_input_error(file, toml_line(pcsv), pre + "profile_csv", "must be a file name (string)");
      fs::path p(*name);
      if (p.is_relative()) p = fs::path(base_dir) / p;
      s.profile = read_profile_csv(p.string(), file, toml_line(pcsv), pre + "profile_csv", policy);
      s.profile_source = *name;
      validate_profile(s.profile, file, toml_line(pcsv), pre + "profile_csv");
    }
    t.speeds.push_back(std::move(s));
  }
  return t;
}

Targets load_targets(const std::string& path) {
  const std::string text = read_input_file(path, input_location(path, 0, "") + ": cannot open targets file");
  const std::string base = input_base_dir(path);
  Targets t = parse_targets(text, path, base);
  std::vector<TargetFile> hashed = t.provenance.files;
  if (!t.provenance.details.empty()) hashed.push_back({t.provenance.details, t.provenance.details_sha256});
  for (const auto& f : hashed) {
    if (f.sha256.empty()) continue;
    fs::path p(f.file);
    if (p.is_relative()) p = fs::path(base) / p;
    std::error_code ec;
    if (!fs::exists(p, ec)) {
      t.warnings.push_back(path + ": provenance file '" + f.file + "' not found at " + p.string() +
                           "; its checksum is not verified");
      continue;
    }
    try {
      const std::string h = sha256_file(p.string());
      if (h != f.sha256)
        t.warnings.push_back(path + ": provenance file '" + f.file + "' has sha256 " + h +
                             ", the targets file records " + f.sha256 +
                             " (the data changed since the targets were written?)");
      else
        ++t.checksums_verified;
    } catch (const std::exception& e) {
      t.warnings.push_back(path + ": cannot hash '" + p.string() + "': " + e.what());
    }
  }
  return t;
}

}  // namespace drumcal::inverse
