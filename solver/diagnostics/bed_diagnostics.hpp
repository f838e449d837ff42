#pragma once
/// \file bed_diagnostics.hpp
/// The measured outputs of a rotating-drum bed, defined once and used by both sides of a
/// calibration: the two-fluid solver (on its time-averaged FlowField) and `drumcal targets`
/// (on the occupancy and mean-velocity fields built from PEPT trajectories). Pure functions, no I/O.
///
/// Definitions (physics notes, section 4; ../shared/targets/README.md, the DEM targets'
/// summary_*.json "definition" entries). Frame: x horizontal, y up, origin on the drum axis;
/// omega > 0 is counter-clockwise seen from the front, so the wall at x > 0 rises. omega < 0 is
/// the mirror image (rising wall at x < 0); omega == 0 is treated as omega > 0.
///
///  - Bed surface: the alpha_s = iso_level iso-line (0.3) of the cell field, interpolated with
///    DrumMesh::interpolate (bilinear in r, theta), resampled on a fine Cartesian lattice and
///    contoured by marching squares, restricted to r <= R - wall_margin (the DEM targets use
///    r <= R - d with d = 3 mm). The free surface is the boundary of the freeboard, the connected
///    region of alpha < iso_level that contains the top of the drum: holes below the level that
///    are not connected to it (an unsampled core in a PEPT occupancy field) are filled first.
///    Of the contour pieces, the longest OPEN one (both ends on the r = R - wall_margin circle)
///    is the free surface; closed islands (e.g. airborne blobs) are ignored.
///    Its two end points define the chord.
///  - Dynamic angle of repose: orthogonal (total) least-squares line through the part of the
///    iso-line whose projection on the chord lies in the middle fit_fraction (0.6) of the chord.
///    The iso-line is clipped to that window and its moments are integrated exactly along the
///    clipped segments, so every part of the line weighs by its length (not by how many contour
///    vertices the lattice happened to put on it) and the angle is a continuous function of the
///    field (no sample enters or leaves the window).
///    Angle in degrees from the horizontal, positive when the line rises toward the rising wall.
///  - Velocity profile: the line from the centre to the wall at profile_angle a (30 deg) from the
///    downward vertical toward the rising wall, direction e = (s sin a, -cos a) with s = sign(omega).
///    u_t = v . t with t = (s cos a, sin a): perpendicular to the line, positive in the direction
///    of the wall motion (a bed in rigid rotation gives u_t = |omega| r > 0). profile_points
///    samples from r = 0 to R (the last sample is taken just inside the wall polygon).
///    The velocity at a point is the solids-volume-weighted interpolation
///    interp(alpha u) / interp(alpha), the same weighting as the DEM targets' coarse graining
///    ("cell velocity = solid-volume-weighted mean"); it makes empty cells (no solids, velocity
///    undefined: NaN or anything) drop out instead of dragging u_t toward their value.
///  - Active layer: along that line, r_surface where alpha first reaches iso_level going outward
///    from the centre (0 if the centre is already in the bed), r_zero the first sign change of
///    u_t from negative to positive beyond r_surface; thickness = r_zero - r_surface.
///
/// Failures are reported as ok = false with a reason (empty or full drum, centrifuging, NaN in
/// the field), never as NaN values.
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "mesh/drum_mesh.hpp"
#include "scene/scene.hpp"

namespace drumcal {

/// Settings beyond the scene's DiagnosticsSpec (defaults reproduce the DEM targets' choices).
struct DiagnosticsOptions {
  /// The iso-line is kept only where r <= R - wall_margin_m (DEM targets: R - d, d = 3 mm).
  double wall_margin_m = 3e-3;
  /// Spacing of the Cartesian resampling for marching squares; <= 0: R / 160 (0.31 mm at R = 5 cm).
  double resample_spacing_m = 0.0;
  /// A profile sample is "valid" (its velocity means something) where alpha >= this; the DEM
  /// targets leave out points where their kernel solids fraction is below 0.05.
  double profile_min_alpha = 0.05;
  /// Radial step of the active-layer search along the profile line; <= 0: R / 2000.
  double active_layer_step_m = 0.0;
  /// The chord must be at least this fraction of R, else the surface is rejected.
  double min_chord_over_R = 0.2;
  /// Extra iso-levels at which the angle is also reported (sensitivity to the level).
  std::vector<double> extra_levels{0.2, 0.4};
};

/// The bed surface and its fitted line at one iso-level.
struct SurfaceFit {
  bool ok = false;
  std::string reason;                    ///< empty when ok
  double level = 0.3;                    ///< iso-level of alpha_s
  double angle_deg = 0.0;                ///< dynamic angle of repose [deg]
  std::vector<Eigen::Vector2d> isoline;  ///< the free-surface iso-line, from the falling-wall end to the rising-wall end [m]
  Eigen::Vector2d chord_first{0, 0};     ///< iso-line end nearer the falling wall [m]
  Eigen::Vector2d chord_last{0, 0};      ///< iso-line end nearer the rising wall [m]
  double chord_length_m = 0.0;
  std::vector<Eigen::Vector2d> fitted_points;  ///< vertices of the clipped iso-line that is fitted [m]
  Eigen::Vector2d line_point{0, 0};      ///< length-weighted centroid of the fitted line [m]
  Eigen::Vector2d line_direction{1, 0};  ///< unit direction of the fitted line, x component >= 0
  double rms_residual_m = 0.0;           ///< rms (length-weighted) orthogonal distance of the fitted line to the line
};

struct ProfilePoint {
  double r_over_R = 0.0;
  double r_m = 0.0;
  Eigen::Vector2d x{0, 0};  ///< sample position [m]
  double alpha = 0.0;       ///< interpolated alpha_s at the sample
  double u_t = 0.0;         ///< tangential solids velocity [m/s] (0 where not valid)
  bool valid = false;       ///< alpha >= DiagnosticsOptions::profile_min_alpha
  bool in_bed = false;      ///< alpha >= DiagnosticsSpec::iso_level
};

struct ActiveLayer {
  bool ok = false;
  std::string reason;        ///< e.g. no negative-to-positive sign change of u_t (no active layer)
  double r_surface_m = 0.0;  ///< where alpha first reaches iso_level going outward
  bool surface_found = false;
  double r_zero_m = 0.0;     ///< first negative-to-positive zero of u_t beyond r_surface
  double thickness_m = 0.0;  ///< r_zero - r_surface (0 when not ok)
  double u_surface_m_s = 0.0;  ///< u_t at r_surface
  double u_min_m_s = 0.0;      ///< most negative u_t between r_surface and r_zero
};

struct BedDiagnostics {
  bool ok = false;           ///< surface fit at iso_level and active layer both found
  std::string reason;        ///< empty when ok; otherwise the first failure
  double omega = 0.0;        ///< signed rotation speed used [rad/s]
  SurfaceFit surface;        ///< at DiagnosticsSpec::iso_level
  std::vector<SurfaceFit> extra_levels;  ///< at DiagnosticsOptions::extra_levels
  std::vector<ProfilePoint> profile;
  ActiveLayer active_layer;
  Eigen::Vector2d profile_direction{0, -1};   ///< e (unit vector along the 30-degree line)
  Eigen::Vector2d profile_tangent{1, 0};      ///< t (u_t = v . t)
};

/// Unit vectors of the profile line for a signed omega: e along the line, t the u_t direction.
void profile_axes(double omega, double profile_angle_rad, Eigen::Vector2d& e, Eigen::Vector2d& t);

/// A field sampled on a regular Cartesian lattice covering the drum (NaN outside r <= r_max).
struct LatticeField {
  double x0 = 0, y0 = 0, h = 0;  ///< lower-left node and spacing [m]
  int nx = 0, ny = 0;
  std::vector<double> v;         ///< v[j * nx + i] at (x0 + i h, y0 + j h)
  double at(int i, int j) const { return v[static_cast<size_t>(j) * nx + i]; }
};

/// Resamples a cell field of `mesh` with DrumMesh::interpolate on a lattice of spacing h,
/// NaN where r > r_max.
LatticeField resample_on_lattice(const DrumMesh& mesh, const Eigen::VectorXd& field, double h,
                                 double r_max);

/// resample_on_lattice as a stored linear map (DrumMesh::interpolation_weights of every lattice
/// point): built once for a mesh, it resamples any cell field by a sparse product, without the
/// point location and the trigonometry of each point. apply(f) equals resample_on_lattice(mesh, f,
/// h, r_max) to rounding (test Diagnostics.LatticeResamplerMatchesResampleOnLattice). Used where
/// one mesh's fields are resampled many times (the directional differences of the steady
/// sensitivities, core/coupled_sensitivity.hpp).
class LatticeResampler {
 public:
  LatticeResampler(const DrumMesh& mesh, double h, double r_max);
  LatticeField apply(const Eigen::VectorXd& field) const;

 private:
  LatticeField shape_;                       ///< geometry; v holds NaN outside r_max, 0 inside
  std::vector<int> point_;                   ///< lattice index of each stored point
  std::vector<int> start_;                   ///< its weights are [start_[k], start_[k + 1])
  std::vector<std::pair<int, double>> weight_;
};

/// The lattice spacing the diagnostics use for a drum of radius R (opt.resample_spacing_m, or
/// R / 160).
double lattice_spacing(double radius, const DiagnosticsOptions& opt = {});

/// Marching squares on a lattice: all iso-line pieces at `level` as polylines (closed ones have
/// first == last point). Squares with a NaN corner are skipped (so pieces end there).
std::vector<std::vector<Eigen::Vector2d>> contour_lattice(const LatticeField& f, double level);

/// The surface fit at `level` from an already resampled alpha lattice.
SurfaceFit fit_surface(const LatticeField& alpha, double level, double omega, double radius,
                       const DiagnosticsSpec& spec, const DiagnosticsOptions& opt = {});

/// Dynamic angle of repose at `level` of a cell field (also the per-revolution helper: call it
/// on each revolution's average of alpha_s and keep angle_deg when ok).
SurfaceFit angle_of_repose(const DrumMesh& mesh, const Eigen::VectorXd& alpha, double omega,
                           double level, const DiagnosticsSpec& spec,
                           const DiagnosticsOptions& opt = {});

/// Velocity profile along the 30-degree line.
std::vector<ProfilePoint> velocity_profile(const DrumMesh& mesh, const Eigen::VectorXd& alpha,
                                           const Eigen::VectorXd& ux, const Eigen::VectorXd& uy,
                                           double omega, const DiagnosticsSpec& spec,
                                           const DiagnosticsOptions& opt = {});

/// Active-layer thickness along the 30-degree line.
ActiveLayer active_layer(const DrumMesh& mesh, const Eigen::VectorXd& alpha,
                         const Eigen::VectorXd& ux, const Eigen::VectorXd& uy, double omega,
                         const DiagnosticsSpec& spec, const DiagnosticsOptions& opt = {});

/// Everything above in one call (the solver's and `drumcal targets`' entry point).
BedDiagnostics compute_bed_diagnostics(const DrumMesh& mesh, const Eigen::VectorXd& alpha,
                                       const Eigen::VectorXd& ux, const Eigen::VectorXd& uy,
                                       double omega, const DiagnosticsSpec& spec,
                                       const DiagnosticsOptions& opt = {});

/// Per-revolution angle of repose: accumulate alpha_s time-weighted, and at the end of each
/// revolution (period 2 pi / |omega|) evaluate angle_of_repose on that revolution's average.
/// Steadiness check of issue 3 ("angle of repose per revolution").
class RevolutionAngleTracker {
 public:
  RevolutionAngleTracker(const DrumMesh& mesh, double omega, const DiagnosticsSpec& spec,
                         const DiagnosticsOptions& opt = {});
  /// Add the field that holds during [t, t + dt) (t from the start of the run). Revolutions are
  /// closed when t + dt reaches k * period; a step that straddles the boundary is split.
  void add(const Eigen::VectorXd& alpha, double t, double dt);
  /// One entry per completed revolution.
  const std::vector<SurfaceFit>& revolutions() const { return fits_; }
  /// angle_deg of each completed revolution (0 for a revolution whose fit failed; check ok).
  std::vector<double> angles_deg() const;

 private:
  void close_revolution();
  const DrumMesh& mesh_;
  double omega_, period_;
  DiagnosticsSpec spec_;
  DiagnosticsOptions opt_;
  Eigen::VectorXd sum_;
  double weight_ = 0.0;
  int index_ = 0;  ///< revolution being accumulated (0-based)
  std::vector<SurfaceFit> fits_;
};

}  // namespace drumcal
