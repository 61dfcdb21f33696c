// Rendering a PNG with gnuplot, shared by every command that plots.
#pragma once

#include <string>

namespace tiltopt::io {

enum class PlotStatus {
  kWritten,  // the PNG is in place
  kSkipped,  // gnuplot is not installed (not an error)
  kFailed,   // gnuplot ran but failed (a warning: the results stand without the plot)
};

// Absolute path of `gnuplot` found on PATH, or empty.
std::string FindGnuplot();

// Quotes `s` as a gnuplot single-quoted string ('' is an embedded quote).
std::string GnuplotQuote(const std::string& s);

// Renders `png_path` (width x height pixels) by running gnuplot on `body`, the plotting
// commands only: the terminal (pngcairo where available, else png, noenhanced) and the
// output file are set here. The PNG is written under a temporary name and renamed, so a
// failed plot leaves no file. *note says what happened when the result is not kWritten.
PlotStatus RenderGnuplot(const std::string& png_path, const std::string& body, int width,
                         int height, std::string* note);

}  // namespace tiltopt::io
