#pragma once
/// \file gnuplot.hpp
/// PNG pictures through gnuplot, for every command that draws one. A picture is a script run by
/// gnuplot in the script's own folder (so the script names its data and output files relative
/// to it and can be rerun by hand), writing a temporary PNG that is renamed over the final name
/// only when gnuplot succeeded (no half-written picture under the final name).
/// Terminal: pngcairo when `gnuplot -e "set terminal"` lists it, else png; probed once per
/// process. A missing or failing gnuplot gives a warning and a false return; these functions
/// never throw and never fail a run.
#include <string>
#include <utility>
#include <vector>

namespace drumcal {

/// "pngcairo" or "png"; empty when no gnuplot with a PNG terminal runs (probed once).
std::string gnuplot_png_terminal();
/// True when gnuplot with a PNG terminal runs.
bool gnuplot_available();

/// Runs gnuplot on the script file `script` in the script's folder. On failure returns false
/// with a warning: into *warning when given, else printed on stderr ("drumcal: warning: ...").
bool run_gnuplot(const std::string& script, std::string* warning = nullptr);

/// Runs `script`, which writes each pair's first file (a temporary PNG), then renames each to
/// its second (the final PNG). If gnuplot fails, every temporary PNG is removed and nothing is
/// renamed. Warnings as for run_gnuplot.
bool finish_pngs(const std::string& script, const std::vector<std::pair<std::string, std::string>>& tmp_to_png,
                 std::string* warning = nullptr);
/// finish_pngs for one picture.
bool finish_png(const std::string& script, const std::string& png_tmp, const std::string& png,
                std::string* warning = nullptr);

/// A picture from the text of a script that holds its data inline: @TERMINAL@ becomes the
/// probed terminal at 900 x 600 pixels (pngcairo: enhanced, font Sans 11) and @OUTPUT@ the
/// temporary PNG. The script is written beside `png` for the run and removed after it.
bool render_png(const std::string& script_text, const std::string& png, std::string* warning = nullptr);

}  // namespace drumcal
