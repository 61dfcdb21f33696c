#include "tiltopt/io/gnuplot.h"

#include <sys/stat.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "tiltopt/io/results.h"

namespace tiltopt::io {
namespace {

std::string ShellWord(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

std::string GnuplotQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("''") : std::string(1, c);
  return out + "'";
}

PlotStatus RenderGnuplot(const std::string& png_path, const std::string& body, int width,
                         int height, std::string* note) {
  const std::string gnuplot = FindGnuplot();
  if (gnuplot.empty()) {
    *note = "gnuplot not found on PATH; " + png_path + " not written";
    return PlotStatus::kSkipped;
  }
  const std::string tmp_png = TempPathFor(png_path);
  const std::string script_path = TempPathFor(png_path + ".gp");
  std::ostringstream gp;
  gp << "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
     << "  set terminal pngcairo noenhanced size " << width << "," << height << "\n"
     << "} else {\n"
     << "  set terminal png noenhanced size " << width << "," << height << "\n"
     << "}\n"
     << "set output " << GnuplotQuote(tmp_png) << "\n"
     << body << "\nunset output\n";
  std::string error;
  if (!WriteFileAtomic(script_path, gp.str(), &error)) {
    *note = "cannot write the gnuplot script: " + error;
    return PlotStatus::kFailed;
  }
  const std::string command = ShellWord(gnuplot) + " " + ShellWord(script_path) + " 2>&1";
  std::string output;
  int status = -1;
  if (std::FILE* pipe = ::popen(command.c_str(), "r")) {
    char buf[512];
    while (std::fgets(buf, sizeof buf, pipe) != nullptr) {
      if (output.size() < 2000) output += buf;
    }
    status = ::pclose(pipe);
  }
  std::remove(script_path.c_str());
  struct stat st;
  const bool ran_ok = status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!ran_ok || ::stat(tmp_png.c_str(), &st) != 0 || st.st_size == 0) {
    std::remove(tmp_png.c_str());
    while (!output.empty() && (output.back() == '\n' || output.back() == ' ')) output.pop_back();
    *note = "gnuplot failed; " + png_path + " not written" + (output.empty() ? "" : ": " + output);
    return PlotStatus::kFailed;
  }
  if (std::rename(tmp_png.c_str(), png_path.c_str()) != 0) {
    *note = "cannot write " + png_path;
    std::remove(tmp_png.c_str());
    return PlotStatus::kFailed;
  }
  return PlotStatus::kWritten;
}

}  // namespace tiltopt::io
