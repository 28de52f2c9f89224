// pbac::plot end to end: every panel kind drawn by the real interpreter, each PNG decoded here
// (zlib) and checked for its exact size and for the marks its options promise: the series'
// colour, a band's translucent fill, error bars and whiskers (more ink than the same figure
// without them), a step function's long flat runs, a line broken at a non-finite point, one
// colour per label across panels, a heatmap's colour map. Then the error paths: no interpreter,
// no matplotlib, an unwritable path, a malformed figure.
//
// The figures are left in plot_test_figures/ under the working directory (the build folder
// under ctest), to be looked at.
#include "plot/plot.h"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/error.h"

namespace pbac::plot {
namespace {

namespace fs = std::filesystem;

struct Rgb {
  int r, g, b;
};
// matplotlib's tab10, the colours of the first series labels in order of appearance.
constexpr Rgb kBlue{31, 119, 180}, kOrange{255, 127, 14}, kGreen{44, 160, 44};
// kBlue at alpha 0.2 over white: the band's fill.
constexpr Rgb kBlueBand{210, 228, 240};

// A decoded 8-bit RGB(A) PNG (the only kind matplotlib's Agg writes), alpha dropped.
struct Image {
  int width = 0, height = 0;
  std::vector<Rgb> pixels;  // row-major
  const Rgb& at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

uint32_t Be32(const std::string& s, size_t at) {
  return (uint32_t(uint8_t(s[at])) << 24) | (uint32_t(uint8_t(s[at + 1])) << 16) |
         (uint32_t(uint8_t(s[at + 2])) << 8) | uint32_t(uint8_t(s[at + 3]));
}

int Paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

// Checks the signature and IHDR (size, 8-bit RGB or RGBA, not interlaced), inflates the IDAT
// stream and undoes the per-row filters (PNG spec §9).
Image DecodePng(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Image img;
  EXPECT_GE(png.size(), 33u) << path;
  if (png.size() < 33) return img;
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << path;
  EXPECT_EQ(png.substr(12, 4), "IHDR") << path;
  img.width = static_cast<int>(Be32(png, 16));
  img.height = static_cast<int>(Be32(png, 20));
  const int bit_depth = uint8_t(png[24]), colour_type = uint8_t(png[25]);
  EXPECT_EQ(bit_depth, 8) << path;
  EXPECT_TRUE(colour_type == 2 || colour_type == 6) << path << ": colour type " << colour_type;
  EXPECT_EQ(uint8_t(png[28]), 0) << path << ": interlaced";
  const int channels = colour_type == 6 ? 4 : 3;
  std::string idat;
  for (size_t at = 8; at + 12 <= png.size();) {
    const uint32_t len = Be32(png, at);
    const std::string type = png.substr(at + 4, 4);
    if (type == "IDAT") idat += png.substr(at + 8, len);
    if (type == "IEND") break;
    at += 12 + len;
  }
  const size_t stride = static_cast<size_t>(img.width) * channels;
  std::vector<unsigned char> raw((stride + 1) * static_cast<size_t>(img.height));
  uLongf raw_size = static_cast<uLongf>(raw.size());
  const int rc = uncompress(raw.data(), &raw_size, reinterpret_cast<const Bytef*>(idat.data()),
                            static_cast<uLong>(idat.size()));
  EXPECT_EQ(rc, Z_OK) << path;
  EXPECT_EQ(raw_size, raw.size()) << path << ": image data does not match the IHDR size";
  if (rc != Z_OK || raw_size != raw.size()) return img;
  std::vector<unsigned char> cur(stride), prev(stride, 0);
  img.pixels.reserve(static_cast<size_t>(img.width) * img.height);
  for (int y = 0; y < img.height; ++y) {
    const unsigned char* row = raw.data() + static_cast<size_t>(y) * (stride + 1);
    const int filter = row[0];
    for (size_t i = 0; i < stride; ++i) {
      const int a = i >= size_t(channels) ? cur[i - channels] : 0, b = prev[i];
      const int c = i >= size_t(channels) ? prev[i - channels] : 0;
      const int pred = filter == 0   ? 0
                       : filter == 1 ? a
                       : filter == 2 ? b
                       : filter == 3 ? (a + b) / 2
                                     : Paeth(a, b, c);
      cur[i] = static_cast<unsigned char>(row[1 + i] + pred);
    }
    EXPECT_LE(filter, 4) << path << ": row " << y;
    for (int x = 0; x < img.width; ++x) {
      const unsigned char* p = cur.data() + static_cast<size_t>(x) * channels;
      img.pixels.push_back({p[0], p[1], p[2]});
    }
    std::swap(cur, prev);
  }
  return img;
}

bool Near(const Rgb& a, const Rgb& b, int tol = 3) {
  return std::abs(a.r - b.r) <= tol && std::abs(a.g - b.g) <= tol && std::abs(a.b - b.b) <= tol;
}

// Pixels of colour c in columns [x0, x1).
int Count(const Image& img, const Rgb& c, int x0 = 0, int x1 = -1) {
  if (x1 < 0) x1 = img.width;
  int n = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = x0; x < x1; ++x) n += Near(img.at(x, y), c);
  }
  return n;
}

// Whether p is c's ink: c blended with the white background at coverage >= 0.35, which counts
// the anti-aliased edges of thin lines too (a 1.5 px whisker has few pixels of exactly c). With
// c = black: grey ink (text, frame, whiskers).
bool IsInk(const Rgb& p, const Rgb& c);

int Ink(const Image& img, const Rgb& c, int x0 = 0, int x1 = -1) {
  if (x1 < 0) x1 = img.width;
  int n = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = x0; x < x1; ++x) n += IsInk(img.at(x, y), c);
  }
  return n;
}

bool IsInk(const Rgb& p, const Rgb& c) {
  const int span = std::max({255 - c.r, 255 - c.g, 255 - c.b});
  const int d = std::max({255 - p.r, 255 - p.g, 255 - p.b});  // coverage * span
  if (d < 0.35 * span) return false;
  const double t = static_cast<double>(d) / span;
  const Rgb blend{static_cast<int>(std::lround(255 - t * (255 - c.r))),
                  static_cast<int>(std::lround(255 - t * (255 - c.g))),
                  static_cast<int>(std::lround(255 - t * (255 - c.b)))};
  return Near(p, blend, 6);
}

// Columns holding a vertical run of c's ink between min_len and max_len pixels long: whiskers,
// not text (shorter) nor the axes' frame (longer).
int VerticalRuns(const Image& img, const Rgb& c, int min_len, int max_len) {
  int columns = 0;
  for (int x = 0; x < img.width; ++x) {
    bool found = false;
    for (int y = 0, run = 0; y <= img.height; ++y) {
      if (y < img.height && IsInk(img.at(x, y), c)) {
        ++run;
      } else {
        found |= run >= min_len && run <= max_len;
        run = 0;
      }
    }
    columns += found;
  }
  return columns;
}

int DistinctColours(const Image& img) {
  std::set<int> seen;
  for (const Rgb& p : img.pixels) seen.insert((p.r << 16) | (p.g << 8) | p.b);
  return static_cast<int>(seen.size());
}

// The longest horizontal run of colour c in any row.
int LongestRun(const Image& img, const Rgb& c) {
  int best = 0;
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0, run = 0; x < img.width; ++x) {
      run = Near(img.at(x, y), c) ? run + 1 : 0;
      best = std::max(best, run);
    }
  }
  return best;
}

Series Line(std::string label, std::vector<double> x, std::vector<double> y) {
  Series s;
  s.label = std::move(label);
  s.x = std::move(x);
  s.y = std::move(y);
  return s;
}

Figure OnePanel(const std::string& name, Panel panel, int w = 800, int h = 560) {
  Figure f;
  f.path = (fs::path("plot_test_figures") / (name + ".png")).string();
  f.title = "plot_test: " + name + "\nsecond title line";
  f.footer = "footer: machine, settings";
  f.width_px = w;
  f.height_px = h;
  f.panels.push_back(std::move(panel));
  return f;
}

Panel LinesPanel(Bounds bounds) {
  Panel p;
  p.title = "return against steps";
  p.x_label = "env steps";
  p.y_label = "return";
  p.bounds = bounds;
  Series s = Line("pbac", {}, {});
  for (int i = 0; i <= 20; ++i) {
    const double x = 5000.0 * i, y = 3000 * (1 - std::exp(-x / 30000));
    s.x.push_back(x);
    s.y.push_back(y);
    s.lo.push_back(y - 300 - 0.1 * y);
    s.hi.push_back(y + 300 + 0.1 * y);
  }
  p.series.push_back(s);
  return p;
}

// Every figure is drawn once, by one WriteFigures call (one python process), as callers do.
class PlotTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::create_directories("plot_test_figures");
    std::vector<Figure> figs;
    figs.push_back(OnePanel("band", LinesPanel(Bounds::kBand)));
    figs.push_back(OnePanel("error_bars", LinesPanel(Bounds::kErrorBars)));
    figs.push_back(OnePanel("no_bounds", LinesPanel(Bounds::kNone)));

    Panel step;
    step.title = "performance profile";
    step.x_label = "tau";
    step.y_label = "fraction of tasks";
    step.step = true;
    step.log_x = true;
    step.bounds = Bounds::kNone;
    step.series.push_back(Line("", {1, 2, 4, 8}, {0.2, 0.9, 0.4, 1.0}));
    figs.push_back(OnePanel("step", step));
    Panel slopes = step;
    slopes.step = false;
    figs.push_back(OnePanel("not_step", slopes));

    Panel bars;
    bars.kind = Panel::Kind::kBars;
    bars.title = "final return per task";
    bars.x_label = "task";
    bars.y_label = "return";
    bars.categories = {"hopper", "walker2d", "halfcheetah-sparse"};
    for (const char* name : {"pbac", "sac"}) {
      Series s;
      s.label = name;
      s.y = {1000, 2500, 1800};
      s.lo = {700, 2000, 1500};
      s.hi = {1300, 2900, 2100};
      bars.series.push_back(s);
    }
    // 903 px: 903 / 100 * 100 is 902.99999999999989 in doubles, which Agg would truncate.
    figs.push_back(OnePanel("bars", bars, 903, 577));
    for (Series& s : bars.series) s.lo.clear(), s.hi.clear();
    figs.push_back(OnePanel("bars_no_intervals", bars, 903, 577));

    Panel heat;
    heat.kind = Panel::Kind::kHeatmap;
    heat.title = "visits";
    heat.x_label = "x";
    heat.y_label = "z";
    heat.rows = 30;
    heat.cols = 40;
    for (int r = 0; r < heat.rows; ++r) {
      for (int c = 0; c < heat.cols; ++c) heat.grid.push_back(r * c);
    }
    heat.grid[7] = std::numeric_limits<double>::quiet_NaN();
    heat.x_min = -1;
    heat.x_max = 3;
    heat.y_min = 0;
    heat.y_max = 1.5;
    figs.push_back(OnePanel("heatmap", heat));

    // Two panels: "b" then "a" on the left, only "a" on the right. By label, "a" is orange in
    // both; by position it would be blue on the right.
    Figure two = OnePanel("two_panels", LinesPanel(Bounds::kNone), 1400, 560);
    two.panels[0].series = {Line("b", {0, 1, 2}, {0, 1, 2}), Line("a", {0, 1, 2}, {2, 1, 0})};
    two.panels.push_back(two.panels[0]);
    two.panels[1].series = {Line("a", {0, 1, 2}, {1, 2, 1.5})};
    figs.push_back(two);

    // Non-finite points: a flat line with a NaN in the middle and an inf at the end, its band
    // with a NaN and a -inf bound.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    Panel gaps;
    gaps.title = "a gap at x = 2";
    gaps.bounds = Bounds::kBand;
    Series g = Line("", {0, 1, 2, 3, 4, 5}, {1, 1, nan, 1, 1, inf});
    g.lo = {0.5, 0.5, 0.5, 0.5, 0.5, -inf};
    g.hi = {1.5, 1.5, nan, 1.5, 1.5, 1.5};
    gaps.series.push_back(g);
    figs.push_back(OnePanel("non_finite", gaps));

    try {
      WriteFigures(figs);
    } catch (const core::Error& e) {
      error_ = new std::string(e.what());
    }
  }
  static void TearDownTestSuite() {
    delete error_;
    error_ = nullptr;
  }
  void SetUp() override { ASSERT_EQ(error_, nullptr) << *error_; }

  static Image Load(const std::string& name) {
    const Image img = DecodePng((fs::path("plot_test_figures") / (name + ".png")).string());
    EXPECT_FALSE(img.pixels.empty()) << name;
    if (!img.pixels.empty()) {
      EXPECT_GT(DistinctColours(img), 20) << name << ": a blank image";
    }
    return img;
  }

  static std::string* error_;
};
std::string* PlotTest::error_ = nullptr;

TEST_F(PlotTest, FiguresHaveTheRequestedSize) {
  for (const char* name : {"band", "error_bars", "step", "heatmap", "non_finite"}) {
    const Image img = Load(name);
    EXPECT_EQ(img.width, 800) << name;
    EXPECT_EQ(img.height, 560) << name;
  }
  const Image bars = Load("bars");
  EXPECT_EQ(bars.width, 903);
  EXPECT_EQ(bars.height, 577);
  const Image two = Load("two_panels");
  EXPECT_EQ(two.width, 1400);
  EXPECT_EQ(two.height, 560);
}

TEST_F(PlotTest, BandIsATranslucentFillInTheLinesColour) {
  const Image band = Load("band"), none = Load("no_bounds");
  EXPECT_GT(Count(band, kBlue), 300);
  EXPECT_GT(Count(band, kBlueBand), 20000);  // the band covers a good part of the plot
  EXPECT_LT(Count(none, kBlueBand), 100);
}

TEST_F(PlotTest, ErrorBarsAddInkInTheLinesColour) {
  const Image bars = Load("error_bars"), none = Load("no_bounds");
  // 21 whiskers of 25 to 100 px each, with caps.
  EXPECT_GT(Ink(bars, kBlue), Ink(none, kBlue) + 1000);
  EXPECT_LT(Count(bars, kBlueBand), 100);  // no fill
}

TEST_F(PlotTest, StepLinesHaveLongFlatRuns) {
  // Held values over a third of the axis each: flat runs of well over 100 px. The same points
  // joined by slopes have only the legend-free line's short flat bits and the markers.
  EXPECT_GT(LongestRun(Load("step"), kBlue), 120);
  EXPECT_LT(LongestRun(Load("not_step"), kBlue), 40);
}

TEST_F(PlotTest, BarsAreGroupedWithIntervalWhiskers) {
  const Image bars = Load("bars"), plain = Load("bars_no_intervals");
  EXPECT_GT(Count(bars, kBlue), 20000);  // filled bars, one colour per series
  EXPECT_GT(Count(bars, kOrange), 20000);
  EXPECT_LT(Count(bars, kGreen), 50);  // no third series
  // Six dark whiskers, each 40+ px above its bar, where it shows against the background.
  const Rgb black{0, 0, 0};
  EXPECT_GE(VerticalRuns(bars, black, 40, 400), 6);
  EXPECT_EQ(VerticalRuns(plain, black, 40, 400), 0);
}

TEST_F(PlotTest, HeatmapUsesAColourMap) {
  const Image img = Load("heatmap");
  // viridis over 0..1131 in the cells and in the colour bar: many saturated colours, which text,
  // grid and frame (greys) never give.
  std::set<int> saturated;
  for (const Rgb& p : img.pixels) {
    if (std::max({p.r, p.g, p.b}) - std::min({p.r, p.g, p.b}) > 60) {
      saturated.insert((p.r << 16) | (p.g << 8) | p.b);
    }
  }
  EXPECT_GT(saturated.size(), 150u);
  EXPECT_GT(Count(img, Rgb{68, 1, 84}), 100);  // viridis(0): the row-0 / column-0 cells
  // Row 0 is the bottom: the largest count (yellow, viridis(1)) is the last row's last cell, top
  // right, next to the colour bar's top (~70 px of yellow alone); none in the lower half.
  const Rgb yellow{253, 231, 37};
  int top = 0, bottom = 0;
  for (int y = 0; y < img.height; ++y) {
    int& half = y < img.height / 2 ? top : bottom;
    for (int x = 0; x < img.width; ++x) half += Near(img.at(x, y), yellow, 8);
  }
  EXPECT_GT(top, 120);
  EXPECT_EQ(bottom, 0);
}

TEST_F(PlotTest, ASeriesKeepsItsColourAcrossPanels) {
  const Image img = Load("two_panels");
  const int half = img.width / 2;
  EXPECT_GT(Count(img, kBlue, 0, half), 200);    // "b"
  EXPECT_GT(Count(img, kOrange, 0, half), 200);  // "a"
  EXPECT_GT(Count(img, kOrange, half), 200);     // "a" again, orange
  EXPECT_LT(Count(img, kBlue, half), 20);
}

TEST_F(PlotTest, NonFinitePointsBreakTheLine) {
  const Image img = Load("non_finite");
  // The flat line y = 1: the row with the most line colour; between its first and last such
  // pixel there must be a gap (x = 1 .. 3 has no segment: x = 2 is NaN).
  int best_row = 0, best = 0;
  for (int y = 0; y < img.height; ++y) {
    int n = 0;
    for (int x = 0; x < img.width; ++x) n += Near(img.at(x, y), kBlue);
    if (n > best) best = n, best_row = y;
  }
  ASSERT_GT(best, 100);
  int first = -1, last = -1, longest_gap = 0;
  for (int x = 0; x < img.width; ++x) {
    if (!Near(img.at(x, best_row), kBlue)) continue;
    if (first < 0) first = x;
    if (last >= 0) longest_gap = std::max(longest_gap, x - last - 1);
    last = x;
  }
  EXPECT_GT(longest_gap, 100) << "row " << best_row << " from " << first << " to " << last;
  EXPECT_GT(Count(img, kBlueBand), 5000);  // the band where both bounds are finite
}

// Sets an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_) {
      ::setenv(name_, old_->c_str(), 1);
    } else {
      ::unsetenv(name_);
    }
  }

 private:
  const char* name_;
  std::optional<std::string> old_;
};

Figure Tiny(const std::string& path) {
  Figure f;
  f.path = path;
  f.width_px = 200;
  f.height_px = 150;
  f.panels.push_back(Panel{});
  f.panels[0].series.push_back(Line("", {0, 1}, {0, 1}));
  return f;
}

core::Error Thrown(const std::vector<Figure>& figs) {
  try {
    WriteFigures(figs);
  } catch (const core::Error& e) {
    return e;
  }
  ADD_FAILURE() << "WriteFigures did not throw";
  return core::Error(core::ErrorKind::kInternal, "");
}

TEST(PlotErrorTest, DefaultInterpreterCanDrawFigures) {
  if (std::getenv("PBAC_PYTHON") == nullptr) {
    EXPECT_TRUE(PythonInterpreter() == "/usr/bin/python3" || PythonInterpreter() == "python3");
  }
  EXPECT_TRUE(CanDrawFigures()) << PythonInterpreter() << " cannot import matplotlib";
}

TEST(PlotErrorTest, MissingInterpreterNamesThePackage) {
  ScopedEnv env("PBAC_PYTHON", "/nonexistent");
  EXPECT_EQ(PythonInterpreter(), "/nonexistent");
  EXPECT_FALSE(CanDrawFigures());
  const core::Error e = Thrown({Tiny("plot_test_figures/never.png")});
  EXPECT_EQ(e.kind(), core::ErrorKind::kIo);
  const std::string msg = e.what();
  EXPECT_NE(msg.find("matplotlib for /nonexistent not found"), std::string::npos) << msg;
  EXPECT_NE(msg.find("python3-matplotlib"), std::string::npos) << msg;
  EXPECT_NE(msg.find("PBAC_PYTHON"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

TEST(PlotErrorTest, FailedImportNamesThePackage) {
  // An interpreter that starts but whose `import matplotlib` fails: a matplotlib package that
  // raises ImportError, first on PYTHONPATH.
  const fs::path fake =
      fs::temp_directory_path() / ("pbac_plot_test_" + std::to_string(::getpid()));
  fs::create_directories(fake / "matplotlib");
  std::ofstream(fake / "matplotlib" / "__init__.py") << "raise ImportError('fake: no backend')\n";
  {
    ScopedEnv path("PYTHONPATH", fake.string());
    EXPECT_FALSE(CanDrawFigures());
    const core::Error e = Thrown({Tiny("plot_test_figures/never.png")});
    EXPECT_EQ(e.kind(), core::ErrorKind::kIo);
    const std::string msg = e.what();
    EXPECT_NE(msg.find("matplotlib for " + PythonInterpreter() + " not found"), std::string::npos)
        << msg;
    EXPECT_NE(msg.find("fake: no backend"), std::string::npos) << msg;
    EXPECT_NE(msg.find("python3-matplotlib"), std::string::npos) << msg;
  }
  fs::remove_all(fake);
}

TEST(PlotErrorTest, InterpreterThatIsNotPythonIsReported) {
  ScopedEnv env("PBAC_PYTHON", "/bin/false");
  const core::Error e = Thrown({Tiny("plot_test_figures/a.png"), Tiny("plot_test_figures/b.png")});
  EXPECT_EQ(e.kind(), core::ErrorKind::kIo);
  EXPECT_STREQ(e.what(),
               "cannot draw plot_test_figures/a.png (and 1 more): /bin/false exited with status 1");
}

TEST(PlotErrorTest, UnwritablePathNamesTheFigure) {
  const core::Error e = Thrown({Tiny("/nonexistent-folder/fig.png")});
  EXPECT_EQ(e.kind(), core::ErrorKind::kIo);
  const std::string msg = e.what();
  EXPECT_EQ(msg.rfind("cannot draw /nonexistent-folder/fig.png: ", 0), 0u) << msg;
  EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

TEST(PlotErrorTest, MalformedFiguresAreCallerBugs) {
  Figure f = Tiny("plot_test_figures/never.png");
  f.panels[0].series[0].y.push_back(2);  // 2 x, 3 y
  EXPECT_EQ(Thrown({f}).kind(), core::ErrorKind::kInternal);
  f = Tiny("plot_test_figures/never.png");
  f.panels[0].kind = Panel::Kind::kHeatmap;
  f.panels[0].rows = 2;
  f.panels[0].cols = 2;
  f.panels[0].grid = {1, 2, 3};
  EXPECT_EQ(Thrown({f}).kind(), core::ErrorKind::kInternal);
  f = Tiny("plot_test_figures/never.png");
  f.width_px = 10;
  EXPECT_EQ(Thrown({f}).kind(), core::ErrorKind::kInternal);
  EXPECT_FALSE(fs::exists("plot_test_figures/never.png"));
}

}  // namespace
}  // namespace pbac::plot
