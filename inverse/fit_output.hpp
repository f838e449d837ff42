#pragma once
/// \file fit_output.hpp
/// What `drumcal fit` writes: DIR/fit.json, DIR/history.csv and PNGs (gnuplot; a missing gnuplot
/// skips the pictures with a warning), all written atomically; the Ceres-style brief report; and
/// the optimiser comparison (compare.csv, compare.json, compare_curves.csv, compare.png).
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "fit.hpp"
#include "fit_spec.hpp"
#include "targets.hpp"

namespace drumcal::inverse {

/// fit.json as text (nlohmann-json), see the README section of `drumcal fit` for its keys.
std::string fit_json_text(const FitResult& r, const FitSpec& spec, const Targets& targets);
/// history.csv: one row per evaluated point (the header, then history_csv_row of each).
std::string history_csv_text(const FitResult& r, const FitSpec& spec);
std::string history_csv_header(const std::vector<FitParameter>& parameters,
                               const std::vector<double>& speeds);
std::string history_csv_row(const PointEvaluation& e);

/// history.csv as the fit goes: the file (DIR/history.live.csv) gets the header when constructed
/// and one flushed row per completed point through observer(); remove() deletes it once the final
/// history.csv is written. A fit that is killed leaves it behind, with every point completed.
/// The rows are the final history.csv's rows, in the same order.
class LiveHistory {
 public:
  LiveHistory(std::string path, const FitSpec& spec);  ///< throws std::runtime_error if unwritable
  Engine::PointObserver observer() const;
  void remove();
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::shared_ptr<std::ofstream> file_;
};

/// Writes fit.json, history.csv and the PNGs into dir (created if needed). Warnings (e.g. no
/// gnuplot) are appended to `warnings`.
void write_fit_outputs(const std::string& dir, const FitResult& r, const FitSpec& spec,
                       const Targets& targets, std::vector<std::string>* warnings);

/// Ceres-style brief report: status, evaluations, misfit, values with standard deviations,
/// singular values with their combinations, flags.
std::string brief_report(const FitResult& r, const FitSpec& spec);

struct CompareEntry {
  std::string optimizer;
  FitResult result;
};

/// compare.csv (one row per optimiser), compare_curves.csv (best misfit against wall time and
/// points, per optimiser), compare.json (both), compare.png (best misfit against wall time) and
/// compare_points.png (against parameter points evaluated).
void write_compare_outputs(const std::string& dir, const std::vector<CompareEntry>& entries,
                           const FitSpec& spec, std::vector<std::string>* warnings);
std::string compare_table(const std::vector<CompareEntry>& entries);

}  // namespace drumcal::inverse
