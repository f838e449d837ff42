#pragma once
/// \file targets.hpp
/// Calibration targets: per speed, the dynamic angle of repose with its standard deviation,
/// velocity-profile points (r/R, u_t, sigma) and optionally the active-layer thickness, plus a
/// provenance block saying where the numbers came from.
///
/// File format (TOML), e.g. experiments/targets/dem-drum.toml:
///
///     [provenance]
///     label  = "DEM virtual experiment (LIGGGHTS 3.8.0), not PEPT"
///     source = "../shared/targets/dem-drum"
///     how    = "coarse-grained time-averaged DEM fields ..."
///     date   = "2026-12-14"
///     files  = [ { file = "profile_20rpm.csv", sha256 = "..." }, ... ]
///     uncertainty_policy = "angle sigma 0.5 deg; profile sigma max(0.01 m/s, 5 % |u_t|)"
///     details = "targets.details-0123456789ab.json"   # optional, with details_sha256: the
///     details_sha256 = "..."                         # document `drumcal targets` wrote beside it
///
///     [uncertainty]               # defaults for profiles read from CSV
///     profile_sigma_abs_m_s = 0.01  # sigma = max(abs, rel*|u_t|, stderr column if used)
///     profile_sigma_rel     = 0.05
///     profile_use_stderr    = true
///
///     [[speed]]
///     rpm = 20.0
///     angle_of_repose_deg = 29.35      # nan: no angle target at this speed
///     angle_sigma_deg = 0.5
///     active_layer_m = 0.0140          # optional
///     active_layer_sigma_m = 0.002     # optional (needed when the active layer is fitted)
///     profile = [[0.21, -0.26, 0.013], ...]   # [r_over_R, u_t_m_s, sigma_m_s]
///     # or: profile_csv = "profile_20rpm.csv"  (columns r_over_R,u_t_m_s[,u_t_stderr_m_s];
///     #     path relative to this file; the [uncertainty] policy gives sigma)
///
/// Every error is a drumcal::InputError naming the file, line, key and allowed range.
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace drumcal::inverse {

struct ProfileTarget {
  double r_over_R = 0;  ///< in [0, 1], strictly increasing along a profile
  double u_t = 0;       ///< tangential velocity [m/s], positive with the wall motion
  double sigma = 0;     ///< standard deviation [m/s], > 0
};

struct SpeedTarget {
  double rpm = 0;
  double angle_deg = 0;        ///< NaN: no angle target at this speed (its residual is left out)
  double angle_sigma_deg = 0;
  std::optional<double> active_layer_m;
  std::optional<double> active_layer_sigma_m;
  std::vector<ProfileTarget> profile;
  std::string profile_source;  ///< "inline" or the CSV path it was read from
  int line = 0;                ///< line of the [[speed]] table in the targets file
};

struct TargetFile {
  std::string file;      ///< file as given
  std::string sha256;    ///< checksum recorded in the provenance block (not verified)
};

struct TargetProvenance {
  std::string label;  ///< what the data are (e.g. "DEM virtual experiment, not PEPT")
  std::string source;
  std::string how;
  std::string date;
  std::string uncertainty_policy;
  std::vector<TargetFile> files;
  /// The details document beside the file (written by `drumcal targets`) and its sha256; empty
  /// for targets files written by hand.
  std::string details, details_sha256;
};

struct Targets {
  std::string file;  ///< the targets file path
  TargetProvenance provenance;
  std::vector<SpeedTarget> speeds;  ///< in file order, rpm unique
  /// Checksum findings: each provenance file with a sha256, and the details document, is hashed
  /// (relative paths from the targets file's folder); a mismatch or a missing file is a warning
  /// here, not an error.
  std::vector<std::string> warnings;
  int checksums_verified = 0;

  /// The target at `rpm` (matched to 1e-9 rpm). Throws InputError naming `requested_by` (e.g.
  /// "fit.toml: key 'targets.speeds'") and the speeds available when there is none.
  const SpeedTarget& at(double rpm, const std::string& requested_by) const;
};

/// Reads and validates a targets file. Throws InputError on any problem.
Targets load_targets(const std::string& path);

/// Same, from text; `file` names it in messages, `base_dir` resolves profile_csv paths.
Targets parse_targets(const std::string& text, const std::string& file, const std::string& base_dir);

}  // namespace drumcal::inverse
