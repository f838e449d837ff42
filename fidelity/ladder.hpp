#pragma once
/// \file ladder.hpp
/// The fidelity ladder (issue 4, point 5; `drumcal fidelity`): the error of cheaper and dearer
/// configurations ("rungs") of one scene and speed against a reference run, the finest transient
/// time average, set against their wall time, with the Pareto front marked.
///
///  - Reference: the scene as it is (its own grid, its revolutions and averaging window) or an
///    existing `drumcal run` folder (its result.json).
///  - Rung: the scene plus overrides ("key=value", as `--set` takes them), evaluated by the drum
///    forward model (forward/drum_model.hpp) into its own `drumcal run` folder; its row is read
///    back from that folder's result.json, as a resumed or a reference run's is (a steady-mode
///    rung reports the mode the run actually used and why, CaseResult::mode and mode_reason).
///  - Errors of a rung against the reference:
///      angle error       |theta_rung - theta_ref| [deg] (dynamic angle of repose);
///      profile RMS       sqrt(mean_i (u_rung(x_i) - u_ref,i)^2) [m/s] over the reference's valid
///                        profile points x_i = r/R, u_rung linearly interpolated between the rung's
///                        valid points; reference points outside the rung's valid range are skipped;
///      active layer      |delta_rung - delta_ref| [m].
///  - Pareto front: the rungs (reference included) with all three of wall time, angle error and
///    profile RMS defined that no other such rung dominates (at most as large in all three and
///    smaller in one).
///  - Noise probe (LadderSpec::noise_key): every run is repeated with one float scene key
///    multiplied by (1 + noise_rel), into <run folder>-noise/, and the row gets
///      noise angle        |theta(key (1 + rel)) - theta(key)| [deg],
///      noise profile RMS  the profile RMS difference (definition above) of the two runs [m/s].
///    A change far below any physical effect (1e-9) measures how much a run amplifies round-off
///    (an unsteady bed, a state on the edge of two branches); a finite one (1e-3) adds the true
///    slope, so compare it with the error of the rung. rel = 0 checks that a run is deterministic.
/// A failed rung stays in the table with its reason; it never stops the ladder.
#include <optional>
#include <string>
#include <vector>

#include "forward/forward_model.hpp"

namespace drumcal {

/// One rung: a name and its scene overrides ("key=value").
struct RungSpec {
  std::string name;
  std::vector<std::string> overrides;
};

/// Parses "NAME: key=value, key=value" (the text of `--rung`). Whitespace around the name and the
/// items is dropped; commas inside [...] or quotes do not split. "NAME:" alone is the scene as it
/// is. Throws InputError naming the text for a missing ':', an empty name, an empty item, an item
/// without '=' or an empty key. Keys are not checked here (load_scene does that).
RungSpec parse_rung(const std::string& text);

/// The default ladder: the grids 10, 7.5, 5 and 2.5 mm with automatic steadiness or fixed
/// revolutions, Theta transport at 10 mm, and numerics.mode = steady at 10 and 5 mm.
std::vector<RungSpec> default_ladder();

/// RMS difference of a rung's profile from the reference's (definition above), both of valid
/// points only (CaseResult::profile); nullopt when the rung has fewer than two points or no
/// reference point falls in the rung's range.
std::optional<double> profile_rms_difference(const std::vector<ProfileSample>& rung,
                                             const std::vector<ProfileSample>& reference);

/// Objectives of one row for the Pareto front (all minimised).
struct ParetoPoint {
  bool eligible = false;  ///< false: not a candidate (failed, or an error undefined)
  double wall_time_s = 0.0, angle_error_deg = 0.0, profile_rms_m_s = 0.0;
};

/// True for each eligible point that no other eligible point dominates.
std::vector<bool> pareto_front(const std::vector<ParetoPoint>& points);

/// One row of the ladder table: the run's outputs and the ladder's own fields beside them.
struct LadderRow {
  std::string name;
  bool is_reference = false;
  std::vector<std::string> overrides;   ///< the rung's own overrides (not the common --set ones)
  std::string output_dir;               ///< the rung's `drumcal run` folder
  /// The run's outputs as its result.json states them, with CaseResult's meaning (ok: the run
  /// finished with an angle of repose; wall_time_s: the run's own wall time [s]).
  CaseResult run;
  std::string status = "failed";        ///< result.json's status: "ok" when the run finished
  std::string reason;                   ///< why it failed, or why an output is missing
  std::optional<double> angle_deg() const {
    return run.ok ? std::optional<double>(run.angle_of_repose_deg) : std::nullopt;
  }
  std::optional<double> active_layer_m() const {  ///< CaseResult: 0 when none was found
    return run.active_layer_thickness_m > 0 ? std::optional<double>(run.active_layer_thickness_m) : std::nullopt;
  }
  std::optional<double> angle_error_deg, profile_rms_m_s, active_layer_error_m;
  std::optional<double> noise_angle_deg, noise_profile_rms_m_s;  ///< noise probe (if on and both ran)
  std::string noise_status;             ///< the probe run's status ("" when the probe is off)
  bool pareto = false;
  bool reused = false;                  ///< read from an earlier ladder's run folder (--resume)
};

/// The reference row read from an existing `drumcal run` folder (DIR/result.json). Throws
/// InputError naming `--reference DIR` if the folder or the file is missing or malformed, or the
/// run failed or found no angle of repose.
LadderRow read_reference_run(const std::string& dir);

/// A row from a `drumcal run` folder's result.json (any status); `where` names it in messages.
/// Throws InputError if the file is missing or malformed.
LadderRow read_run_row(const std::string& dir, const std::string& where);

/// Fills each row's errors against `reference` (profile, angle and active layer) and the Pareto
/// flags of all rows.
void evaluate_ladder(std::vector<LadderRow>& rows, const LadderRow& reference);

struct LadderSpec {
  std::string scene_file;
  std::vector<std::string> sets;        ///< common overrides of every run (incl. operation.rpm)
  std::vector<RungSpec> rungs;
  std::string reference_dir;            ///< empty: run the scene itself as the reference
  std::string out_dir;
  int jobs = 1;                         ///< runs at a time (std::thread)
  bool progress = true;                 ///< a progress line on stderr per finished run
  /// Reuse a run whose folder (out_dir/runs/<NN>-<name>/) holds a result.json and a
  /// scene.resolved.toml equal to this run's resolved scene, instead of running it again (a
  /// killed or extended ladder continues where it stopped; the row keeps the earlier wall time).
  bool resume = false;
  /// Noise probe (definition above): a float scene key, or empty for none. Not applied to a
  /// reference read from a folder (its scene is not re-run).
  std::string noise_key;
  double noise_rel = 1e-9;  ///< in [0, 0.5]
};

struct Ladder {
  std::string scene_file;
  double rpm = 0.0;
  std::vector<std::string> sets;
  std::string reference_source;         ///< "scene itself: ..." or the folder
  LadderRow reference;
  std::vector<LadderRow> rows;          ///< reference first, then the rungs in ladder order
  double wall_time_s = 0.0;             ///< of the whole ladder
  std::string noise_key;                ///< as in the spec (empty: no noise probe)
  double noise_rel = 0.0;
};

/// Checks every rung's scene (InputError naming the `--rung` text and the key, before anything
/// runs), then runs the reference (unless spec.reference_dir) and the rungs, up to spec.jobs at a
/// time, each into out_dir/runs/<NN>-<name>/ with `drumcal run`'s outputs, and evaluates the table.
/// If the reference run fails, its row says why and no errors are filled.
Ladder run_fidelity_ladder(const LadderSpec& spec);

/// Writes out_dir/ladder.csv, ladder.json (atomically) and ladder.png (gnuplot: angle error and
/// profile RMS against wall time, log x, the Pareto front filled and labelled; data and script
/// kept as ladder.dat and ladder.gp). Returns false if the PNG could not be made (warning printed).
bool write_ladder_outputs(const std::string& out_dir, const Ladder& ladder);

/// The table as markdown (rows sorted by wall time), for the terminal and the README.
std::string ladder_markdown(const Ladder& ladder);

}  // namespace drumcal
