#include "run/model_file_record.h"

#include <openssl/evp.h>

#include <array>
#include <fstream>
#include <memory>

#include <fmt/format.h>

#include "core/error.h"
#include "core/log.h"

namespace pbac::run {

FileDigest DigestFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) core::Fail(core::ErrorKind::kInputData, "env.model_file {}: cannot read it", path);
  const std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
  PBAC_CHECK(ctx != nullptr && EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) == 1,
             "SHA-256 is not available");
  FileDigest digest;
  std::array<char, 1 << 16> chunk{};
  while (in) {
    in.read(chunk.data(), chunk.size());
    const std::streamsize n = in.gcount();
    if (n <= 0) break;
    PBAC_CHECK(EVP_DigestUpdate(ctx.get(), chunk.data(), static_cast<size_t>(n)) == 1, "SHA-256 update");
    digest.bytes += n;
  }
  if (in.bad()) core::Fail(core::ErrorKind::kInputData, "env.model_file {}: read error", path);
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int md_len = 0;
  PBAC_CHECK(EVP_DigestFinal_ex(ctx.get(), md.data(), &md_len) == 1, "SHA-256 final");
  for (unsigned int i = 0; i < md_len; ++i) digest.sha256 += fmt::format("{:02x}", md[i]);
  return digest;
}

nlohmann::json ModelFileRecord(const std::string& path) {
  const FileDigest d = DigestFile(path);
  return {{"path", path}, {"bytes", d.bytes}, {"sha256", d.sha256}};
}

void RequireUnchangedModelFile(const std::filesystem::path& run_dir, std::string_view command,
                               bool allow_changed) {
  std::ifstream in(run_dir / "config.json");
  const nlohmann::json config_json = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!config_json.is_object()) return;
  const nlohmann::json* record = nullptr;
  if (config_json.contains("provenance") && config_json["provenance"].is_object() &&
      config_json["provenance"].contains("model_file")) {
    record = &config_json["provenance"]["model_file"];
  }
  if (record == nullptr || record->is_null()) return;
  if (!record->is_object() || !(*record)["path"].is_string() ||
      !(*record)["bytes"].is_number_integer() || !(*record)["sha256"].is_string()) {
    core::Fail(core::ErrorKind::kInputData, "{}: the run's config.json has a malformed "
               "provenance.model_file record (expected path, bytes, sha256)", command);
  }
  const std::string path = (*record)["path"].get<std::string>();
  const auto then_bytes = (*record)["bytes"].get<int64_t>();
  const std::string then_sha = (*record)["sha256"].get<std::string>();
  FileDigest now;
  try {
    now = DigestFile(path);
  } catch (core::Error& e) {
    throw e.AddContext(fmt::format("the run was trained on this file ({} bytes, sha256 {})",
                                   then_bytes, then_sha));
  }
  if (now.bytes == then_bytes && now.sha256 == then_sha) return;
  const std::string what = fmt::format(
      "env.model_file {} changed since the run was trained: {} bytes, sha256 {} then; {} bytes, "
      "sha256 {} now", path, then_bytes, then_sha, now.bytes, now.sha256);
  if (!allow_changed) {
    core::Fail(core::ErrorKind::kInputData, "{} (--allow-changed-model uses it anyway)", what);
  }
  core::Log().warn("{}: {}; used anyway (--allow-changed-model)", command, what);
}

}  // namespace pbac::run
