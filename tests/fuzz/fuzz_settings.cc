// libFuzzer target: arbitrary text as a TOML config and as command-line flags (one per line) for
// a registry with every kind of setting. Parsing must either succeed or throw core::Error(kUsage);
// never crash or hang (ASan/UBSan report anything else).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/settings.h"

namespace {

enum class Kind { kA, kB };

struct Config {
  int64_t steps = 10;
  int threads = 1;
  double gamma = 0.99;
  std::optional<double> delay;
  bool progress = true;
  std::string name = "hopper";
  Kind kind = Kind::kA;
};

void Register(pbac::core::Settings& s, Config& c) {
  s.AddInt("training.max_steps", &c.steps, "steps").Min(1);
  s.AddInt("system.threads", &c.threads, "threads").Range(1, 64);
  s.AddDouble("training.gamma", &c.gamma, "discount").Min(0).Below(1);
  s.AddOptionalDouble("env.delay", &c.delay, "delay").Min(0);
  s.AddBool("logging.progress", &c.progress, "progress");
  s.AddString("env.name", &c.name, "task").OneOf({"hopper", "ant", "pendulum"});
  s.AddEnum("model.kind", &c.kind, {{"a", Kind::kA}, {"b", Kind::kB}}, "kind");
  s.AddAlias("seed", "system.threads");
}

template <typename F>
void Expect(F&& parse) {
  try {
    parse();
  } catch (const pbac::core::Error& e) {
    if (e.kind() != pbac::core::ErrorKind::kUsage) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  {
    Config c;
    pbac::core::Settings s;
    Register(s, c);
    Expect([&] {
      s.LoadTomlString(text, "fuzz.toml");
      (void)s.ToJson();
    });
  }
  {
    Config c;
    pbac::core::Settings s;
    Register(s, c);
    std::vector<std::string> args;
    size_t start = 0;
    for (size_t i = 0; i <= text.size(); ++i) {
      if (i == text.size() || text[i] == '\n') {
        args.emplace_back(text.substr(start, i - start));
        start = i + 1;
      }
    }
    Expect([&] {
      s.ApplyFlags(args);
      (void)s.ToJson();
    });
  }
  return 0;
}
