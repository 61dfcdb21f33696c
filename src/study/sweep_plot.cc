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

// The x axis of a sweep plot: the first parameter's values, or their indices when one is
// not a number (then drawn as labelled tics).
struct XAxis {
  std::vector<double> x;
  bool numeric = true;
};

XAxis AxisOf(const SweepParameter& first) {
  XAxis axis;
  const size_t nx = first.values.size();
  axis.x.resize(nx);
  for (size_t i = 0; i < nx && axis.numeric; ++i) {
    axis.numeric = ParseNumber(first.values[i], &axis.x[i]);
  }
  if (!axis.numeric) {
    for (size_t i = 0; i < nx; ++i) axis.x[i] = static_cast<double>(i);
  }
  return axis;
}

// The curves of a sweep plot as gnuplot data blocks: one per combination of the other
// parameters that has a point to draw (gnuplot fails on a plot whose every data set is
// empty, and an empty curve would only clutter the key).
struct Curves {
  std::string data;                                 // the blocks, two blank lines apart
  std::vector<std::pair<int, std::string>> blocks;  // (index in the data, label)
  int omitted = 0;                                  // points whose run failed
};

Curves CurvesOf(const std::vector<SweepParameter>& parameters,
                const std::vector<SweepPoint>& points, const std::string& column,
                const XAxis& axis) {
  const size_t nx = axis.x.size();
  // Grid order is row-major with the first parameter slowest, so point i has x index
  // i / curves and curve i % curves, the curve being one combination of the other values.
  const size_t curves = points.size() / nx;
  Curves out;
  std::ostringstream data;
  for (size_t c = 0; c < curves; ++c) {
    std::ostringstream rows;
    int drawn = 0;
    for (size_t ix = 0; ix < nx; ++ix) {
      const SweepPoint& p = points[ix * curves + c];
      double y = 0.0;
      if (p.summary.status != RunStatus::kOk) {
        ++out.omitted;
        continue;
      }
      if (!SweepMetricValue(p.summary, column, &y) || !std::isfinite(y)) continue;
      rows << Number(axis.x[ix]) << " " << Number(y) << "\n";
      ++drawn;
    }
    if (drawn == 0) continue;
    std::string label;
    for (size_t k = 1; k < parameters.size(); ++k) {
      label += (k > 1 ? ", " : "") + parameters[k].key + "=" + points[c].values[k];
    }
    if (!out.blocks.empty()) data << "\n\n";
    data << rows.str();
    out.blocks.emplace_back(static_cast<int>(out.blocks.size()), label);
  }
  out.data = data.str();
  return out;
}

// The gnuplot script drawing `curves` (their data at data_path) against the first parameter.
std::string PlotScript(const SweepParameter& first, const std::string& column, const XAxis& axis,
                       const Curves& curves, const std::string& data_path) {
  std::string title = column + " vs " + first.key;
  if (curves.omitted > 0)
    title += " (" + std::to_string(curves.omitted) + " failed points omitted)";
  std::ostringstream gp;
  gp << "set title " << io::GnuplotQuote(title) << "\n"
     << "set grid\n"
     << "set xlabel " << io::GnuplotQuote(first.key) << "\n"
     << "set ylabel "
     << io::GnuplotQuote(
            io::MetricUnit(column).empty() ? column : column + " [" + io::MetricUnit(column) + "]")
     << "\n"
     << "set key below\n";
  if (!axis.numeric) {
    gp << "set xrange [-0.5:" << Number(static_cast<double>(axis.x.size()) - 0.5) << "]\n"
       << "set xtics (";
    for (size_t i = 0; i < axis.x.size(); ++i) {
      gp << (i > 0 ? ", " : "") << io::GnuplotQuote(first.values[i]) << " " << i;
    }
    gp << ")\n";
  }
  gp << "plot ";
  for (size_t b = 0; b < curves.blocks.size(); ++b) {
    const std::string& label = curves.blocks[b].second;
    gp << (b > 0 ? ", \\\n     " : "") << io::GnuplotQuote(data_path) << " index "
       << curves.blocks[b].first << " using 1:2 with linespoints lw 1.5 pt 7 "
       << (label.empty() ? std::string("notitle") : "title " + io::GnuplotQuote(label));
  }
  gp << "\n";
  return gp.str();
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
  const XAxis axis = AxisOf(parameters.front());
  const Curves curves = CurvesOf(parameters, points, column, axis);
  if (curves.blocks.empty()) {
    *note = "no ok point has a finite " + column + "; " + png + " not written";
    return io::PlotStatus::kFailed;
  }
  const std::string data_path = io::TempPathFor((fs::path(dir) / (column + ".dat")).string());
  std::string error;
  if (!io::WriteFileAtomic(data_path, curves.data, &error)) {
    *note = "cannot write the plot data: " + error;
    return io::PlotStatus::kFailed;
  }
  const io::PlotStatus status = io::RenderGnuplot(
      png, PlotScript(parameters.front(), column, axis, curves, data_path), 1000, 700, note);
  std::remove(data_path.c_str());
  return status;
}

}  // namespace tiltopt::study
