// safetensors files (https://github.com/huggingface/safetensors): a strict minimal writer and
// reader with integrity checks. The export of an agent's networks is modelio/agent_export.h.
//
// File format: an 8-byte little-endian uint64 N, then N bytes of UTF-8 JSON
//   {"__metadata__": {"key": "value", ...},
//    "<name>": {"dtype": "F32", "shape": [d0, d1, ...], "data_offsets": [begin, end]}, ...}
// (padded with spaces so the data starts 8-byte aligned), then the data section: each tensor's
// elements row-major, little-endian, at [begin, end) relative to the start of the data section.
// The writer stores tensors contiguously in the order given.
//
// The reader is strict and refuses, with core::Error(kInputData) and the one-line message
// "<path>: <problem>": a missing, unreadable or non-regular file; a file shorter than 8 bytes; a
// header length larger than the rest of the file (checked before anything is allocated) or than
// 100 MB; a header that is not a JSON object (invalid JSON or UTF-8, duplicate keys); a tensor
// entry that is not exactly {dtype, shape, data_offsets}; an unknown dtype; a shape that is not
// an array of integers >= 0; data offsets that are not [begin <= end], lie outside the data
// section, or disagree with shape x element size; tensors that overlap, leave gaps, or do not
// cover the whole data section; __metadata__ values that are not strings. The typed accessor
// refuses missing tensors, other dtypes and shapes other than the caller's.
//
// Integrity: the writer stores in __metadata__ the CRC-32 of every tensor's bytes
// ("pbac_crc32.<name>") and of the header text itself ("pbac_header_crc32", computed with its own
// value as "00000000"), as 8 hex digits. The reader checks them after the structure (so a
// malformed file still gets its specific message) and refuses a mismatch, a missing header
// checksum next to tensor checksums, or a tensor without one, naming the header or the tensor
// (kInputData): any single flipped bit anywhere in the file is refused (tested for every bit of
// a small export). The checksum entries are removed from metadata(). A file without any checksum
// (foreign, or pbac's before they existed) is read, and checksummed() says so.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace pbac::modelio {

using SafetensorsMetadata = std::map<std::string, std::string>;

// One F32 tensor to write; `values` (product of shape floats, row-major) is borrowed.
struct SafetensorsF32 {
  std::string name;
  std::vector<int64_t> shape;
  std::span<const float> values;
};

// Writes `path` atomically: `path`.tmp is written, fsync'ed and renamed over `path` (the folder
// is fsync'ed too). Throws core::Error(kIo) naming the path on any failure, leaving no .tmp
// behind. Names must be unique, non-empty and not "__metadata__"; metadata and names valid
// UTF-8 (kUsage otherwise).
void WriteSafetensors(const std::filesystem::path& path, std::span<const SafetensorsF32> tensors,
                      const SafetensorsMetadata& metadata = {});

struct SafetensorsTensorInfo {
  std::string dtype;            // "F32", "F16", "BF16", "I64", ... (the standard names)
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;  // byte range in the data section
};

// A validated safetensors file held in memory (see the refusals above).
class SafetensorsFile {
 public:
  static SafetensorsFile Read(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  const SafetensorsMetadata& metadata() const { return metadata_; }
  // Tensor names in data order.
  const std::vector<std::string>& names() const { return names_; }
  // Null when there is no such tensor.
  const SafetensorsTensorInfo* Find(std::string_view name) const;
  // Whether the file carried checksums (every file WriteSafetensors writes does) and they all
  // matched; false for a file without any (a foreign one, or pbac's before checksums).
  bool checksummed() const { return checksummed_; }

  // Copies F32 tensor `name` into `out` (out.size() = product of shape). Throws
  // core::Error(kInputData) "<path>: ..." when the tensor is missing, not F32, or of another
  // shape than `shape`.
  void ReadF32(std::string_view name, std::span<const int64_t> shape, std::span<float> out) const;

 private:
  std::filesystem::path path_;
  SafetensorsMetadata metadata_;
  std::vector<std::string> names_;
  std::map<std::string, SafetensorsTensorInfo, std::less<>> tensors_;
  std::vector<std::byte> data_;
  bool checksummed_ = false;

  void VerifyChecksums(std::string_view header_text);
};

// The reader's refusal: core::Error(kInputData) "<path>: <problem>" on one printable line.
[[noreturn]] void RefuseSafetensors(const std::filesystem::path& path, const std::string& problem);

}  // namespace pbac::modelio
