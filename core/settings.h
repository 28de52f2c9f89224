// Settings: strict binding of config keys (TOML file, command-line flags) to plain config structs.
//
//   TrainingConfig training;  SystemConfig system;
//   core::Settings settings;
//   settings.AddInt("training.batch_size", &training.batch_size, "minibatch size").Range(1, 4096);
//   settings.AddDouble("training.tau", &training.tau, "Polyak factor").Above(0).Max(1);
//   settings.AddInt("system.seed", &system.seed, "master seed").Min(0);
//   settings.AddAlias("seed", "system.seed");            // CleanRL's --seed
//   settings.LoadTomlFile("run.toml");                     // defaults < file
//   settings.ApplyFlags(args);                             // file < flags
//   WriteJson(run_dir / "config.json", settings.ToJson());
//
// Keys are `name` or `section.name` (ObjectRL's sections: env, training, system, logging, model).
// The struct field holds the default; a value is range-checked when it is set, so every error
// points at the file position or the flag that caused it. All problems with user input throw
// core::Error(kUsage) with one line naming the key, where it was set, what was expected and what
// was found ("unknown key training.gama in run.toml:3:1; did you mean training.gamma?",
// "training.batch_size in run.toml:2:14: expected an integer, got a string \"256\"",
// "--training.tau: expected a number in (0, 1], got 0"). Misuse of the registration API (bad key
// names, duplicate keys, a default outside its own range) is a bug: PBAC_CHECK, kInternal.
//
// TOML: one level of sections; deeper tables are unknown keys. An integer is accepted for a
// number key; a float is never accepted for an integer key. Non-finite numbers are refused.
// Flags: `--key value`, `--key=value`, aliases (kebab-case, e.g. --env-id), and `-`/`_` are
// interchangeable in key names (`--training.batch-size`). Booleans: `--key`, `--no-key` (also
// `--section.no-key`), `--key=true|false`. Optional numbers take `none` (TOML: "none") to unset.
// A key given twice on one command line is an error. Flags win over files whatever the call
// order; of several files, the later one wins. Each Load/Apply call is all-or-nothing: on an error
// no field is changed.
//
// The Settings object holds pointers to the bound fields: they must outlive it. Not thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "core/error.h"

namespace pbac::core {

// Where a setting's current value came from.
enum class SettingSource { kDefault, kFile, kFlag };

struct SettingOrigin {
  SettingSource source = SettingSource::kDefault;
  std::string where;  // "run.toml:3:1" for a file, the flag as typed ("--seed") for a flag
};

namespace settings_internal {
struct Entry;
}  // namespace settings_internal

// Range builders returned by the Add* calls. Bounds are checked against the current default
// (a default outside its own range is a bug). Each handle is valid while its Settings lives.
class IntSetting {
 public:
  IntSetting& Min(std::int64_t lo);                     // >= lo
  IntSetting& Max(std::int64_t hi);                     // <= hi
  IntSetting& Range(std::int64_t lo, std::int64_t hi);  // [lo, hi]

 private:
  friend class Settings;
  explicit IntSetting(settings_internal::Entry* entry) : entry_(entry) {}
  settings_internal::Entry* entry_;
};

// For double and optional<double> keys.
class NumberSetting {
 public:
  NumberSetting& Min(double lo);    // >= lo
  NumberSetting& Above(double lo);  // > lo
  NumberSetting& Max(double hi);    // <= hi
  NumberSetting& Below(double hi);  // < hi
  NumberSetting& Range(double lo, double hi);  // [lo, hi]

 private:
  friend class Settings;
  explicit NumberSetting(settings_internal::Entry* entry) : entry_(entry) {}
  settings_internal::Entry* entry_;
};

class StringSetting {
 public:
  // Restricts the value to these names (C5: the error lists them and suggests the nearest).
  StringSetting& OneOf(std::vector<std::string> choices);

 private:
  friend class Settings;
  explicit StringSetting(settings_internal::Entry* entry) : entry_(entry) {}
  settings_internal::Entry* entry_;
};

// A TOML file (or text) read and parsed once, to be applied to several Settings (pbac train
// reads model.name from it before it knows which model.* keys exist, then every key). Copies
// share the parsed document.
class TomlSource {
 public:
  // Unreadable file or malformed TOML: core::Error(kUsage) naming the file (and position).
  static TomlSource ReadFile(const std::string& path);
  // `source_name` stands in for the path in messages.
  static TomlSource Parse(std::string_view text, std::string_view source_name);
  ~TomlSource();
  TomlSource(const TomlSource&);
  TomlSource& operator=(const TomlSource&);

 private:
  friend class Settings;
  struct Parsed;
  explicit TomlSource(std::shared_ptr<const Parsed> parsed);
  std::shared_ptr<const Parsed> parsed_;
};

class Settings {
 public:
  // kRead binds fields to read values into them (files, flags). kCheckValues binds fields only to
  // check their current values (RequireValidValues, RequireRegisteredRanges): registration takes
  // each field's value as it is, where kRead PBAC_CHECKs that a default is inside its own range.
  enum class Mode { kRead, kCheckValues };

  Settings();
  explicit Settings(Mode mode);
  ~Settings();
  Settings(Settings&&) noexcept;
  Settings& operator=(Settings&&) noexcept;
  Settings(const Settings&) = delete;
  Settings& operator=(const Settings&) = delete;

  // ---- registration (the target's current value is the default) ------------------------------
  IntSetting AddInt(std::string key, std::int64_t* target, std::string help);
  IntSetting AddInt(std::string key, int* target, std::string help);
  NumberSetting AddDouble(std::string key, double* target, std::string help);
  NumberSetting AddOptionalDouble(std::string key, std::optional<double>* target,
                                  std::string help);
  void AddBool(std::string key, bool* target, std::string help);
  StringSetting AddString(std::string key, std::string* target, std::string help);
  // One of a fixed set of names, each mapped to a value of E (an enum or an integer type).
  template <typename E>
  void AddEnum(std::string key, E* target, std::vector<std::pair<std::string, E>> names,
               std::string help);
  // A second flag name for `key` (CleanRL's kebab-case flags: "env-id", "seed",
  // "total-timesteps", "num-envs"). Aliases are for flags only, not for TOML files.
  void AddAlias(std::string alias, std::string key);

  // Lenient reading, for a first pass that only needs a few keys (pbac train reads model.name
  // before it knows which model.* keys exist): unknown keys in files and flags are skipped (an
  // unknown flag without `=` also skips the next argument unless it starts with "--"). Errors
  // in the registered keys are still errors.
  void IgnoreUnknownKeys() { ignore_unknown_ = true; }
  // Appends note(key) (when not empty) to the "unknown key/flag" error, e.g. "model.kappa is a
  // key of pbac, not of model.name = sac".
  void SetUnknownKeyNote(std::function<std::string(std::string_view key)> note) {
    unknown_key_note_ = std::move(note);
  }

  // ---- sources, in precedence order: defaults < files (in call order) < flags -----------------
  // Reads and applies a TOML file. Unreadable file, malformed TOML, duplicate key, unknown key,
  // wrong type or out-of-range value: core::Error(kUsage).
  void LoadTomlFile(const std::string& path);
  // The same for TOML text already in memory (embedded presets, tests); `source_name` stands in
  // for the path in messages.
  void LoadTomlString(std::string_view text, std::string_view source_name);
  // The same for a document already parsed.
  void LoadToml(const TomlSource& source);
  // Applies a resolved configuration as ToJson() writes it (a run's config.json), with the same
  // strictness as a file: unknown key, wrong JSON type or out-of-range value: core::Error(kUsage)
  // "<key> in <source_name>: ...". Values are taken as they are (no text round trip).
  void LoadJson(const nlohmann::json& config, std::string_view source_name);
  // Applies command-line flags (argv without the program name and subcommand).
  void ApplyFlags(std::span<const std::string> args);

  // ---- typed access by key, for front ends with options of their own (pbac-bench) ------------
  bool Has(std::string_view key) const;
  // Sets a registered integer key (PBAC_CHECK) as a flag would, range-checked: core::Error(kUsage)
  // "<key>: expected an integer in [2, 1024], got 1"; its origin becomes the flag `where`.
  void SetInt(std::string_view key, std::int64_t value, std::string_view where);
  // The current value of a registered integer key (PBAC_CHECK).
  std::int64_t GetInt(std::string_view key) const;

  // ---- checking values set in code -----------------------------------------------------------
  // core::Error(kUsage) "<key> = <value>: expected <what the key allows>" for the first key, in
  // registration order, whose current value is outside its declared range or choices or is not
  // finite ("model.num_critics = 1: expected an integer in [2, 1024]").
  void RequireValidValues() const;

  // ---- results ---------------------------------------------------------------------------------
  // Every key with its current value, nested by section ({"training": {"gamma": 0.99}}); enums
  // as their names, an unset optional as null. For config.json.
  nlohmann::json ToJson() const;
  // Keys set by a file or a flag: {"training.gamma": {"source": "file", "where": "run.toml:3:1"}}.
  nlohmann::json SourcesJson() const;
  // Where a key's value came from; PBAC_CHECK that the key is registered.
  SettingOrigin Origin(std::string_view key) const;
  // Registered keys, in registration order.
  std::vector<std::string> Keys() const;
  // One line per key: flag, type, help, default, range, aliases; grouped by section.
  std::string HelpText() const;
  // One key's parts of its HelpText line, for a summary of chosen keys (`pbac train --help`):
  // the flag with its type ("--env.num_envs INT", "--[no-]logging.progress"), the help text, the
  // default as HelpText shows it (256, "runs") and the numeric range ("in [1, 4096]", ">= 0";
  // "" if none).
  // PBAC_CHECK that the key is registered.
  struct KeyHelp {
    std::string flag, help, default_text, range;
  };
  KeyHelp DescribeKey(std::string_view key) const;

 private:
  settings_internal::Entry& AddEntry(std::string key, std::string help);
  settings_internal::Entry* FindEntry(std::string_view key) const;  // nullptr if not registered
  // ApplyFlags' parts: the entry a flag's name means (key or alias, '-' and '_' alike); the
  // boolean a --no- form negates (core::Error(kUsage) if it names a non-boolean); the
  // unknown-flag error with its suggestion.
  settings_internal::Entry* FindFlagEntry(std::string_view name) const;
  settings_internal::Entry* FindNegatedFlagEntry(std::string_view name,
                                                 const std::string& flag) const;
  [[noreturn]] void FailUnknownFlag(std::string_view name, const std::string& flag) const;
  // LoadToml's unknown-key error, with its suggestion; `where` is the key's file position.
  [[noreturn]] void FailUnknownKey(const std::string& key, const std::string& where) const;
  void AddEnumImpl(std::string key, std::vector<std::pair<std::string, std::int64_t>> names,
                   std::function<void(std::int64_t)> set, std::function<std::int64_t()> get,
                   std::string help);

  std::vector<std::unique_ptr<settings_internal::Entry>> entries_;
  std::vector<std::pair<std::string, std::string>> aliases_;  // (alias, key)
  Mode mode_ = Mode::kRead;
  bool ignore_unknown_ = false;
  std::function<std::string(std::string_view)> unknown_key_note_;
  std::string UnknownKeyNote(std::string_view key) const;
};

template <typename E>
void Settings::AddEnum(std::string key, E* target, std::vector<std::pair<std::string, E>> names,
                       std::string help) {
  static_assert(std::is_enum_v<E> || std::is_integral_v<E>, "AddEnum needs an enum or integer");
  PBAC_CHECK(target != nullptr, "setting {}: null target", key);
  std::vector<std::pair<std::string, std::int64_t>> raw;
  raw.reserve(names.size());
  for (auto& [name, value] : names)
    raw.emplace_back(std::move(name), static_cast<std::int64_t>(value));
  AddEnumImpl(
      std::move(key), std::move(raw), [target](std::int64_t v) { *target = static_cast<E>(v); },
      [target] { return static_cast<std::int64_t>(*target); }, std::move(help));
}

// The declared ranges and choices of every key that `RegisterSettings(Settings&, Config&)` (found
// by argument-dependent lookup) binds, checked against `config`'s values (on a copy): the range
// half of a config struct's Validate(), so that each range is written once, where its key is
// registered. Throws as RequireValidValues.
template <typename Config>
void RequireRegisteredRanges(const Config& config) {
  Config copy = config;
  Settings check(Settings::Mode::kCheckValues);
  RegisterSettings(check, copy);
  check.RequireValidValues();
}

}  // namespace pbac::core
