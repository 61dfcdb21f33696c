// The PNG of one sweep metric (see WriteSweepPlot in sweep.h).
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "tiltopt/io/gnuplot.h"
#include "tiltopt/io/results.h"
#include "tiltopt/study/sweep.h"

namespace tiltopt::study {
namespace {

namespace fs = std::filesystem;

bool ParseNumber(const std::string& text, double* value) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) return false;
  *value = v;
  return true;
}

std::string Number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

std::string SweepPlotFile(const std::string& column) { return column + ".png"; }

io::PlotStatus WriteSweepPlot(const std::string& dir, const std::vector<SweepParameter>& parameters,
                              const std::vector<SweepPoint>& points, const std::string& column,
                              std::string* note) {
  const std::string png = (fs::path(dir) / SweepPlotFile(column)).string();
  if (parameters.empty() || points.empty()) {
    *note = "nothing swept; " + png + " not written";
    return io::PlotStatus::kFailed;
  }
  const SweepParameter& first = parameters.front();
  const size_t nx = first.values.size();
  // Grid order is row-major with the first parameter slowest, so point i has x index
  // i / curves and curve i % curves, the curve being one combination of the other values.
  const size_t curves = points.size() / nx;

  std::vector<double> x(nx);
  bool numeric = true;
  for (size_t i = 0; i < nx && numeric; ++i) numeric = ParseNumber(first.values[i], &x[i]);
  if (!numeric) {
    for (size_t i = 0; i < nx; ++i) x[i] = static_cast<double>(i);
  }

  // One data block per curve that has a point to draw (gnuplot fails on a plot whose every
  // data set is empty, and an empty curve would only clutter the key).
  std::ostringstream data;
  std::vector<std::pair<int, std::string>> blocks;  // (index in the data file, label)
  int omitted = 0;
  for (size_t c = 0; c < curves; ++c) {
    std::ostringstream rows;
    int drawn = 0;
    for (size_t ix = 0; ix < nx; ++ix) {
      const SweepPoint& p = points[ix * curves + c];
      double y = 0.0;
      if (p.summary.status != RunStatus::kOk) {
        ++omitted;
        continue;
      }
      if (!SweepMetricValue(p.summary, column, &y) || !std::isfinite(y)) continue;
      rows << Number(x[ix]) << " " << Number(y) << "\n";
      ++drawn;
    }
    if (drawn == 0) continue;
    std::string label;
    for (size_t k = 1; k < parameters.size(); ++k) {
      label += (k > 1 ? ", " : "") + parameters[k].key + "=" + points[c].values[k];
    }
    if (!blocks.empty()) data << "\n\n";  // two blank lines separate gnuplot data blocks
    data << rows.str();
    blocks.emplace_back(static_cast<int>(blocks.size()), label);
  }
  if (blocks.empty()) {
    *note = "no ok point has a finite " + column + "; " + png + " not written";
    return io::PlotStatus::kFailed;
  }

  const std::string data_path = io::TempPathFor((fs::path(dir) / (column + ".dat")).string());
  std::string error;
  if (!io::WriteFileAtomic(data_path, data.str(), &error)) {
    *note = "cannot write the plot data: " + error;
    return io::PlotStatus::kFailed;
  }

  std::string title = column + " vs " + first.key;
  if (omitted > 0) title += " (" + std::to_string(omitted) + " failed points omitted)";
  std::ostringstream gp;
  gp << "set title " << io::GnuplotQuote(title) << "\n"
     << "set grid\n"
     << "set xlabel " << io::GnuplotQuote(first.key) << "\n"
     << "set ylabel "
     << io::GnuplotQuote(
            io::MetricUnit(column).empty() ? column : column + " [" + io::MetricUnit(column) + "]")
     << "\n"
     << "set key below\n";
  if (!numeric) {
    gp << "set xrange [-0.5:" << Number(static_cast<double>(nx) - 0.5) << "]\n"
       << "set xtics (";
    for (size_t i = 0; i < nx; ++i) {
      gp << (i > 0 ? ", " : "") << io::GnuplotQuote(first.values[i]) << " " << i;
    }
    gp << ")\n";
  }
  gp << "plot ";
  for (size_t b = 0; b < blocks.size(); ++b) {
    const std::string& label = blocks[b].second;
    gp << (b > 0 ? ", \\\n     " : "") << io::GnuplotQuote(data_path) << " index "
       << blocks[b].first << " using 1:2 with linespoints lw 1.5 pt 7 "
       << (label.empty() ? std::string("notitle") : "title " + io::GnuplotQuote(label));
  }
  gp << "\n";
  const io::PlotStatus status = io::RenderGnuplot(png, gp.str(), 1000, 700, note);
  std::remove(data_path.c_str());
  return status;
}

}  // namespace tiltopt::study
