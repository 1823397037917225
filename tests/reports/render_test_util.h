// Rendering pages in a real browser for tests: headless Chromium (Debian's `chromium`, installed
// by scripts/setup) screenshots a local HTML file with name resolution disabled, and the PNG is
// decoded here with zlib (8-bit RGB or RGBA, not interlaced: what Chromium writes), with colour
// predicates for the plot colours of reports/svg.h. Shared by test_report_render (the
// certification report) and test_experiment_render (the experiment report).
#pragma once

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace safed::testing::render {

// ---- PNG decoding (8-bit RGB or RGBA, not interlaced; what Chromium writes) ---------------

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3
  const std::uint8_t* At(int x, int y) const {
    return &rgb[3 * (static_cast<std::size_t>(y) * width + x)];
  }
};

inline std::uint32_t Be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

inline int Paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

// Returns an empty string on success, otherwise what is wrong with the file.
inline std::string DecodePng(const std::string& path, Image* img) {
  std::ifstream in(path, std::ios::binary);
  const std::vector<std::uint8_t> f((std::istreambuf_iterator<char>(in)),
                                    std::istreambuf_iterator<char>());
  static const std::uint8_t kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (f.size() < 8 || !std::equal(kSig, kSig + 8, f.begin())) return "not a PNG file: " + path;
  int depth = 0, type = -1, interlace = -1;
  std::vector<std::uint8_t> idat;
  bool ended = false;
  for (std::size_t pos = 8; !ended;) {
    if (pos + 12 > f.size()) return "truncated PNG (no IEND)";
    const std::uint32_t len = Be32(&f[pos]);
    if (len > f.size() - pos - 12) return "truncated PNG chunk";
    const std::uint8_t* chunk = &f[pos + 4];  // type, then data
    if (crc32(0, chunk, len + 4) != Be32(chunk + 4 + len)) return "PNG chunk CRC mismatch";
    const std::string name(reinterpret_cast<const char*>(chunk), 4);
    const std::uint8_t* data = chunk + 4;
    if (name == "IHDR" && len == 13) {
      img->width = static_cast<int>(Be32(data));
      img->height = static_cast<int>(Be32(data + 4));
      depth = data[8], type = data[9], interlace = data[12];
    } else if (name == "IDAT") {
      idat.insert(idat.end(), data, data + len);
    } else if (name == "IEND") {
      ended = true;
    }
    pos += 12 + len;
  }
  if (depth != 8 || (type != 2 && type != 6) || interlace != 0) return "unsupported PNG format";
  const int channels = type == 6 ? 4 : 3;
  const std::size_t stride = static_cast<std::size_t>(img->width) * channels;
  std::vector<std::uint8_t> raw((stride + 1) * img->height);
  uLongf raw_len = raw.size();
  if (uncompress(raw.data(), &raw_len, idat.data(), idat.size()) != Z_OK || raw_len != raw.size()) {
    return "PNG image data does not inflate to " + std::to_string(raw.size()) + " bytes";
  }
  std::vector<std::uint8_t> prev(stride, 0), cur(stride);
  img->rgb.resize(static_cast<std::size_t>(img->width) * img->height * 3);
  for (int y = 0; y < img->height; ++y) {
    const std::uint8_t* row = &raw[y * (stride + 1)];
    const int filter = row[0];
    if (filter > 4) return "bad PNG filter type " + std::to_string(filter);
    for (std::size_t i = 0; i < stride; ++i) {
      const int a = i >= static_cast<std::size_t>(channels) ? cur[i - channels] : 0, b = prev[i],
                c = i >= static_cast<std::size_t>(channels) ? prev[i - channels] : 0;
      const int pred = filter == 0   ? 0
                       : filter == 1 ? a
                       : filter == 2 ? b
                       : filter == 3 ? (a + b) / 2
                                     : Paeth(a, b, c);
      cur[i] = static_cast<std::uint8_t>(row[1 + i] + pred);
    }
    for (int x = 0; x < img->width; ++x) {
      for (int k = 0; k < 3; ++k)
        img->rgb[3 * (static_cast<std::size_t>(y) * img->width + x) + k] = cur[x * channels + k];
    }
    std::swap(prev, cur);
  }
  return "";
}

// ---- what the screenshot shows ---------------------------------------------------------------

// Colour families, tolerant of anti-aliasing (blends with the white page) and of the 50 %
// opacity histogram bars. Text is black, grey or the verdict's #b00 / #070, whose blends with
// white keep g == b or r == b, so none of them is blue or orange.
inline bool Blue(const std::uint8_t* p) { return p[2] > p[0] + 40 && p[2] > p[1] + 15; }  // #1f77b4
inline bool Orange(const std::uint8_t* p) {
  return p[0] > 200 && p[1] > p[2] + 60 && p[0] > p[1] + 40;
}  // #ff7f0e
inline bool Red(const std::uint8_t* p) {
  return p[0] > 180 && p[0] > p[1] + 60 && std::abs(p[1] - p[2]) < 25;
}  // #d62728
inline bool VerdictRed(const std::uint8_t* p) {
  return p[0] > 150 && p[1] < 60 && p[2] < 60;
}  // #b00
inline bool Dark(const std::uint8_t* p) { return p[0] < 80 && p[1] < 80 && p[2] < 80; }
inline bool Ink(const std::uint8_t* p) { return p[0] < 245 || p[1] < 245 || p[2] < 245; }

// Visits every pixel of a screenshot: top(p) in the first `top_rows` rows, body(y, p) below.
// Returns the ink fraction (non-background pixels) of the whole image.
template <typename Top, typename Body>
double ScanScreenshot(const Image& img, int top_rows, Top&& top, Body&& body) {
  long ink = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* p = img.At(x, y);
      ink += Ink(p);
      if (y < top_rows) {
        top(p);
      } else {
        body(y, p);
      }
    }
  }
  return static_cast<double>(ink) / (static_cast<double>(img.width) * img.height);
}

// Runs of indices whose count is at least `min_count`, merged across gaps up to `gap`; returns
// [begin, end) pairs of runs at least `min_len` long.
inline std::vector<std::pair<int, int>> Bands(const std::vector<int>& count, int min_count, int gap,
                                              int min_len) {
  std::vector<std::pair<int, int>> bands;
  int begin = -1, last = -1;
  for (int i = 0; i <= static_cast<int>(count.size()); ++i) {
    const bool on = i < static_cast<int>(count.size()) && count[i] >= min_count;
    if (on && begin >= 0 && i - last > gap) {
      if (last + 1 - begin >= min_len) bands.push_back({begin, last + 1});
      begin = -1;
    }
    if (on) {
      if (begin < 0) begin = i;
      last = i;
    }
  }
  if (begin >= 0 && last + 1 - begin >= min_len) bands.push_back({begin, last + 1});
  return bands;
}

// Debian's chromium from PATH, or SAFED_CHROMIUM; empty when there is none.
inline std::string FindChromium() {
  if (const char* env = std::getenv("SAFED_CHROMIUM"))
    return std::filesystem::exists(env) ? env : "";
  std::stringstream path(std::getenv("PATH") ? std::getenv("PATH") : "");
  for (std::string d; std::getline(path, d, ':');) {
    if (!d.empty() && std::filesystem::exists(std::filesystem::path(d) / "chromium")) {
      return (std::filesystem::path(d) / "chromium").string();
    }
  }
  return "";
}

// Writes `html` to DIR/NAME.html, screenshots it in headless Chromium at width x height (its
// own profile, every host name resolving to nothing, so the page can only show what the file
// holds) and decodes the PNG into *img. Returns "" on success, else what went wrong (with the
// command and the end of Chromium's log).
inline std::string ScreenshotPage(const std::string& chromium, const std::filesystem::path& dir,
                                  const std::string& name, const std::string& html, int width,
                                  int height, Image* img) {
  namespace fs = std::filesystem;
  if (chromium.empty()) {
    return "chromium not found (PATH, or SAFED_CHROMIUM): this test renders a report in headless "
           "Chromium; install Debian's chromium with scripts/setup";
  }
  const fs::path page = dir / (name + ".html"), png = dir / (name + ".png"),
                 log = dir / (name + ".log");
  std::ofstream(page) << html;
  const std::string cmd = "timeout 120 '" + chromium +
                          "' --headless --no-sandbox --disable-gpu --hide-scrollbars "
                          "--no-first-run --disable-background-networking --disable-dev-shm-usage "
                          "--force-device-scale-factor=1 --host-resolver-rules='MAP * ~NOTFOUND' "
                          "--user-data-dir='" +
                          (dir / (name + ".profile")).string() +
                          "' --window-size=" + std::to_string(width) + "," +
                          std::to_string(height) + " --screenshot='" + png.string() + "' 'file://" +
                          page.string() + "' >'" + log.string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream log_in(log);
  const std::string output((std::istreambuf_iterator<char>(log_in)),
                           std::istreambuf_iterator<char>());
  const std::string tail = output.substr(output.size() > 4000 ? output.size() - 4000 : 0);
  if (rc != 0) return "chromium failed: " + cmd + "\n" + tail;
  if (!fs::exists(png)) return "chromium wrote no screenshot: " + cmd + "\n" + tail;
  const std::string error = DecodePng(png.string(), img);
  if (!error.empty()) return error;
  if (img->width != width || img->height != height) {
    return "screenshot is " + std::to_string(img->width) + " x " + std::to_string(img->height) +
           ", not " + std::to_string(width) + " x " + std::to_string(height);
  }
  return "";
}

}  // namespace safed::testing::render
