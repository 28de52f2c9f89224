#include "apps/pbac/eval_actions.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

#include <fmt/format.h>

#include "run/trained_run.h"
#include "core/error.h"

namespace pbac::app {
namespace {

namespace fs = std::filesystem;

bool IsDigit(char c) { return c >= '0' && c <= '9'; }

std::string_view Trim(std::string_view s) {
  const size_t begin = s.find_first_not_of(" \t");
  if (begin == std::string_view::npos) return {};
  return s.substr(begin, s.find_last_not_of(" \t") - begin + 1);
}

// Whether `s` is a decimal float: sign? (digits ('.' digits?)? | '.' digits) ([eE] sign? digits)?
bool IsDecimalFloat(std::string_view s) {
  size_t i = 0;
  const auto digits = [&] {
    const size_t start = i;
    while (i < s.size() && IsDigit(s[i])) ++i;
    return i > start;
  };
  if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
  const bool integer_part = digits();
  bool fraction_part = false;
  if (i < s.size() && s[i] == '.') {
    ++i;
    fraction_part = digits();
  }
  if (!integer_part && !fraction_part) return false;
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
    if (!digits()) return false;
  }
  return i == s.size();
}

// nan / inf / infinity, any case, with an optional sign: numbers, but not finite ones.
bool IsNonFiniteName(std::string_view s) {
  if (!s.empty() && (s[0] == '+' || s[0] == '-')) s.remove_prefix(1);
  std::string lower(s);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower == "nan" || lower == "inf" || lower == "infinity";
}

// The value of field `field` (1-based) of row `line`: a finite float, or a kUsage refusal.
float ParseValue(const fs::path& path, int64_t line, int field, std::string_view text,
                 int obs_dim) {
  const std::string_view token = Trim(text);
  const auto refuse = [&](std::string_view problem) {
    core::Fail(core::ErrorKind::kUsage,
               "{}: row {}: value {} '{}' {} (expected {} finite comma-separated numbers per row)",
               path.string(), line, field, token, problem, obs_dim);
  };
  if (IsNonFiniteName(token)) refuse("is not finite");
  if (!IsDecimalFloat(token)) refuse("is not a number");
  const std::string nul_terminated(token);
  const double value = std::strtod(nul_terminated.c_str(), nullptr);  // grammar checked above
  const float f = static_cast<float>(value);
  if (!std::isfinite(f)) refuse("is out of the float range");
  return f;
}

}  // namespace

ObservationRows ReadObservationsCsv(const fs::path& path, int obs_dim) {
  PBAC_CHECK(obs_dim >= 1, "obs_dim {}", obs_dim);
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    core::Fail(core::ErrorKind::kUsage, "{}: cannot read observations: it is a folder",
               path.string());
  }
  std::ifstream in(path);
  if (!in) {  // a path argument that is not there: a usage error, like --config and --checkpoint
    core::Fail(core::ErrorKind::kUsage, "{}: cannot read observations: {}", path.string(),
               std::strerror(errno));
  }
  ObservationRows obs{.rows = 0, .obs_dim = obs_dim, .values = {}};
  std::string line;
  int64_t line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    std::string_view row(line);
    if (!row.empty() && row.back() == '\r') row.remove_suffix(1);
    if (Trim(row).empty()) continue;
    int count = 1;
    for (char c : row) count += c == ',';
    if (count != obs_dim) {
      core::Fail(core::ErrorKind::kUsage,
                 "{}: row {} has {} value{}, expected obs_dim = {} comma-separated numbers",
                 path.string(), line_number, count, count == 1 ? "" : "s", obs_dim);
    }
    int field = 1;
    for (size_t begin = 0;; ++field) {
      const size_t end = row.find(',', begin);
      obs.values.push_back(ParseValue(path, line_number, field, row.substr(begin, end - begin),
                                      obs_dim));
      if (end == std::string_view::npos) break;
      begin = end + 1;
    }
    ++obs.rows;
  }
  if (in.bad()) {
    core::Fail(core::ErrorKind::kIo, "{}: cannot read observations: {}", path.string(),
               std::strerror(errno));
  }
  if (obs.rows == 0) {
    core::Fail(core::ErrorKind::kUsage,
               "{}: no observation rows (expected lines of {} comma-separated numbers)",
               path.string(), obs_dim);
  }
  return obs;
}

void WriteEvalActions(agents::Agent& agent, core::ThreadPool& pool, const ObservationRows& obs,
                      int max_batch, std::FILE* out) {
  const agents::ExportLayout layout = agent.Export();  // the agent's dims
  const int act_dim = layout.act_dim;
  PBAC_CHECK(max_batch >= 1 && obs.obs_dim == layout.obs_dim && act_dim >= 1,
             "batch {}, obs_dim {} for an agent of {}, act_dim {}", max_batch, obs.obs_dim,
             layout.obs_dim, act_dim);
  std::vector<float> actions(static_cast<size_t>(obs.rows) * act_dim);
  run::EvalActions(agent, pool, {obs.values.data(), obs.rows, obs.obs_dim}, max_batch,
                     {actions.data(), obs.rows, act_dim});
  std::string text;
  for (int64_t r = 0; r < obs.rows; ++r) {
    for (int j = 0; j < act_dim; ++j) {
      if (j > 0) text += ',';
      fmt::format_to(std::back_inserter(text), "{:.9g}", actions[size_t(r) * act_dim + j]);
    }
    text += '\n';
  }
  if (std::fwrite(text.data(), 1, text.size(), out) != text.size()) {
    core::Fail(core::ErrorKind::kIo, "cannot write the actions: {}", std::strerror(errno));
  }
  if (std::fflush(out) != 0) {
    core::Fail(core::ErrorKind::kIo, "cannot write the actions: {}", std::strerror(errno));
  }
}

int PrintEvalActions(agents::Agent& agent, core::ThreadPool& pool, const ObservationRows& obs,
                     int max_batch) {
  WriteEvalActions(agent, pool, obs, max_batch, stdout);
  return 0;
}

}  // namespace pbac::app
