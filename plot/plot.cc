#include "plot/plot.h"

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/error.h"

extern char** environ;

namespace pbac::plot {
namespace embedded {
// plot/pbac_plot.py, NUL-terminated (cmake: pbac_embed_text).
extern const unsigned char pbac_plot_py[];
extern const std::size_t pbac_plot_py_size;
}  // namespace embedded

namespace {

using nlohmann::json;

// pbac_plot.py's exit status when `import matplotlib` (or numpy) fails.
constexpr int kExitNoMatplotlib = 17;
constexpr int kMinPx = 64, kMaxPx = 16384;

// Non-finite values become null: JSON has no NaN, and the script reads null as "not drawn".
json Numbers(const std::vector<double>& v) {
  json out = json::array();
  for (double d : v) out.push_back(std::isfinite(d) ? json(d) : json(nullptr));
  return out;
}

void CheckBounds(const Series& s, size_t n, const std::string& where) {
  PBAC_CHECK(s.lo.size() == s.hi.size() && (s.lo.empty() || s.lo.size() == n),
             "{}: series '{}' has {} lo and {} hi values for {} points", where, s.label,
             s.lo.size(), s.hi.size(), n);
}

json PanelJson(const Panel& p, const std::string& where) {
  json j = {{"title", p.title}, {"x_label", p.x_label}, {"y_label", p.y_label}};
  json series = json::array();
  for (const Series& s : p.series) {
    series.push_back({{"label", s.label}, {"x", Numbers(s.x)}, {"y", Numbers(s.y)},
                      {"lo", Numbers(s.lo)}, {"hi", Numbers(s.hi)}});
  }
  switch (p.kind) {
    case Panel::Kind::kLines:
      for (const Series& s : p.series) {
        PBAC_CHECK(s.x.size() == s.y.size(), "{}: series '{}' has {} x and {} y values", where,
                   s.label, s.x.size(), s.y.size());
        CheckBounds(s, s.y.size(), where);
      }
      j["kind"] = "lines";
      j["series"] = std::move(series);
      j["bounds"] = p.bounds == Bounds::kNone   ? "none"
                    : p.bounds == Bounds::kBand ? "band"
                                                : "error_bars";
      j["step"] = p.step;
      j["log_x"] = p.log_x;
      break;
    case Panel::Kind::kBars:
      for (const Series& s : p.series) {
        PBAC_CHECK(s.y.size() == p.categories.size(),
                   "{}: series '{}' has {} values for {} categories", where, s.label, s.y.size(),
                   p.categories.size());
        CheckBounds(s, s.y.size(), where);
      }
      j["kind"] = "bars";
      j["series"] = std::move(series);
      j["categories"] = p.categories;
      break;
    case Panel::Kind::kHeatmap:
      PBAC_CHECK(p.rows > 0 && p.cols > 0 &&
                     p.grid.size() == static_cast<size_t>(p.rows) * static_cast<size_t>(p.cols),
                 "{}: heatmap of {} x {} with {} values", where, p.rows, p.cols, p.grid.size());
      PBAC_CHECK(std::isfinite(p.x_min) && std::isfinite(p.x_max) && std::isfinite(p.y_min) &&
                     std::isfinite(p.y_max) && p.x_min < p.x_max && p.y_min < p.y_max,
                 "{}: heatmap extents x [{}, {}], y [{}, {}]", where, p.x_min, p.x_max, p.y_min,
                 p.y_max);
      j["kind"] = "heatmap";
      j["grid"] = Numbers(p.grid);
      j["rows"] = p.rows;
      j["cols"] = p.cols;
      j["x_min"] = p.x_min;
      j["x_max"] = p.x_max;
      j["y_min"] = p.y_min;
      j["y_max"] = p.y_max;
      break;
  }
  return j;
}

json FiguresJson(const std::vector<Figure>& figures) {
  json out = json::array();
  for (const Figure& f : figures) {
    PBAC_CHECK(!f.path.empty(), "a figure has no path");
    PBAC_CHECK(f.width_px >= kMinPx && f.width_px <= kMaxPx && f.height_px >= kMinPx &&
                   f.height_px <= kMaxPx,
               "{}: {} x {} px, expected each in [{}, {}]", f.path, f.width_px, f.height_px,
               kMinPx, kMaxPx);
    json panels = json::array();
    for (size_t i = 0; i < f.panels.size(); ++i) {
      panels.push_back(PanelJson(f.panels[i], fmt::format("{} panel {}", f.path, i)));
    }
    out.push_back({{"path", f.path}, {"title", f.title}, {"footer", f.footer},
                   {"width_px", f.width_px}, {"height_px", f.height_px},
                   {"panels", std::move(panels)}});
  }
  return json{{"figures", std::move(out)}};
}

class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { Close(); }
  int get() const { return fd_; }
  void Close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_;
};

struct PythonResult {
  int spawn_errno = 0;  // non-zero: the interpreter could not be started
  int status = 0;       // waitpid status
  std::string output;   // stdout and stderr together (the last MiB at most)
};

[[noreturn]] void FailSystem(const char* what) {
  core::Fail(core::ErrorKind::kIo, "cannot draw figures: {}: {}", what, std::strerror(errno));
}

// Runs `interpreter -c <pbac_plot.py> arg`, writes `input` to its stdin and collects its
// stdout and stderr (one stream: the script's output must never reach our stdout, which may be
// a --json document). The script travels as the -c argument (about 18 KB, far below Linux's
// 128 KB per-argument limit), so stdin stays free for the figures and no temp file is needed.
PythonResult RunPython(const std::string& interpreter, const std::string& arg,
                       const std::string& input) {
  // stdin is a socket rather than a pipe so that send(MSG_NOSIGNAL) reports a child that exits
  // early as EPIPE instead of killing this process with SIGPIPE.
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) FailSystem("socketpair");
  Fd in_parent(sv[0]), in_child(sv[1]);
  int pv[2];
  if (::pipe2(pv, O_CLOEXEC) != 0) FailSystem("pipe2");
  Fd out_parent(pv[0]), out_child(pv[1]);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, in_child.get(), 0);
  posix_spawn_file_actions_adddup2(&actions, out_child.get(), 1);
  posix_spawn_file_actions_adddup2(&actions, out_child.get(), 2);
  const char* script = reinterpret_cast<const char*>(embedded::pbac_plot_py);
  PBAC_CHECK(embedded::pbac_plot_py_size < 128 * 1024, "pbac_plot.py is {} bytes: too long for -c",
             embedded::pbac_plot_py_size);
  std::vector<char*> argv = {const_cast<char*>(interpreter.c_str()), const_cast<char*>("-c"),
                             const_cast<char*>(script), const_cast<char*>(arg.c_str()), nullptr};
  pid_t pid = -1;
  PythonResult result;
  // posix_spawnp: a bare "python3" is looked up on PATH, a path with a slash is used as is; an
  // exec failure (no such file, not executable) comes back as the return value.
  result.spawn_errno = ::posix_spawnp(&pid, interpreter.c_str(), &actions, nullptr, argv.data(),
                                      environ);
  posix_spawn_file_actions_destroy(&actions);
  if (result.spawn_errno != 0) return result;
  in_child.Close();
  out_child.Close();

  // Feed stdin and drain the output together: a child that writes much before reading
  // everything would otherwise block on a full pipe while we block on a full socket.
  size_t written = 0;
  if (input.empty()) in_parent.Close();
  char buf[4096];
  int poll_errno = 0;
  while (out_parent.get() >= 0) {
    pollfd fds[2];
    nfds_t n = 0;
    fds[n++] = {out_parent.get(), POLLIN, 0};
    if (in_parent.get() >= 0) fds[n++] = {in_parent.get(), POLLOUT, 0};
    if (::poll(fds, n, -1) < 0) {
      if (errno == EINTR) continue;
      // Closing both ends makes the child exit (EOF on stdin, EPIPE on output): reap it first.
      poll_errno = errno;
      break;
    }
    if (n == 2 && fds[1].revents != 0) {
      const size_t chunk = std::min<size_t>(input.size() - written, 1 << 16);
      const ssize_t w =
          ::send(in_parent.get(), input.data() + written, chunk, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (w >= 0) {
        written += static_cast<size_t>(w);
        if (written == input.size()) in_parent.Close();  // EOF: the script starts drawing
      } else if (errno != EAGAIN && errno != EINTR) {
        in_parent.Close();  // the child is gone or stopped reading; its status will say why
      }
    }
    if (fds[0].revents != 0) {
      const ssize_t r = ::read(out_parent.get(), buf, sizeof buf);
      if (r > 0) {
        result.output.append(buf, static_cast<size_t>(r));
        // Bounded, keeping the end: the last line is the one reported.
        if (result.output.size() > (1u << 20)) result.output.erase(0, result.output.size() / 2);
      } else if (r == 0 || errno != EINTR) {
        out_parent.Close();
      }
    }
  }
  in_parent.Close();
  out_parent.Close();
  while (::waitpid(pid, &result.status, 0) < 0) {
    if (errno != EINTR) FailSystem("waitpid");
  }
  if (poll_errno != 0) {
    errno = poll_errno;
    FailSystem("poll");
  }
  return result;
}

std::string LastLine(const std::string& text) {
  size_t end = text.find_last_not_of(" \t\r\n");
  if (end == std::string::npos) return "";
  const size_t start = text.rfind('\n', end);
  return text.substr(start == std::string::npos ? 0 : start + 1,
                     end + 1 - (start == std::string::npos ? 0 : start + 1));
}

[[noreturn]] void FailNoMatplotlib(const std::string& interpreter, const std::string& why) {
  core::Fail(core::ErrorKind::kIo,
             "cannot draw figures: matplotlib for {} not found{}; install Debian's "
             "python3-matplotlib (apt-get install python3-matplotlib) or set PBAC_PYTHON",
             interpreter, why);
}

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}

// The script said it wrote the figure; trust only a PNG of the requested size.
void CheckPng(const Figure& f) {
  static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  unsigned char head[24] = {};
  std::ifstream in(f.path, std::ios::binary);
  in.read(reinterpret_cast<char*>(head), sizeof head);
  if (!in || std::memcmp(head, kSignature, sizeof kSignature) != 0 ||
      std::memcmp(head + 12, "IHDR", 4) != 0) {
    core::Fail(core::ErrorKind::kIo, "cannot draw {}: the plot script wrote no PNG there", f.path);
  }
  const uint32_t w = BigEndian32(head + 16), h = BigEndian32(head + 20);
  if (w != static_cast<uint32_t>(f.width_px) || h != static_cast<uint32_t>(f.height_px)) {
    core::Fail(core::ErrorKind::kIo, "cannot draw {}: the PNG is {} x {} px, expected {} x {}",
               f.path, w, h, f.width_px, f.height_px);
  }
}

}  // namespace

std::string PythonInterpreter() {
  if (const char* env = std::getenv("PBAC_PYTHON"); env != nullptr && *env != '\0') return env;
  if (::access("/usr/bin/python3", X_OK) == 0) return "/usr/bin/python3";
  return "python3";
}

bool CanDrawFigures() {
  const PythonResult r = RunPython(PythonInterpreter(), "--check", "");
  return r.spawn_errno == 0 && WIFEXITED(r.status) && WEXITSTATUS(r.status) == 0;
}

void WriteFigures(const std::vector<Figure>& figures) {
  if (figures.empty()) return;
  // Labels are not checked for UTF-8 (they may come from file names and config values): an
  // invalid byte becomes U+FFFD instead of a json exception.
  const std::string input =
      FiguresJson(figures).dump(-1, ' ', false, json::error_handler_t::replace);
  const std::string interpreter = PythonInterpreter();
  const PythonResult r = RunPython(interpreter, "-", input);
  if (r.spawn_errno != 0) {
    FailNoMatplotlib(interpreter, fmt::format(" (cannot run {}: {})", interpreter,
                                              std::strerror(r.spawn_errno)));
  }
  if (WIFEXITED(r.status) && WEXITSTATUS(r.status) == kExitNoMatplotlib) {
    const std::string last = LastLine(r.output);  // "cannot import matplotlib: No module ..."
    FailNoMatplotlib(interpreter, last.empty() ? "" : " (" + last + ")");
  }
  if (!WIFEXITED(r.status) || WEXITSTATUS(r.status) != 0) {
    // The script's own failures end with one "cannot draw <path>: <reason>" line; anything else
    // (a crash, a killed process, a foreign interpreter) is reported with its last line.
    const std::string last = LastLine(r.output);
    if (last.rfind("cannot draw ", 0) == 0) throw core::Error(core::ErrorKind::kIo, last);
    const std::string how = WIFEXITED(r.status)
                                ? fmt::format("exited with status {}", WEXITSTATUS(r.status))
                                : fmt::format("was killed by signal {}", WTERMSIG(r.status));
    core::Fail(core::ErrorKind::kIo, "cannot draw {}{}: {} {}{}", figures[0].path,
               figures.size() > 1 ? fmt::format(" (and {} more)", figures.size() - 1) : "",
               interpreter, how, last.empty() ? "" : ": " + last);
  }
  for (const Figure& f : figures) CheckPng(f);
}

}  // namespace pbac::plot
