#pragma once
/// \file tracer_data.hpp
/// PEPT tracer trajectories in: the drum header (centre, axis, radius, speed and sense, bulk
/// solids fraction, units) and tracer CSV files (t_s, x, y, z, optional id), projected onto the
/// drum's cross-section frame used everywhere in drumcal (x horizontal, y up, origin on the axis;
/// omega > 0 counter-clockwise seen from the +axis side).
///
/// Units are declared, never guessed: the header's drum.units (or --units) says "m" or "mm"; a
/// CSV column name that carries a unit (x_m, x_mm) must agree with it. Time is in seconds (t_s).
///
/// Header file (TOML):
///
///     [drum]
///     units = "m"            # "m" or "mm": centre, radius and the tracer positions
///     centre = [0.0, 0.0, 0.0]
///     radius = 0.05
///     axis = [0.0, 0.0, 1.0] # drum axis; need not be a unit vector
///     up = [0.0, 1.0, 0.0]   # the vertical (against gravity); its part normal to the axis is used
///     rpm = 20.0             # rotation speed, > 0
///     sense = "ccw"          # "ccw" or "cw", seen from the +axis side looking toward -axis
///     alpha_bulk = 0.6       # bulk solids fraction of the bed (occupancy normalisation)
#include <Eigen/Dense>
#include <optional>
#include <string>
#include <vector>

namespace drumcal::pept {

struct DrumHeader {
  std::string units;                  ///< "m" or "mm" (empty: not declared)
  Eigen::Vector3d centre{0, 0, 0};    ///< in `units`
  Eigen::Vector3d axis{0, 0, 1};
  Eigen::Vector3d up{0, 1, 0};
  double radius = 0.0;                ///< in `units` (0: not given)
  double rpm = 0.0;                   ///< > 0 (0: not given)
  std::string sense = "ccw";          ///< "ccw" or "cw"
  double alpha_bulk = 0.6;
  std::string source;                 ///< header file path (empty if none)

  double unit_scale() const { return units == "mm" ? 1e-3 : 1.0; }  ///< to metres
  double radius_m() const { return radius * unit_scale(); }
  /// Signed rotation speed in the cross-section frame [rad/s].
  double omega() const;
};

/// Reads a header file; keys not given keep their defaults. Throws InputError naming the file,
/// line and key for unknown keys or values out of range.
DrumHeader read_drum_header(const std::string& path);
/// Same, from the text of a header file; `path` names it in messages.
DrumHeader parse_drum_header(const std::string& text, const std::string& path);
/// Checks a complete header (units declared, radius > 0, rpm > 0, axis not parallel to up,
/// alpha_bulk in (0, 1)); throws InputError naming `where` (the header file or "command line").
void validate_header(const DrumHeader& h, const std::string& where);

/// One contiguous stretch of one tracer: samples in time order, positions projected onto the
/// cross-section [m], and the file they came from.
struct TrackSegment {
  std::string file;
  std::string id;             ///< tracer id ("" when the file has no id column)
  std::vector<double> t;      ///< [s]
  std::vector<Eigen::Vector2d> xy;  ///< cross-section coordinates [m]
};

struct TracerFileInfo {
  std::string file;
  long rows = 0;
  int tracers = 0;
  double t_first = 0, t_last = 0;
  double median_dt = 0;
  long out_of_order = 0;  ///< rows moved by sort_times (0 unless sort_times)
  long repeated = 0;      ///< rows dropped by sort_times as a repeated time stamp of their tracer
};

/// Reads one tracer CSV. Columns by header name: t_s (or t), x|x_m|x_mm, y.., z.., optional id.
/// The rows of each id must have strictly increasing time stamps: a row whose time is not after
/// the previous row of its tracer is an InputError naming the file, both lines and the times,
/// unless `sort_times` (drumcal targets --sort-times), which sorts the rows of each id by time,
/// keeps the first of rows with the same time stamp and counts both in `info`. A gap longer
/// than `gap_factor` x the median interval starts a new segment. Throws InputError naming the
/// file and line on malformed input.
std::vector<TrackSegment> read_tracer_csv(const std::string& path, const DrumHeader& h,
                                          TracerFileInfo* info = nullptr, double gap_factor = 5.0,
                                          bool sort_times = false);

/// Projects a 3-D point (in header units) onto the cross-section frame [m].
Eigen::Vector2d project(const DrumHeader& h, const Eigen::Vector3d& p);

}  // namespace drumcal::pept
