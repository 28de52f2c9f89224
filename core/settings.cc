#include "core/settings.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <system_error>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include "core/strings.h"

namespace pbac::core {
namespace settings_internal {

enum class Kind { kInt, kDouble, kOptionalDouble, kBool, kString, kEnum };

struct Entry {
  std::string key;
  std::string section;  // "" for a top-level key
  std::string name;
  std::string help;
  Kind kind = Kind::kInt;

  // Exactly one target is set (or the enum accessors).
  std::int64_t* i64 = nullptr;
  int* i32 = nullptr;
  double* f64 = nullptr;
  std::optional<double>* opt = nullptr;
  bool* flag = nullptr;
  std::string* str = nullptr;
  std::function<void(std::int64_t)> enum_set;
  std::function<std::int64_t()> enum_get;

  std::vector<std::string> choices;        // enum names, or a string's allowed values
  std::vector<std::int64_t> enum_values;   // parallel to choices for enums

  // Bounds: integer keys use ilo/ihi (always inclusive), number keys dlo/dhi.
  bool has_lo = false;
  bool has_hi = false;
  bool lo_open = false;
  bool hi_open = false;
  std::int64_t ilo = 0;
  std::int64_t ihi = 0;
  double dlo = 0;
  double dhi = 0;

  std::string default_text;  // for HelpText, captured at registration
  SettingOrigin origin;
  // False in Settings::Mode::kCheckValues: the bound value is checked by RequireValidValues, not
  // taken as a default that must be valid.
  bool value_is_default = true;
};

}  // namespace settings_internal

namespace {

using settings_internal::Entry;
using settings_internal::Kind;
using Json = nlohmann::json;

// ---- small text helpers ------------------------------------------------------------------------

std::string Quote(std::string_view text) {
  return Json(std::string(text)).dump(-1, ' ', false, Json::error_handler_t::replace);
}

std::string Snake(std::string_view text) {
  std::string out(text);
  std::replace(out.begin(), out.end(), '-', '_');
  return out;
}

std::string Number(double v) { return fmt::format("{}", v); }

// A TOML float as a float: 1e6 prints as "1000000.0", not "1000000".
std::string FloatText(double v) {
  std::string text = Number(v);
  if (std::isfinite(v) && text.find_first_of(".eE") == std::string::npos) text += ".0";
  return text;
}

std::string Position(std::string_view file, const toml::source_position& pos) {
  return fmt::format("{}:{}:{}", file, pos.line, pos.column);
}

std::int64_t TypeMin(const Entry& e) {
  return e.i32 ? std::numeric_limits<int>::min() : std::numeric_limits<std::int64_t>::min();
}
std::int64_t TypeMax(const Entry& e) {
  return e.i32 ? std::numeric_limits<int>::max() : std::numeric_limits<std::int64_t>::max();
}

// " in [1, 4096]", " >= 1", " in (0, 1]", or "" without bounds.
std::string RangeText(const Entry& e) {
  const bool is_int = e.kind == Kind::kInt;
  const std::string lo = is_int ? fmt::format("{}", e.ilo) : Number(e.dlo);
  const std::string hi = is_int ? fmt::format("{}", e.ihi) : Number(e.dhi);
  if (e.has_lo && e.has_hi) {
    return fmt::format(" in {}{}, {}{}", e.lo_open ? '(' : '[', lo, hi, e.hi_open ? ')' : ']');
  }
  if (e.has_lo) return fmt::format(" {} {}", e.lo_open ? ">" : ">=", lo);
  if (e.has_hi) return fmt::format(" {} {}", e.hi_open ? "<" : "<=", hi);
  return "";
}

// What a value of this key must be, without its range: "an integer", "one of sac, pbac".
std::string ExpectedType(const Entry& e) {
  switch (e.kind) {
    case Kind::kInt: return "an integer";
    case Kind::kDouble: return "a number";
    case Kind::kOptionalDouble: return "a number or \"none\"";
    case Kind::kBool: return "a boolean";
    case Kind::kString:
      return e.choices.empty() ? "a string" : "one of " + JoinComma(e.choices);
    case Kind::kEnum: return "one of " + JoinComma(e.choices);
  }
  return "a value";
}

// With the range: "an integer in [1, 4096]", "a number in (0, 1] or \"none\"".
std::string Expected(const Entry& e) {
  switch (e.kind) {
    case Kind::kInt: return "an integer" + RangeText(e);
    case Kind::kDouble: return "a number" + RangeText(e);
    case Kind::kOptionalDouble: return "a number" + RangeText(e) + " or \"none\"";
    default: return ExpectedType(e);
  }
}

std::string_view TypeToken(const Entry& e) {
  switch (e.kind) {
    case Kind::kInt: return "INT";
    case Kind::kDouble: return "NUM";
    case Kind::kOptionalDouble: return "NUM|none";
    case Kind::kBool: return "";
    case Kind::kString: return e.choices.empty() ? "STR" : "NAME";
    case Kind::kEnum: return "NAME";
  }
  return "";
}

// The flag, help, default and range of one entry, as --help-keys and pbac train --help show them.
Settings::KeyHelp DescribeEntry(const Entry& e) {
  Settings::KeyHelp out;
  out.flag = e.kind == Kind::kBool ? "--[no-]" + e.key : fmt::format("--{} {}", e.key, TypeToken(e));
  out.help = e.help;
  out.default_text = e.default_text;
  if (e.kind == Kind::kOptionalDouble || e.kind == Kind::kInt || e.kind == Kind::kDouble) {
    const std::string range = RangeText(e);
    if (!range.empty()) out.range = range.substr(1);
  }
  return out;
}

// "a string \"256\"", "a float 1.5", "an array".
std::string DescribeNode(const toml::node& node) {
  if (auto* v = node.as_string()) return "a string " + Quote(v->get());
  if (auto* v = node.as_integer()) return fmt::format("an integer {}", v->get());
  if (auto* v = node.as_floating_point()) return "a float " + FloatText(v->get());
  if (auto* v = node.as_boolean()) return fmt::format("a boolean {}", v->get());
  if (node.is_array()) return "an array";
  if (node.is_table()) return "a table";
  if (node.is_date()) return "a date";
  if (node.is_time()) return "a time";
  if (node.is_date_time()) return "a date-time";
  return "a value";
}

// toml++ descriptions start with a capital ("Error while parsing ..."); ours continue a sentence.
std::string LowerFirst(std::string_view text) {
  std::string out(text);
  if (out.size() >= 2 && out[0] >= 'A' && out[0] <= 'Z' && out[1] >= 'a' && out[1] <= 'z') {
    out[0] = static_cast<char>(out[0] - 'A' + 'a');
  }
  return out;
}

// ---- strict number parsing for flags -----------------------------------------------------------

enum class Parse { kOk, kBad, kOutOfRange };

// Drops underscores that sit between two digits (1_000_000); any other underscore is an error.
bool StripDigitSeparators(std::string_view text, std::string* out) {
  out->clear();
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '_') {
      out->push_back(text[i]);
      continue;
    }
    const bool between = i > 0 && i + 1 < text.size() &&
                         std::isdigit(static_cast<unsigned char>(text[i - 1])) &&
                         std::isdigit(static_cast<unsigned char>(text[i + 1]));
    if (!between) return false;
  }
  return true;
}

// The whole text must be a decimal integer with an optional sign.
Parse ParseInt(std::string_view text, std::int64_t* out) {
  std::string clean;
  if (!StripDigitSeparators(text, &clean)) return Parse::kBad;
  std::string_view digits = clean;
  if (!digits.empty() && digits[0] == '+') digits.remove_prefix(1);
  if (digits.empty() || digits[0] == '+' || (digits[0] == '-' && digits.size() == 1)) {
    return Parse::kBad;
  }
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), *out);
  if (end != digits.data() + digits.size()) return Parse::kBad;
  if (ec == std::errc::result_out_of_range) return Parse::kOutOfRange;
  return ec == std::errc() ? Parse::kOk : Parse::kBad;
}

// The whole text must be a decimal floating-point number (1, 1.5, 1e-3, inf, nan).
Parse ParseDouble(std::string_view text, double* out) {
  std::string clean;
  if (!StripDigitSeparators(text, &clean)) return Parse::kBad;
  std::string_view digits = clean;
  if (!digits.empty() && digits[0] == '+') digits.remove_prefix(1);
  if (digits.empty() || digits[0] == '+') return Parse::kBad;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), *out,
                                         std::chars_format::general);
  if (end != digits.data() + digits.size()) return Parse::kBad;
  if (ec == std::errc::result_out_of_range) return Parse::kOutOfRange;
  return ec == std::errc() ? Parse::kOk : Parse::kBad;
}

std::optional<bool> ParseBool(std::string_view text) {
  std::string lower(text);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower == "true") return true;
  if (lower == "false") return false;
  return std::nullopt;
}

// ---- assigning checked values (write = false only validates) -----------------------------------

void AssignInt(Entry& e, std::int64_t v, const std::string& ctx, bool write) {
  if (v < TypeMin(e) || v > TypeMax(e)) {
    Fail(ErrorKind::kUsage, "{}: expected an integer in [{}, {}], got {}", ctx,
         e.has_lo ? e.ilo : TypeMin(e), e.has_hi ? e.ihi : TypeMax(e), v);
  }
  if ((e.has_lo && v < e.ilo) || (e.has_hi && v > e.ihi)) {
    Fail(ErrorKind::kUsage, "{}: expected {}, got {}", ctx, Expected(e), v);
  }
  if (!write) return;
  if (e.i32) {
    *e.i32 = static_cast<int>(v);
  } else {
    *e.i64 = v;
  }
}

bool InRange(const Entry& e, double v) {
  if (e.has_lo && (e.lo_open ? !(v > e.dlo) : !(v >= e.dlo))) return false;
  if (e.has_hi && (e.hi_open ? !(v < e.dhi) : !(v <= e.dhi))) return false;
  return true;
}

void AssignDouble(Entry& e, double v, std::string_view got, const std::string& ctx, bool write) {
  if (!std::isfinite(v)) {
    const bool bounded = e.has_lo || e.has_hi;
    Fail(ErrorKind::kUsage, "{}: expected {}, got {}", ctx,
         bounded ? Expected(e) : std::string("a finite number"), got);
  }
  if (!InRange(e, v)) Fail(ErrorKind::kUsage, "{}: expected {}, got {}", ctx, Expected(e), got);
  if (!write) return;
  if (e.opt) {
    *e.opt = v;
  } else {
    *e.f64 = v;
  }
}

void AssignBool(Entry& e, bool v, bool write) {
  if (write) *e.flag = v;
}

// A string for a string or enum key.
void AssignText(Entry& e, const std::string& v, const std::string& ctx, bool write) {
  if (e.kind == Kind::kOptionalDouble) {  // only "none" reaches here
    if (write) e.opt->reset();
    return;
  }
  if (e.choices.empty()) {
    if (write) *e.str = v;
    return;
  }
  const auto it = std::find(e.choices.begin(), e.choices.end(), v);
  if (it == e.choices.end()) {
    const std::string near = ClosestMatch(v, e.choices);
    Fail(ErrorKind::kUsage, "{}: expected one of {}, got {}{}", ctx, JoinComma(e.choices),
         Quote(v), near.empty() ? "" : fmt::format("; did you mean {}?", near));
  }
  if (!write) return;
  if (e.kind == Kind::kEnum) {
    e.enum_set(e.enum_values[static_cast<size_t>(it - e.choices.begin())]);
  } else {
    *e.str = v;
  }
}

std::string ValueText(const Entry& e) {
  switch (e.kind) {
    case Kind::kInt: return fmt::format("{}", e.i32 ? *e.i32 : *e.i64);
    case Kind::kDouble: return Number(*e.f64);
    case Kind::kOptionalDouble: return e.opt->has_value() ? Number(**e.opt) : "none";
    case Kind::kBool: return *e.flag ? "true" : "false";
    case Kind::kString: return Quote(*e.str);
    case Kind::kEnum: {
      const std::int64_t v = e.enum_get();
      for (size_t i = 0; i < e.choices.size(); ++i) {
        if (e.enum_values[i] == v) return e.choices[i];
      }
      return fmt::format("{}", v);
    }
  }
  return "";
}

Json ValueJson(const Entry& e) {
  switch (e.kind) {
    case Kind::kInt: return e.i32 ? Json(*e.i32) : Json(*e.i64);
    case Kind::kDouble: return Json(*e.f64);
    case Kind::kOptionalDouble: return e.opt->has_value() ? Json(**e.opt) : Json(nullptr);
    case Kind::kBool: return Json(*e.flag);
    case Kind::kString: return Json(*e.str);
    case Kind::kEnum: {
      const std::int64_t v = e.enum_get();
      for (size_t i = 0; i < e.choices.size(); ++i) {
        if (e.enum_values[i] == v) return Json(e.choices[i]);
      }
      return Json(v);  // set in code to a value without a name
    }
  }
  return Json();
}

bool ValidName(std::string_view text, bool allow_dash_dot) {
  if (text.empty()) return false;
  for (char c : text) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || (allow_dash_dot && (c == '-' || c == '.'));
    if (!ok) return false;
  }
  return true;
}

// Whether the bound value is inside the range and choices (finite for numbers).
bool ValueIsValid(const Entry& e) {
  switch (e.kind) {
    case Kind::kInt: {
      const std::int64_t v = e.i32 ? *e.i32 : *e.i64;
      return !(e.has_lo && v < e.ilo) && !(e.has_hi && v > e.ihi);
    }
    case Kind::kDouble: return std::isfinite(*e.f64) && InRange(e, *e.f64);
    case Kind::kOptionalDouble:
      return !e.opt->has_value() || (std::isfinite(**e.opt) && InRange(e, **e.opt));
    case Kind::kBool: return true;
    case Kind::kString:
      return e.choices.empty() ||
             std::find(e.choices.begin(), e.choices.end(), *e.str) != e.choices.end();
    case Kind::kEnum:
      return std::find(e.enum_values.begin(), e.enum_values.end(), e.enum_get()) !=
             e.enum_values.end();
  }
  return false;
}

void CheckDefaultInRange(const Entry& e) {
  if (!e.value_is_default) return;
  switch (e.kind) {
    case Kind::kInt: {
      const std::int64_t v = e.i32 ? *e.i32 : *e.i64;
      PBAC_CHECK(!(e.has_lo && v < e.ilo) && !(e.has_hi && v > e.ihi),
                 "setting {}: default {} is outside{}", e.key, v, RangeText(e));
      PBAC_CHECK(!e.has_lo || !e.has_hi || e.ilo <= e.ihi, "setting {}: empty range", e.key);
      break;
    }
    case Kind::kDouble:
      PBAC_CHECK(InRange(e, *e.f64), "setting {}: default {} is outside{}", e.key, *e.f64,
                 RangeText(e));
      break;
    case Kind::kOptionalDouble:
      PBAC_CHECK(!e.opt->has_value() || InRange(e, **e.opt),
                 "setting {}: default {} is outside{}", e.key, ValueText(e), RangeText(e));
      break;
    default: break;
  }
}

}  // namespace

// ---- range builders -----------------------------------------------------------------------------

IntSetting& IntSetting::Min(std::int64_t lo) {
  PBAC_CHECK(lo >= TypeMin(*entry_), "setting {}: bound {} does not fit the field", entry_->key,
             lo);
  entry_->has_lo = true;
  entry_->ilo = lo;
  CheckDefaultInRange(*entry_);
  return *this;
}

IntSetting& IntSetting::Max(std::int64_t hi) {
  PBAC_CHECK(hi <= TypeMax(*entry_), "setting {}: bound {} does not fit the field", entry_->key,
             hi);
  entry_->has_hi = true;
  entry_->ihi = hi;
  CheckDefaultInRange(*entry_);
  return *this;
}

IntSetting& IntSetting::Range(std::int64_t lo, std::int64_t hi) {
  PBAC_CHECK(lo <= hi, "setting {}: empty range [{}, {}]", entry_->key, lo, hi);
  Max(hi);
  return Min(lo);
}

namespace {
void SetLow(Entry& e, double lo, bool open) {
  PBAC_CHECK(std::isfinite(lo), "setting {}: bound must be finite", e.key);
  e.has_lo = true;
  e.dlo = lo;
  e.lo_open = open;
  PBAC_CHECK(!e.has_hi || e.dlo <= e.dhi, "setting {}: empty range", e.key);
  CheckDefaultInRange(e);
}
void SetHigh(Entry& e, double hi, bool open) {
  PBAC_CHECK(std::isfinite(hi), "setting {}: bound must be finite", e.key);
  e.has_hi = true;
  e.dhi = hi;
  e.hi_open = open;
  PBAC_CHECK(!e.has_lo || e.dlo <= e.dhi, "setting {}: empty range", e.key);
  CheckDefaultInRange(e);
}
}  // namespace

NumberSetting& NumberSetting::Min(double lo) {
  SetLow(*entry_, lo, false);
  return *this;
}
NumberSetting& NumberSetting::Above(double lo) {
  SetLow(*entry_, lo, true);
  return *this;
}
NumberSetting& NumberSetting::Max(double hi) {
  SetHigh(*entry_, hi, false);
  return *this;
}
NumberSetting& NumberSetting::Below(double hi) {
  SetHigh(*entry_, hi, true);
  return *this;
}
NumberSetting& NumberSetting::Range(double lo, double hi) {
  PBAC_CHECK(lo <= hi, "setting {}: empty range [{}, {}]", entry_->key, lo, hi);
  SetHigh(*entry_, hi, false);
  SetLow(*entry_, lo, false);
  return *this;
}

StringSetting& StringSetting::OneOf(std::vector<std::string> choices) {
  PBAC_CHECK(!choices.empty(), "setting {}: no choices", entry_->key);
  for (size_t i = 0; i < choices.size(); ++i) {
    PBAC_CHECK(std::find(choices.begin(), choices.begin() + static_cast<std::ptrdiff_t>(i),
                         choices[i]) == choices.begin() + static_cast<std::ptrdiff_t>(i),
               "setting {}: choice {} listed twice", entry_->key, choices[i]);
  }
  PBAC_CHECK(!entry_->value_is_default ||
                 std::find(choices.begin(), choices.end(), *entry_->str) != choices.end(),
             "setting {}: default {} is not one of {}", entry_->key, Quote(*entry_->str),
             JoinComma(choices));
  entry_->choices = std::move(choices);
  return *this;
}

// ---- registration ------------------------------------------------------------------------------

Settings::Settings() = default;
Settings::Settings(Mode mode) : mode_(mode) {}
Settings::~Settings() = default;
Settings::Settings(Settings&&) noexcept = default;
Settings& Settings::operator=(Settings&&) noexcept = default;

Entry& Settings::AddEntry(std::string key, std::string help) {
  const size_t dot = key.find('.');
  std::string section = dot == std::string::npos ? "" : key.substr(0, dot);
  std::string name = dot == std::string::npos ? key : key.substr(dot + 1);
  PBAC_CHECK(ValidName(name, false) && (dot == std::string::npos || ValidName(section, false)),
             "setting key {} must be name or section.name ([A-Za-z0-9_])", Quote(key));
  for (const auto& other : entries_) {
    PBAC_CHECK(other->key != key, "setting {} registered twice", key);
    PBAC_CHECK(other->section.empty() || other->section != key,
               "setting {} clashes with section {}", key, other->section);
    PBAC_CHECK(section.empty() || !other->section.empty() || other->key != section,
               "section {} clashes with setting {}", section, other->key);
  }
  auto entry = std::make_unique<Entry>();
  entry->key = std::move(key);
  entry->section = std::move(section);
  entry->name = std::move(name);
  entry->help = std::move(help);
  entry->value_is_default = mode_ == Mode::kRead;
  entries_.push_back(std::move(entry));
  return *entries_.back();
}

IntSetting Settings::AddInt(std::string key, std::int64_t* target, std::string help) {
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kInt;
  e.i64 = target;
  e.default_text = ValueText(e);
  return IntSetting(&e);
}

IntSetting Settings::AddInt(std::string key, int* target, std::string help) {
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kInt;
  e.i32 = target;
  e.default_text = ValueText(e);
  return IntSetting(&e);
}

NumberSetting Settings::AddDouble(std::string key, double* target, std::string help) {
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  PBAC_CHECK(mode_ == Mode::kCheckValues || std::isfinite(*target),
             "setting {}: default must be finite", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kDouble;
  e.f64 = target;
  e.default_text = ValueText(e);
  return NumberSetting(&e);
}

NumberSetting Settings::AddOptionalDouble(std::string key, std::optional<double>* target,
                                          std::string help) {
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  PBAC_CHECK(mode_ == Mode::kCheckValues || !target->has_value() || std::isfinite(**target),
             "setting {}: default must be finite", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kOptionalDouble;
  e.opt = target;
  e.default_text = ValueText(e);
  return NumberSetting(&e);
}

void Settings::AddBool(std::string key, bool* target, std::string help) {
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kBool;
  e.flag = target;
  e.default_text = ValueText(e);
}

StringSetting Settings::AddString(std::string key, std::string* target, std::string help) {
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kString;
  e.str = target;
  e.default_text = ValueText(e);
  return StringSetting(&e);
}

void Settings::AddEnumImpl(std::string key, std::vector<std::pair<std::string, std::int64_t>> names,
                           std::function<void(std::int64_t)> set,
                           std::function<std::int64_t()> get, std::string help) {
  PBAC_CHECK(!names.empty(), "setting {}: no enum names", key);
  Entry& e = AddEntry(std::move(key), std::move(help));
  e.kind = Kind::kEnum;
  for (auto& [name, value] : names) {
    PBAC_CHECK(std::find(e.choices.begin(), e.choices.end(), name) == e.choices.end(),
               "setting {}: name {} listed twice", e.key, name);
    e.choices.push_back(std::move(name));
    e.enum_values.push_back(value);
  }
  e.enum_set = std::move(set);
  e.enum_get = std::move(get);
  PBAC_CHECK(!e.value_is_default || ValueIsValid(e), "setting {}: default value {} has no name",
             e.key, e.enum_get());
  e.default_text = ValueText(e);
}

void Settings::AddAlias(std::string alias, std::string key) {
  PBAC_CHECK(ValidName(alias, true), "alias {} has characters other than [A-Za-z0-9_.-]",
             Quote(alias));
  bool found = false;
  for (const auto& e : entries_) {
    PBAC_CHECK(e->key != alias, "alias {} is also a setting", alias);
    found = found || e->key == key;
  }
  PBAC_CHECK(found, "alias {} names unknown setting {}", alias, key);
  for (const auto& [other, target] : aliases_) {
    PBAC_CHECK(other != alias, "alias {} registered twice", alias);
  }
  aliases_.emplace_back(std::move(alias), std::move(key));
}

// ---- typed access by key -------------------------------------------------------------------------

Entry* Settings::FindEntry(std::string_view key) const {
  for (const auto& e : entries_) {
    if (e->key == key) return e.get();
  }
  return nullptr;
}

bool Settings::Has(std::string_view key) const { return FindEntry(key) != nullptr; }

void Settings::SetInt(std::string_view key, std::int64_t value, std::string_view where) {
  Entry* e = FindEntry(key);
  PBAC_CHECK(e != nullptr && e->kind == Kind::kInt, "SetInt: no integer setting {}", key);
  AssignInt(*e, value, e->key, /*write=*/true);
  e->origin = {SettingSource::kFlag, std::string(where)};
}

std::int64_t Settings::GetInt(std::string_view key) const {
  const Entry* e = FindEntry(key);
  PBAC_CHECK(e != nullptr && e->kind == Kind::kInt, "GetInt: no integer setting {}", key);
  return e->i32 ? *e->i32 : *e->i64;
}

// ---- checking values set in code ----------------------------------------------------------------

void Settings::RequireValidValues() const {
  for (const auto& e : entries_) {
    if (ValueIsValid(*e)) continue;
    const bool unbounded_number =
        (e->kind == Kind::kDouble || e->kind == Kind::kOptionalDouble) && !e->has_lo && !e->has_hi;
    Fail(ErrorKind::kUsage, "{} = {}: expected {}", e->key, ValueText(*e),
         unbounded_number ? std::string("a finite number") : Expected(*e));
  }
}

// ---- lookups and suggestions -------------------------------------------------------------------

namespace {

struct Candidate {
  std::string match;    // compared with the unknown word (snake_case)
  std::string display;  // what the suggestion shows
};

// The nearest candidate to `word`; then, if none is close, a key whose last part is close to the
// word's last part (`gamma` at top level -> training.gamma). "" when nothing is close.
std::string Suggest(std::string_view word, const std::vector<Candidate>& candidates,
                    const std::vector<Candidate>& by_name) {
  auto nearest = [](std::string_view w, const std::vector<Candidate>& list) -> std::string {
    std::vector<std::string> matches;
    matches.reserve(list.size());
    for (const auto& c : list) matches.push_back(c.match);
    const std::string best = ClosestMatch(w, matches);
    if (best.empty()) return "";
    const auto it = std::find(matches.begin(), matches.end(), best);
    return list[static_cast<size_t>(it - matches.begin())].display;
  };
  const std::string snake = Snake(word);
  std::string best = nearest(snake, candidates);
  if (best.empty()) {
    const size_t dot = snake.rfind('.');
    best = nearest(dot == std::string::npos ? snake : snake.substr(dot + 1), by_name);
  }
  return best;
}

}  // namespace

std::string Settings::UnknownKeyNote(std::string_view key) const {
  const std::string note = unknown_key_note_ ? unknown_key_note_(key) : std::string();
  return note.empty() ? note : "; " + note;
}

// ---- TOML ---------------------------------------------------------------------------------------

struct TomlSource::Parsed {
  toml::table root;
  std::string source_name;
};

TomlSource::TomlSource(std::shared_ptr<const Parsed> parsed) : parsed_(std::move(parsed)) {}
TomlSource::~TomlSource() = default;
TomlSource::TomlSource(const TomlSource&) = default;
TomlSource& TomlSource::operator=(const TomlSource&) = default;

TomlSource TomlSource::ReadFile(const std::string& path) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"),
                                                       &std::fclose);
  if (!file) {
    Fail(ErrorKind::kUsage, "cannot read config file {}: {}", path,
         std::generic_category().message(errno));
  }
  std::string text;
  char buffer[1 << 16];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof(buffer), file.get())) > 0) text.append(buffer, n);
  if (std::ferror(file.get())) {
    Fail(ErrorKind::kUsage, "cannot read config file {}: {}", path,
         std::generic_category().message(errno));
  }
  return Parse(text, path);
}

TomlSource TomlSource::Parse(std::string_view text, std::string_view source_name) {
  auto parsed = std::make_shared<Parsed>();
  parsed->source_name = std::string(source_name);
  try {
    parsed->root = toml::parse(text, source_name);
  } catch (const toml::parse_error& e) {
    Fail(ErrorKind::kUsage, "invalid TOML in {}: {}", Position(source_name, e.source().begin),
         LowerFirst(e.description()));
  }
  return TomlSource(std::move(parsed));
}

void Settings::LoadTomlFile(const std::string& path) { LoadToml(TomlSource::ReadFile(path)); }

void Settings::LoadTomlString(std::string_view text, std::string_view source_name) {
  LoadToml(TomlSource::Parse(text, source_name));
}

namespace {

// One key of a TOML document, as LoadToml acts on it.
enum class TomlWhat { kValue, kUnknown, kNotTable };
struct TomlItem {
  toml::source_position pos;  // of the key
  TomlWhat what;
  std::string full;           // section.key
  Entry* entry;               // kValue only
  const toml::node* node;
};

// Every key of `root` (top-level keys and those of its tables), sorted by position in the file
// so that the first problem in the file is the one reported (toml++ iterates tables in key
// order). find_key(key) -> Entry* or nullptr; is_section(name): a registered section.
template <typename FindKey, typename IsSection>
std::vector<TomlItem> CollectTomlItems(const toml::table& root, FindKey&& find_key,
                                       IsSection&& is_section) {
  std::vector<TomlItem> items;
  // The keys of a table under a plain key: `key.sub = 1` or `[key.sub]` are unknown.
  auto add_nested_unknown = [&](const toml::table& table, const std::string& prefix) {
    for (const auto& [sub_key, sub_node] : table) {
      items.push_back({sub_key.source().begin, TomlWhat::kUnknown,
                       prefix + "." + std::string(sub_key.str()), nullptr, &sub_node});
    }
  };
  for (const auto& [key, node] : root) {
    const std::string name(key.str());
    const toml::table* table = node.as_table();
    if (Entry* e = find_key(name)) {
      // An inline table (`key = { ... }`) is a value of the wrong type.
      if (table && !table->is_inline() && !table->empty()) {
        add_nested_unknown(*table, name);
      } else {
        items.push_back({key.source().begin, TomlWhat::kValue, name, e, &node});
      }
    } else if (table) {
      if (table->empty() && !is_section(name)) {
        items.push_back({key.source().begin, TomlWhat::kUnknown, name, nullptr, &node});
      }
      for (const auto& [sub_key, sub_node] : *table) {
        std::string full = name + "." + std::string(sub_key.str());
        Entry* sub = find_key(full);
        const toml::table* sub_table = sub_node.as_table();
        if (sub && sub_table && !sub_table->is_inline() && !sub_table->empty()) {
          add_nested_unknown(*sub_table, full);
          continue;
        }
        items.push_back({sub_key.source().begin, sub ? TomlWhat::kValue : TomlWhat::kUnknown,
                         std::move(full), sub, &sub_node});
      }
    } else {
      items.push_back({key.source().begin,
                       is_section(name) ? TomlWhat::kNotTable : TomlWhat::kUnknown, name,
                       nullptr, &node});
    }
  }
  std::stable_sort(items.begin(), items.end(), [](const TomlItem& a, const TomlItem& b) {
    return a.pos.line != b.pos.line ? a.pos.line < b.pos.line : a.pos.column < b.pos.column;
  });
  return items;
}

// A TOML value checked against entry `e`'s type and range, then assigned when `write`; every
// failure is core::Error(kUsage) naming `ctx` (key and position).
void AssignTomlValue(Entry& e, const toml::node& node, const std::string& ctx, bool write) {
  auto type_error = [&] {
    Fail(ErrorKind::kUsage, "{}: expected {}, got {}", ctx, ExpectedType(e), DescribeNode(node));
  };
  switch (e.kind) {
    case Kind::kInt:
      if (auto* v = node.as_integer()) return AssignInt(e, v->get(), ctx, write);
      return type_error();
    case Kind::kDouble:
    case Kind::kOptionalDouble:
      if (auto* i = node.as_integer()) {
        return AssignDouble(e, static_cast<double>(i->get()), fmt::format("{}", i->get()), ctx,
                            write);
      }
      if (auto* f = node.as_floating_point()) {
        return AssignDouble(e, f->get(), Number(f->get()), ctx, write);
      }
      if (auto* s = node.as_string(); s && e.kind == Kind::kOptionalDouble && s->get() == "none") {
        return AssignText(e, s->get(), ctx, write);
      }
      return type_error();
    case Kind::kBool:
      if (auto* v = node.as_boolean()) return AssignBool(e, v->get(), write);
      return type_error();
    case Kind::kString:
    case Kind::kEnum:
      if (auto* v = node.as_string()) return AssignText(e, v->get(), ctx, write);
      return type_error();
  }
}

}  // namespace

void Settings::FailUnknownKey(const std::string& key, const std::string& where) const {
  std::vector<Candidate> candidates;
  std::vector<Candidate> by_name;
  for (const auto& e : entries_) {
    candidates.push_back({e->key, e->key});
    if (!e->section.empty()) candidates.push_back({e->section, e->section});
    by_name.push_back({e->name, e->key});
  }
  for (const auto& [alias, target] : aliases_) candidates.push_back({Snake(alias), target});
  const std::string near = Suggest(key, candidates, by_name);
  Fail(ErrorKind::kUsage, "unknown key {} in {}{}{}", key, where,
       near.empty() ? "" : fmt::format("; did you mean {}?", near), UnknownKeyNote(key));
}

void Settings::LoadToml(const TomlSource& source) {
  const std::string_view source_name = source.parsed_->source_name;
  const std::vector<TomlItem> items = CollectTomlItems(
      source.parsed_->root, [this](std::string_view key) { return FindEntry(key); },
      [this](std::string_view name) {
        return std::any_of(entries_.begin(), entries_.end(),
                           [&](const auto& e) { return !e->section.empty() && e->section == name; });
      });
  // Two passes: check everything, then write, so a file with an error changes nothing.
  for (const bool apply : {false, true}) {
    for (const TomlItem& item : items) {
      const toml::source_position at = item.node->source().begin;
      if (item.what == TomlWhat::kUnknown) {
        if (ignore_unknown_) continue;
        FailUnknownKey(item.full, Position(source_name, item.pos));
      }
      if (item.what == TomlWhat::kNotTable) {
        Fail(ErrorKind::kUsage, "{} in {}: expected a section (table [{}]), got {}", item.full,
             Position(source_name, at), item.full, DescribeNode(*item.node));
      }
      Entry& e = *item.entry;
      const bool write = apply && e.origin.source != SettingSource::kFlag;  // flags win over files
      AssignTomlValue(e, *item.node, fmt::format("{} in {}", e.key, Position(source_name, at)),
                      write);
      if (write) e.origin = {SettingSource::kFile, Position(source_name, item.pos)};
    }
  }
}

// ---- a resolved configuration as JSON ------------------------------------------------------------

namespace {

// "a string \"256\"", "a float 1.5", "null".
std::string DescribeJson(const Json& value) {
  switch (value.type()) {
    case Json::value_t::string: return "a string " + value.dump();
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned: return "an integer " + value.dump();
    case Json::value_t::number_float: return "a float " + value.dump();
    case Json::value_t::boolean: return "a boolean " + value.dump();
    case Json::value_t::null: return "null";
    case Json::value_t::array: return "an array";
    case Json::value_t::object: return "an object";
    default: return "a value";
  }
}

}  // namespace

void Settings::LoadJson(const nlohmann::json& config, std::string_view source_name) {
  if (!config.is_object()) {
    Fail(ErrorKind::kUsage, "{}: expected an object of sections, got {}", source_name,
         DescribeJson(config));
  }
  struct Item {
    std::string key;
    const Json* value;
  };
  std::vector<Item> items;
  for (const auto& [name, node] : config.items()) {
    if (!node.is_object() || FindEntry(name) != nullptr) {
      items.push_back({name, &node});
      continue;
    }
    for (const auto& [sub, value] : node.items()) items.push_back({name + "." + sub, &value});
  }
  // Two passes: check everything, then write, so a configuration with an error changes nothing.
  for (const bool write : {false, true}) {
    for (const Item& item : items) {
      Entry* e = FindEntry(item.key);
      if (e == nullptr) {
        if (ignore_unknown_) continue;
        Fail(ErrorKind::kUsage, "unknown key {} in {}{}", item.key, source_name,
             UnknownKeyNote(item.key));
      }
      const Json& v = *item.value;
      const std::string ctx = fmt::format("{} in {}", item.key, source_name);
      const auto type_error = [&] {
        Fail(ErrorKind::kUsage, "{}: expected {}, got {}", ctx, Expected(*e), DescribeJson(v));
      };
      switch (e->kind) {
        case Kind::kInt:
          if (v.is_number_integer() && !(v.is_number_unsigned() &&
                                         v.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))) {
            AssignInt(*e, v.get<std::int64_t>(), ctx, write);
          } else {
            type_error();
          }
          break;
        case Kind::kDouble:
        case Kind::kOptionalDouble:
          if (v.is_number()) {
            AssignDouble(*e, v.get<double>(), v.dump(), ctx, write);
          } else if (v.is_null() && e->kind == Kind::kOptionalDouble) {
            if (write) e->opt->reset();
          } else {
            type_error();
          }
          break;
        case Kind::kBool:
          if (!v.is_boolean()) type_error();
          AssignBool(*e, v.get<bool>(), write);
          break;
        case Kind::kString:
        case Kind::kEnum:
          if (!v.is_string()) type_error();
          AssignText(*e, v.get<std::string>(), ctx, write);
          break;
      }
      if (write) e->origin = {SettingSource::kFile, std::string(source_name)};
    }
  }
}

// ---- flags --------------------------------------------------------------------------------------

namespace {

// A flag's value text parsed and checked for entry `e` (not a boolean), then assigned when
// `apply`; every failure is core::Error(kUsage) naming the flag as typed.
void AssignFlagValue(Entry& e, const std::string& flag, const std::string& value, bool apply) {
  switch (e.kind) {
    case Kind::kInt: {
      std::int64_t v = 0;
      const Parse status = ParseInt(value, &v);
      if (status == Parse::kOutOfRange) {
        Fail(ErrorKind::kUsage, "{}: expected an integer in [{}, {}], got {}", flag,
             e.has_lo ? e.ilo : TypeMin(e), e.has_hi ? e.ihi : TypeMax(e), value);
      }
      if (status == Parse::kBad) {
        Fail(ErrorKind::kUsage, "{}: expected {}, got {}", flag, Expected(e), Quote(value));
      }
      AssignInt(e, v, flag, apply);
      return;
    }
    case Kind::kDouble:
    case Kind::kOptionalDouble: {
      if (e.kind == Kind::kOptionalDouble && value == "none") {
        AssignText(e, value, flag, apply);
        return;
      }
      double v = 0;
      const Parse status = ParseDouble(value, &v);
      if (status == Parse::kOutOfRange) {
        Fail(ErrorKind::kUsage, "{}: expected {}, got {} (not representable as a double)", flag,
             Expected(e), value);
      }
      if (status == Parse::kBad) {
        Fail(ErrorKind::kUsage, "{}: expected {}, got {}", flag, Expected(e), Quote(value));
      }
      AssignDouble(e, v, value, flag, apply);
      return;
    }
    case Kind::kString:
    case Kind::kEnum: AssignText(e, value, flag, apply); return;
    case Kind::kBool: return;  // ApplyFlags handles booleans itself
  }
}

}  // namespace

Entry* Settings::FindFlagEntry(std::string_view name) const {
  // Exact key, exact alias, then the same with '-' and '_' taken as equal.
  if (Entry* e = FindEntry(name)) return e;
  for (const auto& [alias, key] : aliases_) {
    if (alias == name) return FindEntry(key);
  }
  const std::string snake = Snake(name);
  if (Entry* e = FindEntry(snake)) return e;
  for (const auto& [alias, key] : aliases_) {
    if (Snake(alias) == snake) return FindEntry(key);
  }
  return nullptr;
}

Entry* Settings::FindNegatedFlagEntry(std::string_view name, const std::string& flag) const {
  // --no-key, --no-section.key, --section.no-key
  std::string positive;
  const size_t dot = name.find('.');
  const std::string_view last = dot == std::string_view::npos ? name : name.substr(dot + 1);
  if (name.starts_with("no-") || name.starts_with("no_")) {
    positive = name.substr(3);
  } else if (dot != std::string_view::npos && (last.starts_with("no-") || last.starts_with("no_"))) {
    positive = std::string(name.substr(0, dot + 1)) + std::string(last.substr(3));
  }
  if (positive.empty()) return nullptr;
  Entry* p = FindFlagEntry(positive);
  if (p != nullptr && p->kind != Kind::kBool) {
    Fail(ErrorKind::kUsage, "unknown flag {}; {} is not a boolean (expected {})", flag, p->key,
         Expected(*p));
  }
  return p;
}

void Settings::FailUnknownFlag(std::string_view name, const std::string& flag) const {
  std::vector<Candidate> candidates;
  std::vector<Candidate> by_name;
  for (const auto& entry : entries_) {
    candidates.push_back({entry->key, "--" + entry->key});
    by_name.push_back({entry->name, "--" + entry->key});
  }
  for (const auto& [alias, key] : aliases_) candidates.push_back({Snake(alias), "--" + alias});
  const std::string near = Suggest(name, candidates, by_name);
  Fail(ErrorKind::kUsage, "unknown flag {}{}{}", flag,
       near.empty() ? "" : fmt::format("; did you mean {}?", near), UnknownKeyNote(Snake(name)));
}

void Settings::ApplyFlags(std::span<const std::string> args) {
  // Two passes: check everything, then write, so a command line with an error changes nothing.
  for (const bool apply : {false, true}) {
    std::vector<std::pair<const Entry*, std::string>> seen;  // (entry, flag as typed)
    std::optional<std::string> previous_bool_flag;  // a bare boolean flag just before this arg
    for (size_t i = 0; i < args.size(); ++i) {
      const std::string& arg = args[i];
      if (arg.size() < 3 || arg.compare(0, 2, "--") != 0 || arg[2] == '=') {
        if (previous_bool_flag && ParseBool(arg)) {
          Fail(ErrorKind::kUsage, "unexpected argument {} after {}; write {}={}", Quote(arg),
               *previous_bool_flag, *previous_bool_flag, arg);
        }
        Fail(ErrorKind::kUsage, "unexpected argument {}; settings are given as --section.key value",
             Quote(arg));
      }
      previous_bool_flag.reset();
      const size_t eq = arg.find('=');
      const std::string flag = arg.substr(0, eq);  // "--training.gamma"
      const std::string name = flag.substr(2);
      std::optional<std::string> inline_value;
      if (eq != std::string::npos) inline_value = arg.substr(eq + 1);

      Entry* e = FindFlagEntry(name);
      const bool negated = e == nullptr && (e = FindNegatedFlagEntry(name, flag)) != nullptr;
      if (!e && ignore_unknown_) {
        if (!inline_value && i + 1 < args.size() && args[i + 1].rfind("--", 0) != 0) ++i;
        continue;
      }
      if (!e) FailUnknownFlag(name, flag);

      for (const auto& [other, typed] : seen) {
        if (other != e) continue;
        if (typed == flag) Fail(ErrorKind::kUsage, "flag {} is given twice", flag);
        Fail(ErrorKind::kUsage, "flag --{} is given twice (as {} and {})", e->key, typed, flag);
      }
      seen.emplace_back(e, flag);

      if (e->kind == Kind::kBool) {
        bool value = !negated;
        if (inline_value) {
          if (negated)
            Fail(ErrorKind::kUsage, "flag {} takes no value, got {}", flag, Quote(*inline_value));
          const std::optional<bool> parsed = ParseBool(*inline_value);
          if (!parsed) {
            Fail(ErrorKind::kUsage, "{}: expected true or false, got {}", flag,
                 Quote(*inline_value));
          }
          value = *parsed;
        } else {
          previous_bool_flag = flag;
        }
        AssignBool(*e, value, apply);
      } else if (inline_value) {
        AssignFlagValue(*e, flag, *inline_value, apply);
      } else if (i + 1 < args.size() && args[i + 1].rfind("--", 0) != 0) {
        AssignFlagValue(*e, flag, args[++i], apply);
      } else {
        Fail(ErrorKind::kUsage, "flag {} is missing its value; expected {}", flag, Expected(*e));
      }
      if (apply) e->origin = {SettingSource::kFlag, flag};
    }
  }
}

// ---- results ------------------------------------------------------------------------------------

nlohmann::json Settings::ToJson() const {
  Json out = Json::object();
  for (const auto& e : entries_) {
    if (e->section.empty()) {
      out[e->name] = ValueJson(*e);
    } else {
      out[e->section][e->name] = ValueJson(*e);
    }
  }
  return out;
}

nlohmann::json Settings::SourcesJson() const {
  Json out = Json::object();
  for (const auto& e : entries_) {
    if (e->origin.source == SettingSource::kDefault) continue;
    out[e->key] = {{"source", e->origin.source == SettingSource::kFile ? "file" : "flag"},
                   {"where", e->origin.where}};
  }
  return out;
}

SettingOrigin Settings::Origin(std::string_view key) const {
  for (const auto& e : entries_) {
    if (e->key == key) return e->origin;
  }
  PBAC_CHECK(false, "no setting {}", key);
  return {};
}

std::vector<std::string> Settings::Keys() const {
  std::vector<std::string> keys;
  keys.reserve(entries_.size());
  for (const auto& e : entries_) keys.push_back(e->key);
  return keys;
}

Settings::KeyHelp Settings::DescribeKey(std::string_view key) const {
  for (const auto& e : entries_) {
    if (e->key == key) return DescribeEntry(*e);
  }
  PBAC_CHECK(false, "no setting {}", key);
  return {};
}

std::string Settings::HelpText() const {
  // Sections in order of first registration; top-level keys first.
  std::vector<std::string> sections = {""};
  for (const auto& e : entries_) {
    if (std::find(sections.begin(), sections.end(), e->section) == sections.end()) {
      sections.push_back(e->section);
    }
  }
  struct Row {
    std::string left;
    std::string right;
  };
  std::vector<std::pair<std::string, std::vector<Row>>> groups;
  size_t width = 0;
  for (const auto& section : sections) {
    std::vector<Row> rows;
    for (const auto& e : entries_) {
      if (e->section != section) continue;
      const KeyHelp described = DescribeEntry(*e);
      Row row;
      row.left = described.flag;
      std::vector<std::string> details = {"default " + described.default_text};
      if ((e->kind == Kind::kString || e->kind == Kind::kEnum) && !e->choices.empty()) {
        details.push_back("one of " + JoinComma(e->choices));
      }
      if (!described.range.empty()) details.push_back(described.range);
      std::vector<std::string> alias_flags;
      for (const auto& [alias, key] : aliases_) {
        if (key == e->key) alias_flags.push_back("--" + alias);
      }
      if (!alias_flags.empty()) details.push_back("alias " + JoinComma(alias_flags));
      row.right = described.help;
      row.right += (row.right.empty() ? "(" : " (");
      for (size_t i = 0; i < details.size(); ++i) row.right += (i ? "; " : "") + details[i];
      row.right += ")";
      width = std::max(width, row.left.size());
      rows.push_back(std::move(row));
    }
    if (!rows.empty()) groups.emplace_back(section, std::move(rows));
  }
  width = std::min<size_t>(width, 40);
  std::string out =
      "Settings: in a TOML file as [section] then key = value, or as flags --section.key VALUE\n";
  for (const auto& [section, rows] : groups) {
    if (!section.empty()) out += fmt::format("\n[{}]\n", section);
    for (const auto& row : rows) {
      if (row.left.size() > width) {
        out += fmt::format("  {}\n  {:{}}  {}\n", row.left, "", width, row.right);
      } else {
        out += fmt::format("  {:{}}  {}\n", row.left, width, row.right);
      }
    }
  }
  return out;
}

}  // namespace pbac::core
