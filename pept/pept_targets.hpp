#pragma once
/// \file pept_targets.hpp
/// Calibration targets from tracer trajectories with the forward model's own diagnostics
/// (diagnostics/bed_diagnostics.hpp), and their standard deviations by block bootstrap.
///
/// Block bootstrap (Kuensch 1989, Ann. Stat. 17, 1217): the recording of each tracer is cut into
/// blocks of block_s seconds (default: one drum revolution, long against the time a tracer needs
/// to forget where it was, so blocks are close to independent; the DEM targets used half
/// revolutions for their Eulerian block scatter). A replicate draws as many blocks as there are,
/// with replacement, sums their per-cell residence times and velocity sums, builds the fields and
/// runs the diagnostics. The reported values are those of the full data; the sigmas are half the
/// central 68 % interval of the replicates whose diagnostic succeeded (the standard deviation
/// for normal scatter, robust to the few replicates of a short recording whose surface is lost);
/// the plain standard deviations are kept in the JSON too.
#include <string>
#include <vector>

#include "diagnostics/bed_diagnostics.hpp"
#include "mesh/drum_mesh.hpp"
#include "pept/lagrangian_eulerian.hpp"
#include "pept/tracer_data.hpp"

namespace drumcal {
class ProgressLine;
}

namespace drumcal::pept {

struct TargetsSettings {
  double cell_size_m = 5e-3;   ///< DrumMesh cell size of the occupancy grid
  double window_s = 0.021;     ///< velocity fit window (see lagrangian_eulerian.hpp)
  double block_s = 0.0;        ///< bootstrap block length; <= 0: one revolution
  int bootstrap = 200;         ///< replicates
  unsigned long seed = 1;      ///< random seed of the bootstrap (reproducible)
  double use_fraction = 1.0;   ///< use the first fraction of each recording, (0, 1]
  double min_valid_fraction = 0.9;  ///< a profile point is a target if valid in >= this share of replicates
  bool sort_times = false;     ///< sort each tracer's rows by time, drop repeats (read_tracer_csv)
  DiagnosticsSpec spec;
  /// options.wall_margin_m = 0 (the default here): max(3 mm, cell_size_m). The occupancy is of
  /// particle CENTRES, which stay at least d/2 from the wall (d from a rough wall), so the outer
  /// ring of cells is only partly reachable and reads low; cutting the iso-line one cell from the
  /// wall keeps that ring out of the surface. The solver side uses 3 mm (the DEM's R - d).
  DiagnosticsOptions options = [] {
    DiagnosticsOptions o;
    o.wall_margin_m = 0.0;
    return o;
  }();
};

struct ProfileTargetPoint {
  double r_over_R = 0, u_t = 0, sigma = 0;
  double alpha = 0;
  bool in_bed = false;
  int n_valid = 0;  ///< replicates in which the point was valid
};

struct SpeedTargets {
  DrumHeader header;
  double omega = 0;
  DrumMesh mesh;
  EulerianField field;
  BedDiagnostics diag;     ///< full data
  std::vector<TracerFileInfo> files;
  std::vector<std::string> sha256;
  int window_m = 0;
  double median_dt = 0;
  long samples = 0;
  double used_time_s = 0;  ///< residence time binned (all tracers)
  double outside_fraction = 0;
  double block_s = 0;
  int n_blocks = 0;
  int n_boot = 0;
  int n_boot_angle_ok = 0, n_boot_layer_ok = 0;
  double angle_sigma_deg = 0;  ///< half the central 68 % bootstrap interval (robust sigma)
  double layer_sigma_m = 0;
  double angle_sd_deg = 0, layer_sd_m = 0;  ///< plain bootstrap standard deviations (for reference)
  std::vector<double> boot_angles_deg, boot_layers_m;
  std::vector<ProfileTargetPoint> profile;  ///< target points (valid in the full data and in enough replicates)
  std::vector<double> extra_level_sigma_deg;  ///< bootstrap sd of the angle at each extra level
};

/// Allowed ranges of the settings (the option names are those of drumcal targets).
constexpr double kMaxWindowS = 1.0;      ///< --window-s in (0, 1] s
constexpr int kMinBootstrap = 20;        ///< --bootstrap in [20, 100000]: a 68 % interval needs
constexpr int kMaxBootstrap = 100000;    ///< a few tens of replicates

/// Checks the settings that do not depend on the data (ranges of every option); throws
/// InputError naming the option and the allowed range. build_speed_targets calls it first.
void validate_settings(const TargetsSettings& settings, const DrumHeader& header);

/// Reads the tracer files, builds fields and targets. Throws InputError on bad input.
SpeedTargets build_speed_targets(const std::vector<std::string>& files, const DrumHeader& header,
                                 const TargetsSettings& settings, ProgressLine* progress = nullptr);

/// One speed as a JSON object (text), everything needed to rewrite the targets file.
std::string speed_json(const SpeedTargets& s, const TargetsSettings& settings);

/// Merges a speed (JSON text from speed_json) into a document (JSON text, or empty for a new
/// one): replaces the entry with the same rpm, keeps the others sorted by rpm.
std::string merge_speed_document(const std::string& doc, const std::string& speed, const std::string& label,
                                 const std::string& date);

/// The targets TOML (inverse/targets.hpp format) of a document. `details`, when given, is the
/// name of the file (beside the TOML) that holds the document; it and the document's sha256
/// go into [provenance] as `details` and `details_sha256`, so that a reader can tell that the
/// pair belongs together.
std::string targets_toml(const std::string& doc, const std::string& details = "");

/// The name of the details file of a document for a targets file with stem `stem`:
/// `<stem>.details-<first 12 hex digits of the document's sha256>.json`. A new document gets a
/// new name, so the targets file is the one commit point of a run: it names a details file that
/// was complete before the targets file was renamed into place (app/cmd_targets.cpp).
std::string details_file_name(const std::string& stem, const std::string& doc);

}  // namespace drumcal::pept
