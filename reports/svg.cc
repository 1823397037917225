#include "reports/svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace safed::reports {
namespace {

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// The x and y range of all series and vertical lines, widened by 1 each way when empty or flat.
void DataRange(const PlotSpec& spec, double* x_min, double* x_max, double* y_min, double* y_max) {
  double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin;
  for (const Series& s : spec.series) {
    for (double v : s.x)
      if (std::isfinite(v)) {
        xmin = std::min(xmin, v);
        xmax = std::max(xmax, v);
      }
    for (double v : s.y)
      if (std::isfinite(v)) {
        ymin = std::min(ymin, v);
        ymax = std::max(ymax, v);
      }
    if (s.bars) ymin = std::min(ymin, 0.0);
  }
  for (double v : spec.vertical_lines)
    if (std::isfinite(v)) {
      xmin = std::min(xmin, v);
      xmax = std::max(xmax, v);
    }
  if (!(xmin < xmax)) {
    xmin -= 1;
    xmax += 1;
  }
  if (!(ymin < ymax)) {
    ymin -= 1;
    ymax += 1;
  }
  *x_min = xmin;
  *x_max = xmax;
  *y_min = ymin;
  *y_max = ymax;
}

}  // namespace

std::string HtmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string Px(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

std::string RenderPlot(const PlotSpec& spec) {
  double xmin = 0, xmax = 0, ymin = 0, ymax = 0;
  DataRange(spec, &xmin, &xmax, &ymin, &ymax);
  const double left = 52, right = 12, top = 24, bottom = 40;
  const double w = spec.width - left - right, h = spec.height - top - bottom;
  auto sx = [&](double v) { return left + (v - xmin) / (xmax - xmin) * w; };
  auto sy = [&](double v) { return top + h - (v - ymin) / (ymax - ymin) * h; };
  std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
                    std::to_string(spec.width) + "\" height=\"" + std::to_string(spec.height) +
                    "\" font-family=\"sans-serif\" font-size=\"10\">";
  svg += "<text x=\"" + Px(spec.width / 2.0) +
         "\" y=\"14\" text-anchor=\"middle\" font-size=\"12\">" + HtmlEscape(spec.title) +
         "</text>";
  svg += "<rect x=\"" + Px(left) + "\" y=\"" + Px(top) + "\" width=\"" + Px(w) + "\" height=\"" +
         Px(h) + "\" fill=\"none\" stroke=\"#444\"/>";
  for (int t = 0; t <= 4; ++t) {
    const double xv = xmin + (xmax - xmin) * t / 4, yv = ymin + (ymax - ymin) * t / 4;
    svg += "<text x=\"" + Px(sx(xv)) + "\" y=\"" + Px(top + h + 12) + "\" text-anchor=\"middle\">" +
           Num(xv) + "</text>";
    svg += "<text x=\"" + Px(left - 4) + "\" y=\"" + Px(sy(yv) + 3) + "\" text-anchor=\"end\">" +
           Num(yv) + "</text>";
  }
  svg += "<text x=\"" + Px(left + w / 2) + "\" y=\"" + Px(spec.height - 6.0) +
         "\" text-anchor=\"middle\">" + HtmlEscape(spec.x_label) + "</text>";
  svg += "<text x=\"10\" y=\"" + Px(top + h / 2) + "\" transform=\"rotate(-90 10 " +
         Px(top + h / 2) + ")\" text-anchor=\"middle\">" + HtmlEscape(spec.y_label) + "</text>";
  for (const Series& s : spec.series) {
    if (s.bars) {
      for (std::size_t i = 0; i + 1 < s.x.size() && i < s.y.size(); ++i) {
        svg += "<rect x=\"" + Px(sx(s.x[i])) + "\" y=\"" + Px(sy(s.y[i])) + "\" width=\"" +
               Px(std::max(0.5, sx(s.x[i + 1]) - sx(s.x[i]))) + "\" height=\"" +
               Px(std::max(0.0, sy(0) - sy(s.y[i]))) + "\" fill=\"" + s.color +
               "\" fill-opacity=\"0.5\"/>";
      }
    } else if (s.line) {
      std::string pts;
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
          pts += Px(sx(s.x[i])) + "," + Px(sy(s.y[i])) + " ";
      }
      svg += "<polyline points=\"" + pts + "\" fill=\"none\" stroke=\"" + s.color +
             "\" stroke-width=\"1.5\"/>";
    } else {
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        svg += "<circle cx=\"" + Px(sx(s.x[i])) + "\" cy=\"" + Px(sy(s.y[i])) +
               "\" r=\"1.8\" fill=\"" + s.color + "\"/>";
      }
    }
  }
  for (double v : spec.vertical_lines) {
    if (!std::isfinite(v)) continue;
    svg += "<line x1=\"" + Px(sx(v)) + "\" x2=\"" + Px(sx(v)) + "\" y1=\"" + Px(top) + "\" y2=\"" +
           Px(top + h) + "\" stroke=\"#d62728\" stroke-dasharray=\"4 3\"/>";
  }
  svg += "</svg>";
  return svg;
}

}  // namespace safed::reports
