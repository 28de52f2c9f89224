#include "run/sweep_spec.h"

#include <algorithm>
#include <charconv>
#include <set>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "run/run_config.h"
#include "core/error.h"
#include "core/paths.h"
#include "core/settings.h"
#include "core/strings.h"

namespace pbac::run {
namespace {

namespace fs = std::filesystem;

std::vector<std::string_view> SplitComma(std::string_view text) {
  std::vector<std::string_view> items;
  size_t start = 0;
  while (true) {
    const size_t comma = text.find(',', start);
    items.push_back(text.substr(start, comma == std::string_view::npos ? comma : comma - start));
    if (comma == std::string_view::npos) return items;
    start = comma + 1;
  }
}

std::string NormalizedKey(std::string_view key) {
  std::string k(key);
  if (k.starts_with("--")) k.erase(0, 2);
  std::replace(k.begin(), k.end(), '-', '_');
  return k;
}

int64_t ParseSeed(std::string_view text, std::string_view what) {
  int64_t value = -1;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || value < 0) {
    core::Fail(core::ErrorKind::kUsage, "{}: \"{}\" is not a seed: expected an integer >= 0",
               what, text);
  }
  return value;
}

// A TOML scalar as the text a flag would carry (the strict parser reads it back).
std::string ScalarText(const toml::node& node, std::string_view where) {
  if (const auto* s = node.as_string()) return s->get();
  if (const auto* i = node.as_integer()) return std::to_string(i->get());
  if (const auto* f = node.as_floating_point()) return fmt::format("{}", f->get());
  if (const auto* b = node.as_boolean()) return b->get() ? "true" : "false";
  core::Fail(core::ErrorKind::kUsage, "{}: expected a string, number or boolean", where);
}

std::vector<std::string> StringList(const toml::node& node, std::string_view where) {
  std::vector<std::string> out;
  if (const auto* s = node.as_string()) {
    return ParseNameList(s->get(), where);
  }
  const auto* array = node.as_array();
  if (array == nullptr) core::Fail(core::ErrorKind::kUsage, "{}: expected an array of names", where);
  std::string joined;
  for (const toml::node& item : *array) {
    const auto* s = item.as_string();
    if (s == nullptr) core::Fail(core::ErrorKind::kUsage, "{}: expected an array of names", where);
    if (!joined.empty()) joined += ',';
    joined += s->get();
  }
  return ParseNameList(array->empty() ? "" : joined, where);
}

// Adds every key of a [set] table, nested tables flattened into dotted keys.
void AddSetTable(const toml::table& table, const std::string& prefix, std::string_view file,
                 SweepSpec& spec) {
  for (const auto& [name, node] : table) {
    const std::string key = prefix.empty() ? std::string(name.str())
                                           : prefix + "." + std::string(name.str());
    const std::string where = fmt::format("{}: set.{}", file, key);
    if (const auto* sub = node.as_table()) {
      AddSetTable(*sub, key, file, spec);
      continue;
    }
    SweepKey entry{key, {}};
    if (const auto* array = node.as_array()) {
      for (const toml::node& item : *array) entry.values.push_back(ScalarText(item, where));
      if (entry.values.empty()) core::Fail(core::ErrorKind::kUsage, "{}: the array is empty", where);
      const std::set<std::string> distinct(entry.values.begin(), entry.values.end());
      if (distinct.size() != entry.values.size()) {
        core::Fail(core::ErrorKind::kUsage, "{}: a value is listed twice", where);
      }
    } else {
      entry.values.push_back(ScalarText(node, where));
    }
    if (IsReservedSweepKey(entry.key)) {
      core::Fail(core::ErrorKind::kUsage,
                 "{}: the sweep sets this key itself (use algos, envs, seeds or --threads-per-run)",
                 where);
    }
    spec.SetKey(std::move(entry));
  }
}

const nlohmann::json& Field(const nlohmann::json& j, const char* name) {
  if (!j.is_object() || !j.contains(name)) {
    core::Fail(core::ErrorKind::kInputData, "sweep run record has no \"{}\"", name);
  }
  return j[name];
}

}  // namespace

void SweepSpec::SetKey(SweepKey key) {
  for (SweepKey& existing : set) {
    if (NormalizedKey(existing.key) == NormalizedKey(key.key)) {
      existing.values = std::move(key.values);
      return;
    }
  }
  set.push_back(std::move(key));
}

nlohmann::json SweepSpec::ToJson() const {
  nlohmann::json keys = nlohmann::json::object();
  for (const SweepKey& k : set) keys[k.key] = k.values;
  nlohmann::json variants_json = nlohmann::json::object();
  for (const SweepVariant& v : variants) {
    nlohmann::json k = nlohmann::json::object();
    for (const auto& [key, value] : v.keys) k[key] = value;
    variants_json[v.name] = k;
  }
  return {{"algos", algos}, {"envs", envs}, {"seeds", seeds}, {"set", keys}, {"variants", variants_json}};
}

bool IsReservedSweepKey(std::string_view key) {
  static const std::set<std::string, std::less<>> kReserved = {
      "model.name", "env.name", "env_id", "system.seed", "seed", "system.threads"};
  return kReserved.contains(NormalizedKey(key));
}

std::vector<std::string> ParseNameList(std::string_view text, std::string_view what) {
  return core::SplitCommaList(text, what);
}

std::vector<int64_t> ParseSeedList(std::string_view text, std::string_view what) {
  std::vector<int64_t> seeds;
  const auto add = [&](int64_t seed) {
    if (std::find(seeds.begin(), seeds.end(), seed) != seeds.end()) {
      core::Fail(core::ErrorKind::kUsage, "{} \"{}\": seed {} is listed twice", what, text, seed);
    }
    seeds.push_back(seed);
  };
  for (std::string_view item : SplitComma(text)) {
    if (item.empty()) {
      core::Fail(core::ErrorKind::kUsage, "{} \"{}\": an empty item; expected seeds such as 1-5 "
                 "or 1,3,5", what, text);
    }
    const size_t dash = item.find('-');
    if (dash == std::string_view::npos) {
      add(ParseSeed(item, what));
      continue;
    }
    const int64_t first = ParseSeed(item.substr(0, dash), what);
    const int64_t last = ParseSeed(item.substr(dash + 1), what);
    if (last < first) {
      core::Fail(core::ErrorKind::kUsage, "{} \"{}\": the range {} goes down; expected A-B with "
                 "A <= B", what, text, item);
    }
    if (last - first >= 100'000) {
      core::Fail(core::ErrorKind::kUsage, "{} \"{}\": the range {} has more than 100000 seeds",
                 what, text, item);
    }
    for (int64_t s = first; s <= last; ++s) add(s);
  }
  return seeds;
}

SweepKey ParseSetFlag(std::string_view text) {
  const size_t eq = text.find('=');
  if (eq == std::string_view::npos || eq == 0) {
    core::Fail(core::ErrorKind::kUsage, "--set \"{}\": expected KEY=VALUE or KEY=V1,V2,...", text);
  }
  SweepKey key{std::string(text.substr(0, eq)), {}};
  if (key.key.starts_with("--")) key.key.erase(0, 2);
  if (IsReservedSweepKey(key.key)) {
    core::Fail(core::ErrorKind::kUsage,
               "--set {}: the sweep sets this key itself (use --algos, --envs, --seeds or "
               "--threads-per-run)", key.key);
  }
  key.values = ParseNameList(text.substr(eq + 1), fmt::format("--set {}", key.key));
  return key;
}

void LoadSweepFile(const fs::path& path, SweepSpec& spec) {
  const std::string file = path.string();
  toml::table root;
  try {
    root = toml::parse_file(file);
  } catch (const toml::parse_error& e) {
    core::Fail(core::ErrorKind::kUsage, "sweep file {}: {} (line {})", file, e.description(),
               e.source().begin.line);
  }
  for (const auto& [name, node] : root) {
    const std::string key(name.str());
    const std::string where = fmt::format("{}: {}", file, key);
    if (key == "algos") {
      spec.algos = StringList(node, where);
    } else if (key == "envs") {
      spec.envs = StringList(node, where);
    } else if (key == "seeds") {
      if (const auto* s = node.as_string()) {
        spec.seeds = ParseSeedList(s->get(), where);
      } else if (const auto* array = node.as_array()) {
        std::string joined;
        for (const toml::node& item : *array) {
          const auto* i = item.as_integer();
          if (i == nullptr) core::Fail(core::ErrorKind::kUsage, "{}: expected integers", where);
          if (!joined.empty()) joined += ',';
          joined += std::to_string(i->get());
        }
        spec.seeds = ParseSeedList(joined, where);
      } else {
        core::Fail(core::ErrorKind::kUsage, "{}: expected \"1-5\" or an array of integers", where);
      }
    } else if (key == "set") {
      const auto* table = node.as_table();
      if (table == nullptr) core::Fail(core::ErrorKind::kUsage, "{}: expected a table", where);
      AddSetTable(*table, "", file, spec);
    } else if (key == "variants") {
      const auto* table = node.as_table();
      if (table == nullptr) core::Fail(core::ErrorKind::kUsage, "{}: expected tables [variants.NAME]", where);
      spec.variants.clear();
      for (const auto& [variant_name, variant_node] : *table) {
        const std::string label(variant_name.str());
        const auto* keys = variant_node.as_table();
        if (keys == nullptr || label.empty() || label.find_first_of("/= ") != std::string::npos) {
          core::Fail(core::ErrorKind::kUsage, "{}: variants.{}: expected a table [variants.NAME] "
                     "with a name without '/', '=' or spaces", file, label);
        }
        SweepSpec keys_only;  // the variant's keys, read like [set], then checked single-valued
        AddSetTable(*keys, "", fmt::format("{}: variants.{}", file, label), keys_only);
        SweepVariant& v = spec.variants.emplace_back(SweepVariant{label, {}});
        for (const SweepKey& k : keys_only.set) {
          if (k.values.size() != 1) {
            core::Fail(core::ErrorKind::kUsage, "{}: variants.{}.{}: a variant fixes one value "
                       "(cross several in [set])", file, label, k.key);
          }
          v.keys.emplace_back(k.key, k.values.front());
        }
      }
      if (spec.variants.empty()) core::Fail(core::ErrorKind::kUsage, "{}: no [variants.NAME] table", where);
    } else {
      const std::string near = core::ClosestMatch(key, {"algos", "envs", "seeds", "set", "variants"});
      core::Fail(core::ErrorKind::kUsage, "{}: unknown key{}; a sweep file has algos, envs, "
                 "seeds, a [set] table of pbac train keys and [variants.NAME] tables", where,
                 near.empty() ? "" : fmt::format(" (did you mean {}?)", near));
    }
  }
}

nlohmann::json SweepRun::ToJson() const {
  nlohmann::json crossed_json = nlohmann::json::object();
  for (const auto& [k, v] : crossed) crossed_json[k] = v;
  return {{"id", id},         {"env", env},           {"algo", algo},
          {"seed", seed},     {"crossed", crossed_json}, {"flags", flags},
          {"max_steps", max_steps}, {"seed_dir", seed_dir.string()}, {"config", config}};
}

SweepRun SweepRun::FromJson(const nlohmann::json& j) {
  SweepRun r;
  try {
    r.id = Field(j, "id").get<std::string>();
    r.env = Field(j, "env").get<std::string>();
    r.algo = Field(j, "algo").get<std::string>();
    r.seed = Field(j, "seed").get<int64_t>();
    for (const auto& [k, v] : Field(j, "crossed").items()) r.crossed.emplace_back(k, v.get<std::string>());
    r.flags = Field(j, "flags").get<std::vector<std::string>>();
    r.max_steps = Field(j, "max_steps").get<int64_t>();
    r.seed_dir = Field(j, "seed_dir").get<std::string>();
    r.config = Field(j, "config");
  } catch (const nlohmann::json::exception& e) {
    core::Fail(core::ErrorKind::kInputData, "sweep run record: {}", e.what());
  }
  return r;
}

std::vector<SweepRun> ExpandSweep(const SweepSpec& spec, int threads_per_run) {
  if (spec.algos.empty()) {
    core::Fail(core::ErrorKind::kUsage, "the sweep names no algorithm: give --algos or algos = [...]");
  }
  if (spec.envs.empty()) {
    core::Fail(core::ErrorKind::kUsage, "the sweep names no task: give --envs or envs = [...]");
  }
  if (spec.seeds.empty()) {
    core::Fail(core::ErrorKind::kUsage, "the sweep names no seed: give --seeds or seeds = \"1-5\"");
  }
  // Crossed combinations as an odometer over the keys with several values, last key fastest.
  std::vector<const SweepKey*> crossed;
  size_t combinations = 1;
  for (const SweepKey& k : spec.set) {
    if (k.values.size() > 1) {
      crossed.push_back(&k);
      combinations *= k.values.size();
    }
  }
  std::vector<const SweepVariant*> variants;
  for (const SweepVariant& v : spec.variants) variants.push_back(&v);
  if (variants.empty()) variants.push_back(nullptr);  // [set] alone
  std::vector<SweepRun> runs;
  for (int64_t seed : spec.seeds) {
    for (const std::string& env : spec.envs) {
      for (const std::string& algo : spec.algos) {
        for (const SweepVariant* variant : variants) {
          for (size_t c = 0; c < combinations; ++c) {
            SweepRun r;
            r.env = env;
            r.algo = algo;
            r.seed = seed;
            size_t rest = c;
            std::vector<std::string> values(crossed.size());
            for (size_t i = crossed.size(); i-- > 0;) {
              values[i] = crossed[i]->values[rest % crossed[i]->values.size()];
              rest /= crossed[i]->values.size();
            }
            r.flags = {"--model.name=" + algo, "--env.name=" + env,
                       fmt::format("--system.seed={}", seed),
                       fmt::format("--system.threads={}", threads_per_run)};
            std::vector<std::string> id_parts;
            if (variant != nullptr) {
              r.crossed.emplace_back("variant", variant->name);
              id_parts.push_back(fmt::format("variant={}", variant->name));
            }
            const auto variant_sets = [&](const std::string& key) {
              return variant != nullptr &&
                     std::any_of(variant->keys.begin(), variant->keys.end(),
                                 [&](const auto& kv) { return NormalizedKey(kv.first) == NormalizedKey(key); });
            };
            for (const SweepKey& k : spec.set) {
              const auto it = std::find(crossed.begin(), crossed.end(), &k);
              const std::string& value =
                  it == crossed.end() ? k.values.front() : values[static_cast<size_t>(it - crossed.begin())];
              if (variant_sets(k.key)) {
                if (it != crossed.end()) {
                  core::Fail(core::ErrorKind::kUsage, "variant {} fixes {}, which [set] crosses: "
                             "cross it or fix it, not both", variant->name, k.key);
                }
                continue;  // the variant's value below
              }
              r.flags.push_back(fmt::format("--{}={}", k.key, value));
              if (it != crossed.end()) {
                r.crossed.emplace_back(k.key, value);
                id_parts.push_back(fmt::format("{}={}", k.key, value));
              }
            }
            if (variant != nullptr) {
              for (const auto& [key, value] : variant->keys) {
                r.flags.push_back(fmt::format("--{}={}", key, value));
              }
              if (!variant_sets("logging.label")) {  // the report names the group after it
                r.flags.push_back(fmt::format("--logging.label={}:{}", algo, variant->name));
              }
            }
            std::string crossed_part;
            for (const std::string& part : id_parts) crossed_part += part + "/";
            r.id = fmt::format("{}/{}/{}seed_{:03d}", env, algo, crossed_part, seed);
            try {
              run::RunConfig config;
              core::Settings settings;
              run::LoadRunSettings(settings, config, "", r.flags);
              config.Validate();
              core::RequireOutputFolder("logging.result_path", config.result_path);
              r.config = settings.ToJson();
              r.max_steps = config.trainer.total_timesteps;
              r.seed_dir = fs::path(config.result_path) / env / algo / fmt::format("seed_{:03d}", seed);
            } catch (core::Error& e) {
              e.AddContext(fmt::format("sweep run {}", r.id));
              throw;
            }
            runs.push_back(std::move(r));
          }
        }
      }
    }
  }
  return runs;
}

}  // namespace pbac::run
