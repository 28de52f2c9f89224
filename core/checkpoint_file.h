// The checkpoint container: named binary sections, every byte under a CRC-32, written atomically.
//
//   core::CheckpointWriter w;
//   core::AddArray(w, "critic.params", std::span<const float>(params));  // kept alive by caller
//   core::AddValue(w, "trainer.step", step);                             // copied
//   w.Commit(dir / "ckpt_000100000.pbac");  // temp file, fsync, rename, fsync dir
//
//   const core::CheckpointReader r = core::CheckpointReader::Open(path);  // validates layout
//   core::ReadArray(r, "critic.params", std::span<float>(params));  // exact size, CRC checked
//   const int64_t step = core::ReadValue<int64_t>(r, "trainer.step");
//
// Layout (little-endian; see kCheckpointFormatVersion):
//   header  64 bytes: magic "PBACCKPT", u32 format version, u32 section count, u64 file size,
//           u64 table offset (= 64), u32 table CRC, 24 reserved zero bytes, u32 header CRC (of
//           bytes 0..59).
//   table   section count entries of 64 bytes: name (40 bytes, NUL-padded, at least one NUL),
//           u64 offset, u64 size, u32 CRC of the section's bytes, u32 reserved zero.
//   data    the sections back to back in table order, the first right after the table and the
//           last ending at the file size: no byte of the file is outside some CRC, so any
//           single bit flip anywhere is detected.
// Reading checks the header, the table and every section's bounds against the real file size
// before anything the header claims is allocated (K5), and each section's CRC when it is read.
// A file is pure data: nothing in it is executed or opened (X1).
//
// Errors (core::Error): kInputData (exit 3) for a file that is not a valid checkpoint (truncated,
// damaged, foreign, other format version), naming the file and the section; kIo (exit 4) when a
// file cannot be opened, read or written, or the disk has too little free space, naming the file
// and the number of bytes needed. A failed Commit leaves no temp file and never touches an
// existing checkpoint of the same name.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "core/function_ref.h"

namespace pbac::core {

inline constexpr uint32_t kCheckpointFormatVersion = 1;
inline constexpr size_t kCheckpointMaxNameLength = 39;  // bytes, NUL excluded
inline constexpr uint32_t kCheckpointMaxSections = 4096;

class CheckpointWriter {
 public:
  // The bytes must stay valid and unchanged until Commit returns. Names are unique, non-empty,
  // at most kCheckpointMaxNameLength bytes (kInternal otherwise: a programming error).
  void Add(std::string_view name, std::span<const std::byte> bytes);
  void AddCopy(std::string_view name, std::span<const std::byte> bytes);
  // Total file size Commit will write.
  uint64_t FileSize() const;
  // Writes the file atomically (see the file comment). Checks free space first (kIo with the
  // number of bytes needed).
  void Commit(const std::filesystem::path& path) const;

 private:
  struct Section {
    std::string name;
    std::span<const std::byte> bytes;
  };
  void AddSection(std::string_view name, std::span<const std::byte> bytes);

  std::vector<Section> sections_;
  std::vector<std::vector<std::byte>> copies_;
};

class CheckpointReader {
 public:
  struct SectionInfo {
    std::string name;
    uint64_t offset = 0, size = 0;
    uint32_t crc = 0;
  };

  // Validates header, table and section bounds (kInputData, kIo). Reads only the header and
  // the table.
  static CheckpointReader Open(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  uint64_t file_size() const { return file_size_; }
  const std::vector<SectionInfo>& sections() const { return sections_; }
  bool Has(std::string_view name) const;
  // Throws kInputData naming the section when it is missing.
  const SectionInfo& Section(std::string_view name) const;
  // Reads a section into `out`, whose size must equal the section's (kInputData otherwise,
  // naming both sizes), and checks its CRC.
  void Read(std::string_view name, std::span<std::byte> out) const;
  std::vector<std::byte> ReadAll(std::string_view name) const;
  // Checks every section's CRC, reading the file in 1 MB chunks (no section-sized allocation).
  void VerifyAll() const;

 private:
  std::filesystem::path path_;
  uint64_t file_size_ = 0;
  std::vector<SectionInfo> sections_;
};

// prefix + "." + field: how components name their sections (SaveState(writer, prefix)).
std::string SectionName(std::string_view prefix, std::string_view field);

// Typed sections: arrays or single values of a trivially copyable T in host byte order (the
// format is little-endian; other hosts are refused at compile time). T must have no padding, so
// that equal states give equal files; callers static_assert the size of structs they store.
static_assert(std::endian::native == std::endian::little, "checkpoints are little-endian");
template <typename T>
void AddArray(CheckpointWriter& w, std::string_view name, std::span<const T> x) {
  static_assert(std::is_trivially_copyable_v<T>);
  w.Add(name, std::as_bytes(x));
}
template <typename T>
void ReadArray(const CheckpointReader& r, std::string_view name, std::span<T> out) {
  static_assert(std::is_trivially_copyable_v<T>);
  r.Read(name, std::as_writable_bytes(out));
}
template <typename T>
void AddValue(CheckpointWriter& w, std::string_view name, const T& value) {
  static_assert(std::is_trivially_copyable_v<T>);
  w.AddCopy(name, std::as_bytes(std::span<const T, 1>(&value, 1)));
}
template <typename T>
T ReadValue(const CheckpointReader& r, std::string_view name) {
  static_assert(std::is_trivially_copyable_v<T>);
  T value{};
  r.Read(name, std::as_writable_bytes(std::span<T, 1>(&value, 1)));
  return value;
}

// Writes `path` atomically: write(fd) fills a temp file in the same folder and returns 0 or an
// errno; then fsync, rename onto `path`, fsync the folder. On failure (kIo, "no space left" for
// ENOSPC/EFBIG/EDQUOT with `size` as the estimate) the temp file is removed and an existing
// `path` is untouched.
void WriteFileAtomically(const std::filesystem::path& path, uint64_t size,
                         FunctionRef<int(int fd)> write);

// CRC-32 (zlib's polynomial) of `bytes`, continuing from `crc` (0 to start).
uint32_t Crc32(std::span<const std::byte> bytes, uint32_t crc = 0);

}  // namespace pbac::core
