// Minimal inline-SVG plotting for self-contained HTML reports: scatter and line series on
// linear axes with the data range and a few ticks. No external resources.
#pragma once

#include <string>
#include <vector>

namespace safed::reports {

struct Series {
  std::vector<double> x, y;
  std::string color = "#1f77b4";
  bool line = false;  // polyline instead of dots
  bool bars = false;  // histogram bars (x = bin left edges, last x = right edge of last bin)
  std::string label;
};

struct PlotSpec {
  std::string title, x_label, y_label;
  int width = 360, height = 260;
  std::vector<Series> series;
  std::vector<double> vertical_lines;  // e.g. the certified bound
};

std::string RenderPlot(const PlotSpec& spec);

// An SVG coordinate or length: "%.1f".
std::string Px(double v);

// Escapes &, <, >, " for HTML text and attributes.
std::string HtmlEscape(const std::string& text);

}  // namespace safed::reports
