#include "modelio/safetensors_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <limits>
#include <optional>
#include <set>
#include <tuple>
#include <utility>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "core/checkpoint_file.h"
#include "core/error.h"

namespace pbac::modelio {
namespace {

namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little,
              "safetensors data is little-endian; this build copies raw bytes");

constexpr uint64_t kMaxHeaderBytes = 100'000'000;  // the reference implementation's limit

// Integrity metadata (string values, so the file stays a standard safetensors file):
// kTensorCrcPrefix + name: the CRC-32 of that tensor's bytes; kHeaderCrcKey: the CRC-32 of the
// header text as written, with this value's 8 hex digits read as "00000000" (the value cannot
// cover itself). CRC-32 detects every single-bit and every burst error up to 32 bits.
constexpr std::string_view kTensorCrcPrefix = "pbac_crc32.";
constexpr std::string_view kHeaderCrcKey = "pbac_header_crc32";
constexpr std::string_view kCrcPlaceholder = "00000000";

uint32_t Crc32Of(std::string_view text) { return core::Crc32(std::as_bytes(std::span(text))); }

// Where the header text holds the header checksum's 8 hex digits; npos when it has none.
size_t HeaderCrcPosition(std::string_view header) {
  const std::string needle = fmt::format("\"{}\":\"", kHeaderCrcKey);
  const size_t at = header.find(needle);
  if (at == std::string_view::npos || at + needle.size() + 8 > header.size()) return std::string_view::npos;
  return at + needle.size();
}

// Length of the valid UTF-8 sequence starting at s[i], 0 if there is none.
size_t Utf8SequenceLength(std::string_view s, size_t i) {
  const auto byte = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = byte(i);
  size_t n = 0;
  uint32_t cp = 0;
  if (c >= 0xc2 && c <= 0xdf) {
    n = 2, cp = c & 0x1fu;
  } else if (c >= 0xe0 && c <= 0xef) {
    n = 3, cp = c & 0x0fu;
  } else if (c >= 0xf0 && c <= 0xf4) {
    n = 4, cp = c & 0x07u;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xc0) != 0x80) return 0;
    cp = (cp << 6) | (byte(i + k) & 0x3fu);
  }
  const uint32_t min[] = {0, 0, 0x80, 0x800, 0x10000};
  if (cp < min[n] || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;
  return n;
}

// The text with control characters and invalid UTF-8 as \xNN, so that names and values taken
// from a file keep the message on one printable line.
std::string Printable(std::string_view s) {
  std::string out;
  for (size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += s[i++];
    } else if (const size_t n = c >= 0x80 ? Utf8SequenceLength(s, i) : 0; n > 0) {
      out.append(s, i, n);
      i += n;
    } else {
      out += fmt::format("\\x{:02x}", c);
      ++i;
    }
  }
  return out;
}

// Refusal of an input file: kInputData, "<path>: <problem>", on one line.
template <typename... Args>
[[noreturn]] void Refuse(const fs::path& path, fmt::format_string<Args...> format,
                         Args&&... args) {
  throw core::Error(core::ErrorKind::kInputData,
                    fmt::format("{}: {}", path.string(),
                                Printable(fmt::format(format, std::forward<Args>(args)...))));
}

std::string ErrnoText() { return std::strerror(errno); }

// Bytes per element of the standard safetensors dtypes; 0 for an unknown name.
uint64_t DtypeSize(std::string_view dtype) {
  static constexpr std::pair<std::string_view, uint64_t> kSizes[] = {
      {"BOOL", 1}, {"U8", 1},  {"I8", 1},  {"F8_E5M2", 1}, {"F8_E4M3", 1}, {"I16", 2},
      {"U16", 2},  {"F16", 2}, {"BF16", 2}, {"I32", 4},    {"U32", 4},     {"F32", 4},
      {"I64", 8},  {"U64", 8}, {"F64", 8}};
  for (const auto& [name, size] : kSizes) {
    if (name == dtype) return size;
  }
  return 0;
}

std::string ShapeText(std::span<const int64_t> shape) {
  return fmt::format("[{}]", fmt::join(shape, ", "));
}

// Closes a descriptor on scope exit and, unless released, removes the file it was writing.
class OutputFile {
 public:
  explicit OutputFile(const fs::path& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) core::Fail(core::ErrorKind::kIo, "cannot create {}: {}", path_.string(), ErrnoText());
  }
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  ~OutputFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!keep_) ::unlink(path_.c_str());
  }

  void Write(const void* data, size_t size) {
    const char* p = static_cast<const char*>(data);
    while (size > 0) {
      const ssize_t n = ::write(fd_, p, std::min<size_t>(size, size_t{1} << 30));
      if (n < 0) {
        if (errno == EINTR) continue;
        core::Fail(core::ErrorKind::kIo, "cannot write {}: {}", path_.string(), ErrnoText());
      }
      if (n == 0) core::Fail(core::ErrorKind::kIo, "cannot write {}: no progress", path_.string());
      p += n;
      size -= static_cast<size_t>(n);
    }
  }
  void SyncAndClose() {
    if (::fsync(fd_) != 0) {
      core::Fail(core::ErrorKind::kIo, "cannot fsync {}: {}", path_.string(), ErrnoText());
    }
    const int fd = std::exchange(fd_, -1);
    if (::close(fd) != 0) {
      core::Fail(core::ErrorKind::kIo, "cannot close {}: {}", path_.string(), ErrnoText());
    }
  }
  void Keep() { keep_ = true; }

 private:
  fs::path path_;
  int fd_ = -1;
  bool keep_ = false;
};

class InputFd {
 public:
  explicit InputFd(int fd) : fd_(fd) {}
  InputFd(const InputFd&) = delete;
  InputFd& operator=(const InputFd&) = delete;
  ~InputFd() { ::close(fd_); }
  int get() const { return fd_; }

 private:
  int fd_;
};

void ReadExact(const fs::path& path, int fd, uint64_t offset, void* out, uint64_t size) {
  char* p = static_cast<char*>(out);
  while (size > 0) {
    const ssize_t n = ::pread(fd, p, std::min<uint64_t>(size, uint64_t{1} << 30),
                              static_cast<off_t>(offset));
    if (n < 0) {
      if (errno == EINTR) continue;
      Refuse(path, "cannot read: {}", ErrnoText());
    }
    if (n == 0) Refuse(path, "unexpected end of file at byte {}", offset);
    p += n;
    offset += static_cast<uint64_t>(n);
    size -= static_cast<uint64_t>(n);
  }
}

// A JSON integer >= 0 into *out; false for anything else (negative, fractional, not a number).
bool GetUnsigned(const nlohmann::json& v, uint64_t* out) {
  if (!v.is_number_unsigned()) return false;
  *out = v.get<uint64_t>();
  return true;
}

}  // namespace

void RefuseSafetensors(const fs::path& path, const std::string& problem) {
  throw core::Error(core::ErrorKind::kInputData, fmt::format("{}: {}", path.string(), Printable(problem)));
}

void WriteSafetensors(const fs::path& path, std::span<const SafetensorsF32> tensors,
                      const SafetensorsMetadata& metadata) {
  SafetensorsMetadata all = metadata;
  for (const auto& [key, value] : metadata) {
    if (key.starts_with(kTensorCrcPrefix) || key == kHeaderCrcKey) {
      core::Fail(core::ErrorKind::kUsage, "{}: metadata key '{}' is reserved for checksums",
                 path.string(), key);
    }
  }
  for (const SafetensorsF32& t : tensors) {
    all[fmt::format("{}{}", kTensorCrcPrefix, t.name)] =
        fmt::format("{:08x}", core::Crc32(std::as_bytes(t.values)));
  }
  all[std::string(kHeaderCrcKey)] = std::string(kCrcPlaceholder);
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  header["__metadata__"] = all;
  uint64_t offset = 0;
  std::set<std::string_view> names;
  for (const SafetensorsF32& t : tensors) {
    if (t.name.empty() || t.name == "__metadata__" || !names.insert(t.name).second) {
      core::Fail(core::ErrorKind::kUsage, "{}: tensor name '{}' is empty, reserved or repeated",
                 path.string(), t.name);
    }
    uint64_t count = 1;
    for (int64_t d : t.shape) {
      PBAC_CHECK(d >= 0, "tensor {} has a negative dimension", t.name);
      count *= static_cast<uint64_t>(d);
    }
    PBAC_CHECK(count == t.values.size(), "tensor {} has shape {} but {} values", t.name,
               ShapeText(t.shape), t.values.size());
    const uint64_t bytes = count * sizeof(float);
    header[t.name] = {{"dtype", "F32"},
                      {"shape", t.shape},
                      {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  std::string text;
  try {
    text = header.dump();
  } catch (const nlohmann::json::exception& e) {
    core::Fail(core::ErrorKind::kUsage, "{}: tensor names and metadata must be valid UTF-8 ({})",
               path.string(), e.what());
  }
  text.append((8 - text.size() % 8) % 8, ' ');  // data starts 8-byte aligned
  const size_t crc_at = HeaderCrcPosition(text);
  PBAC_CHECK(crc_at != std::string::npos, "{}: the header lost its checksum field", path.string());
  text.replace(crc_at, 8, fmt::format("{:08x}", Crc32Of(text)));
  uint64_t n = text.size();
  unsigned char length[8];
  for (int i = 0; i < 8; ++i) length[i] = static_cast<unsigned char>(n >> (8 * i));

  const fs::path tmp = path.string() + ".tmp";
  {
    OutputFile out(tmp);
    out.Write(length, sizeof(length));
    out.Write(text.data(), text.size());
    for (const SafetensorsF32& t : tensors) out.Write(t.values.data(), t.values.size_bytes());
    out.SyncAndClose();
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
      core::Fail(core::ErrorKind::kIo, "cannot rename {} to {}: {}", tmp.string(), path.string(),
                 ErrnoText());
    }
    out.Keep();  // renamed: nothing left to remove
  }
  // Make the rename durable.
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd < 0) {
    core::Fail(core::ErrorKind::kIo, "cannot open folder {} of {}: {}", dir.string(),
               path.string(), ErrnoText());
  }
  const int rc = ::fsync(dir_fd);
  const int fsync_errno = errno;
  ::close(dir_fd);
  if (rc != 0 && fsync_errno != EINVAL) {  // EINVAL: the file system cannot sync folders
    core::Fail(core::ErrorKind::kIo, "cannot fsync folder of {}: {}", path.string(),
               std::strerror(fsync_errno));
  }
}

SafetensorsFile SafetensorsFile::Read(const fs::path& path) {
  SafetensorsFile file;
  file.path_ = path;
  const int raw_fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (raw_fd < 0) Refuse(path, "cannot open safetensors file: {}", ErrnoText());
  const InputFd fd(raw_fd);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) Refuse(path, "cannot stat: {}", ErrnoText());
  if (!S_ISREG(st.st_mode)) Refuse(path, "not a regular file");
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size < 8) {
    Refuse(path, "file is {} bytes, shorter than the 8-byte safetensors header length", size);
  }
  unsigned char length[8];
  ReadExact(path, fd.get(), 0, length, sizeof(length));
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | length[i];
  if (n > size - 8) {
    Refuse(path, "header length {} exceeds the {} bytes that follow it (truncated or not a "
                 "safetensors file)", n, size - 8);
  }
  if (n > kMaxHeaderBytes) Refuse(path, "header length {} exceeds the 100 MB limit", n);
  std::string text(n, '\0');
  ReadExact(path, fd.get(), 8, text.data(), n);
  if (text.empty() || text[0] != '{') Refuse(path, "header does not start with '{{'");

  // Parse, noting the first key repeated within one object (nlohmann would keep the last).
  std::vector<std::set<std::string>> open_objects;
  std::string duplicate;
  bool has_duplicate = false;
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(
        text, [&](int /*depth*/, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
          using E = nlohmann::json::parse_event_t;
          if (event == E::object_start) {
            open_objects.emplace_back();
          } else if (event == E::object_end) {
            if (!open_objects.empty()) open_objects.pop_back();
          } else if (event == E::key && !open_objects.empty()) {
            const std::string& key = parsed.get_ref<const std::string&>();
            if (!open_objects.back().insert(key).second && !has_duplicate) {
              has_duplicate = true;
              duplicate = key;
            }
          }
          return true;
        });
  } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range: 1e999
    std::string what = e.what();
    if (const size_t p = what.find("] "); what.starts_with("[json.exception") && p != what.npos) {
      what.erase(0, p + 2);
    }
    Refuse(path, "header is not valid JSON: {}", what);
  }
  if (has_duplicate) Refuse(path, "header repeats the key '{}'", duplicate);
  if (!header.is_object()) Refuse(path, "header is not a JSON object");

  const uint64_t data_size = size - 8 - n;
  std::vector<std::tuple<uint64_t, uint64_t, std::string>> ranges;
  for (const auto& [name, entry] : header.items()) {
    if (name == "__metadata__") {
      if (!entry.is_object()) Refuse(path, "__metadata__ is not a JSON object");
      for (const auto& [key, value] : entry.items()) {
        if (!value.is_string()) Refuse(path, "__metadata__ value of '{}' is not a string", key);
        file.metadata_[key] = value.get<std::string>();
      }
      continue;
    }
    if (!entry.is_object()) Refuse(path, "tensor '{}': entry is not a JSON object", name);
    for (const auto& [key, value] : entry.items()) {
      if (key != "dtype" && key != "shape" && key != "data_offsets") {
        Refuse(path, "tensor '{}': unknown field '{}'", name, key);
      }
    }
    if (!entry.contains("dtype") || !entry["dtype"].is_string()) {
      Refuse(path, "tensor '{}': dtype missing or not a string", name);
    }
    SafetensorsTensorInfo info;
    info.dtype = entry["dtype"].get<std::string>();
    const uint64_t element_size = DtypeSize(info.dtype);
    if (element_size == 0) Refuse(path, "tensor '{}' has unknown dtype \"{}\"", name, info.dtype);

    if (!entry.contains("shape") || !entry["shape"].is_array()) {
      Refuse(path, "tensor '{}': shape missing or not an array", name);
    }
    uint64_t count = 1;
    bool overflow = false, has_zero = false;
    for (const nlohmann::json& d : entry["shape"]) {
      uint64_t dim = 0;
      if (!GetUnsigned(d, &dim) || dim > uint64_t{std::numeric_limits<int64_t>::max()}) {
        Refuse(path, "tensor '{}': shape {} is not a list of integers >= 0", name,
               entry["shape"].dump());
      }
      info.shape.push_back(static_cast<int64_t>(dim));
      if (dim == 0) has_zero = true;
      if (dim != 0 && count > std::numeric_limits<uint64_t>::max() / dim) overflow = true;
      count *= dim;  // wraps only when overflow is set
    }
    // A zero dimension makes the count 0 whatever the other dimensions are.
    if (has_zero) {
      count = 0;
      overflow = false;
    }
    if (overflow || count > std::numeric_limits<uint64_t>::max() / element_size) {
      Refuse(path, "tensor '{}': shape {} is too large", name, ShapeText(info.shape));
    }
    const uint64_t bytes = count * element_size;

    const nlohmann::json* offsets = entry.contains("data_offsets") ? &entry["data_offsets"] : nullptr;
    if (offsets == nullptr || !offsets->is_array() || offsets->size() != 2 ||
        !GetUnsigned((*offsets)[0], &info.begin) || !GetUnsigned((*offsets)[1], &info.end)) {
      Refuse(path, "tensor '{}': data_offsets missing or not two integers >= 0", name);
    }
    if (info.begin > info.end) {
      Refuse(path, "tensor '{}': data_offsets [{}, {}] end before they begin", name, info.begin,
             info.end);
    }
    if (info.end > data_size) {
      Refuse(path, "tensor '{}': data_offsets [{}, {}] lie outside the {}-byte data section "
                   "(truncated file?)", name, info.begin, info.end, data_size);
    }
    if (info.end - info.begin != bytes) {
      Refuse(path, "tensor '{}': data_offsets [{}, {}] hold {} bytes, but {} {} needs {}", name,
             info.begin, info.end, info.end - info.begin, info.dtype, ShapeText(info.shape),
             bytes);
    }
    ranges.emplace_back(info.begin, info.end, name);
    file.tensors_.emplace(name, std::move(info));
  }

  // Contiguous, in order, no gaps or overlaps, covering the whole data section.
  std::sort(ranges.begin(), ranges.end());
  uint64_t position = 0;
  const std::string* previous = nullptr;
  for (const auto& [begin, end, name] : ranges) {
    if (begin < position) {
      Refuse(path, "tensors '{}' and '{}' overlap (data offset {} < {})", *previous, name, begin,
             position);
    }
    if (begin > position) {
      Refuse(path, "{} unused bytes before tensor '{}' in the data section", begin - position,
             name);
    }
    position = end;
    previous = &name;
    file.names_.push_back(name);
  }
  if (position != data_size) {
    Refuse(path, "{} bytes at the end of the data section belong to no tensor",
           data_size - position);
  }
  file.data_.resize(data_size);
  ReadExact(path, fd.get(), 8 + n, file.data_.data(), data_size);
  file.VerifyChecksums(text);
  return file;
}

void SafetensorsFile::VerifyChecksums(std::string_view header_text) {
  // The checksum entries are the file's business, not the caller's metadata.
  std::map<std::string, std::string, std::less<>> tensor_crcs;
  std::optional<std::string> header_crc;
  for (auto it = metadata_.begin(); it != metadata_.end();) {
    if (it->first.starts_with(kTensorCrcPrefix)) {
      tensor_crcs.emplace(it->first.substr(kTensorCrcPrefix.size()), it->second);
    } else if (it->first == kHeaderCrcKey) {
      header_crc = it->second;
    } else {
      ++it;
      continue;
    }
    it = metadata_.erase(it);
  }
  if (!header_crc && tensor_crcs.empty()) return;  // written before pbac stored checksums
  const size_t at = HeaderCrcPosition(header_text);
  if (!header_crc || at == std::string_view::npos) {
    Refuse(path_, "header checksum ({}) missing while the tensors have theirs: the header is "
                  "damaged", kHeaderCrcKey);
  }
  std::string zeroed(header_text);
  zeroed.replace(at, 8, kCrcPlaceholder);
  const std::string actual = fmt::format("{:08x}", Crc32Of(zeroed));
  if (*header_crc != actual) {
    Refuse(path_, "header checksum mismatch (the file says {}, its header gives {}): the header is "
                  "damaged", *header_crc, actual);
  }
  for (const std::string& name : names_) {
    const auto crc = tensor_crcs.find(name);
    if (crc == tensor_crcs.end()) Refuse(path_, "tensor '{}' has no checksum", name);
    const SafetensorsTensorInfo& info = tensors_.at(name);
    const std::string data_crc = fmt::format(
        "{:08x}", core::Crc32(std::span(data_).subspan(info.begin, info.end - info.begin)));
    if (crc->second != data_crc) {
      Refuse(path_, "tensor '{}': checksum mismatch (the file says {}, its data gives {}): the "
                    "tensor's data is damaged", name, crc->second, data_crc);
    }
    tensor_crcs.erase(crc);
  }
  if (!tensor_crcs.empty()) {
    Refuse(path_, "checksum for a tensor '{}' the file does not have", tensor_crcs.begin()->first);
  }
  checksummed_ = true;
}

const SafetensorsTensorInfo* SafetensorsFile::Find(std::string_view name) const {
  const auto it = tensors_.find(name);
  return it == tensors_.end() ? nullptr : &it->second;
}

void SafetensorsFile::ReadF32(std::string_view name, std::span<const int64_t> shape,
                              std::span<float> out) const {
  const SafetensorsTensorInfo* info = Find(name);
  if (info == nullptr) Refuse(path_, "missing tensor '{}'", name);
  if (info->dtype != "F32") {
    Refuse(path_, "tensor '{}' has dtype {}, expected F32", name, info->dtype);
  }
  if (!std::equal(shape.begin(), shape.end(), info->shape.begin(), info->shape.end())) {
    Refuse(path_, "tensor '{}' has shape {}, expected {}", name, ShapeText(info->shape),
           ShapeText(shape));
  }
  PBAC_CHECK(out.size_bytes() == info->end - info->begin,
             "ReadF32({}) into {} floats, the tensor has {} bytes", name, out.size(),
             info->end - info->begin);
  if (!out.empty()) std::memcpy(out.data(), data_.data() + info->begin, out.size_bytes());
}

}  // namespace pbac::modelio
