#pragma once
/// \file vtk_writer.hpp
/// FlowField on a DrumMesh as a VTK XML unstructured grid (.vtu, ASCII, one VTK_POLYGON per cell)
/// and .pvd collections for a series, both readable by ParaView. Files are written atomically.
///
/// Cell data: alpha_s, solids_velocity and gas_velocity (3-vectors, z = 0), p, p_s, theta, mu_s.
/// Points are the cells' polygon vertices, shared between cells (ring r_j, angle theta_i), so
/// ParaView's cell-to-point filters and contours work across cells.
#include <string>
#include <utility>
#include <vector>

#include "core/flow_field.hpp"
#include "mesh/drum_mesh.hpp"

namespace drumcal {

/// Extra cell fields to write beside the FlowField's (name, values; one value per cell).
using ExtraCellFields = std::vector<std::pair<std::string, Eigen::VectorXd>>;

/// Writes `field` on `mesh` to `path` (.vtu). Throws std::invalid_argument if a field's size
/// differs from the mesh's cell count, std::runtime_error if the file cannot be written.
/// `time_s` goes into the file's FieldData as TimeValue.
void write_vtu(const std::string& path, const DrumMesh& mesh, const FlowField& field,
               double time_s = 0.0, const ExtraCellFields& extra = {});

/// The .vtu text itself (what write_vtu writes).
std::string vtu_text(const DrumMesh& mesh, const FlowField& field, double time_s = 0.0,
                     const ExtraCellFields& extra = {});

/// A ParaView collection (.pvd) of a time series: (time, file) pairs, file paths relative to the
/// .pvd's folder.
void write_pvd(const std::string& path, const std::vector<std::pair<double, std::string>>& series);

/// Collects the members of a series as they are written and rewrites the .pvd each time, so a
/// killed run still leaves a valid collection of what exists.
class PvdSeries {
 public:
  explicit PvdSeries(std::string pvd_path) : path_(std::move(pvd_path)) {}
  /// Writes `<dir of pvd>/<stem>_<index>.vtu` and adds it to the collection.
  std::string add(const DrumMesh& mesh, const FlowField& field, double time_s,
                  const ExtraCellFields& extra = {});
  const std::vector<std::pair<double, std::string>>& entries() const { return entries_; }

 private:
  std::string path_;
  std::vector<std::pair<double, std::string>> entries_;
};

}  // namespace drumcal
