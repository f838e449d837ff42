#pragma once
/// \file plots.hpp
/// Pictures of a field and of profiles: data files and a .gp script are written into the output
/// folder and run by gnuplot (common/gnuplot.hpp), so the picture can be remade or restyled by
/// hand. A missing or failing gnuplot gives a warning and false; never an exception.
#include <string>
#include <vector>

#include "diagnostics/bed_diagnostics.hpp"
#include "mesh/drum_mesh.hpp"

namespace drumcal {

struct FlowPlotOptions {
  std::string title;                     ///< first title line, e.g. "case05, 20 rpm, time average"
  std::string field_label = "alpha_s";   ///< colour-bar label
  double colour_max = 0.63;              ///< top of the colour scale
  double arrow_spacing_m = 4e-3;         ///< spacing of the velocity arrows (drawn where alpha >= iso)
  bool arrows = true;
};

/// Flow pattern (the study's Figs. 3, 5 and 9): alpha_s as a colour map, solids velocity arrows
/// in the bed, the alpha = iso_level line, its fitted straight line (the angle of repose) and
/// the 30-degree profile line. Writes <dir>/<stem>_field.dat, _arrows.dat, _lines.dat, <stem>.gp
/// and <stem>.png. Returns true when the PNG was made.
bool plot_flow_pattern(const std::string& dir, const std::string& stem, const DrumMesh& mesh,
                       const Eigen::VectorXd& alpha, const Eigen::VectorXd& ux,
                       const Eigen::VectorXd& uy, const BedDiagnostics& diag,
                       const FlowPlotOptions& opt = {});

/// One curve of a profile picture: u_t [m/s] against r/R, optionally with error bars (sigma).
struct ProfileSeries {
  std::string label;
  std::vector<double> r_over_R, u_t, sigma;  ///< sigma empty: no error bars
  bool points_only = false;                  ///< true: symbols (e.g. targets); false: line + symbols
};

/// Velocity profile along the 30-degree line: u_t against r/R for each series, a zero line and
/// the rigid-rotation line u_t = omega r (if omega != 0). Writes <stem>_profile_<k>.dat, <stem>.gp,
/// <stem>.png.
bool plot_profiles(const std::string& dir, const std::string& stem,
                   const std::vector<ProfileSeries>& series, double omega, double radius,
                   const std::string& title);

/// The diagnostics' profile as a series (valid points only; freeboard points, alpha < iso level,
/// go to a second series "freeboard" so they are visibly marked).
std::vector<ProfileSeries> profile_series(const BedDiagnostics& diag, const std::string& label);

}  // namespace drumcal
