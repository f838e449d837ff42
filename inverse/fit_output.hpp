#pragma once
/// \file fit_output.hpp
/// What `drumcal fit` writes: DIR/fit.json, DIR/history.csv and PNGs (gnuplot; a missing gnuplot
/// skips the pictures with a warning), all written atomically; the Ceres-style brief report; and
/// the optimiser comparison (compare.csv, compare.json, compare_curves.csv, compare.png).
#include <string>
#include <vector>

#include "fit.hpp"
#include "fit_spec.hpp"
#include "targets.hpp"

namespace drumcal::inverse {

/// fit.json as text (nlohmann-json), see the README section of `drumcal fit` for its keys.
std::string fit_json_text(const FitResult& r, const FitSpec& spec, const Targets& targets);
/// history.csv: one row per evaluated point.
std::string history_csv_text(const FitResult& r, const FitSpec& spec);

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

/// Runs a gnuplot script that writes `png` (a temporary file renamed when complete; the script
/// must use the placeholder @OUTPUT@ for the output file and @TERMINAL@ for the terminal).
/// Returns false and sets `warning` when gnuplot is missing or fails.
bool run_gnuplot(const std::string& script, const std::string& png, std::string* warning);

}  // namespace drumcal::inverse
