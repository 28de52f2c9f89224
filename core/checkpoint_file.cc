#include "core/checkpoint_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <limits>

#include "core/error.h"

namespace pbac::core {
namespace {

constexpr std::array<char, 8> kMagic = {'P', 'B', 'A', 'C', 'C', 'K', 'P', 'T'};
constexpr uint64_t kHeaderSize = 64;
constexpr uint64_t kEntrySize = 64;
constexpr size_t kNameBytes = 40;
constexpr size_t kHeaderCrcOffset = 60;
constexpr size_t kIoChunk = size_t{1} << 20;

// Little-endian field access (the format is little-endian on every host).
void Put32(std::byte* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::byte>(v >> (8 * i));
}
void Put64(std::byte* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::byte>(v >> (8 * i));
}
uint32_t Get32(const std::byte* p) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(p[i]) << (8 * i);
  return v;
}
uint64_t Get64(const std::byte* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(p[i]) << (8 * i);
  return v;
}

std::string PathText(const std::filesystem::path& path) { return path.string(); }

// An open file descriptor, closed on scope exit.
class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  // Closes now, reporting the error (close can report a delayed write error).
  int Close() {
    const int r = ::close(fd_);
    fd_ = -1;
    return r;
  }

 private:
  int fd_;
};

[[noreturn]] void FailWrite(const std::filesystem::path& path, int err, uint64_t needed) {
  if (IsOutOfSpace(err)) {
    Fail(ErrorKind::kIo, "no space left writing {}: {} (needed about {:.3g} MB)",
         PathText(path), std::strerror(err), static_cast<double>(needed) / 1e6);
  }
  Fail(ErrorKind::kIo, "cannot write {}: {}", PathText(path), std::strerror(err));
}

// Writes all of `bytes` or returns errno.
int WriteAll(int fd, std::span<const std::byte> bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd, bytes.data(), std::min(bytes.size(), kIoChunk));
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    bytes = bytes.subspan(static_cast<size_t>(n));
  }
  return 0;
}

// Reads exactly out.size() bytes at `offset`; returns the number read (short at end of file).
size_t ReadAt(int fd, uint64_t offset, std::span<std::byte> out, const std::filesystem::path& path) {
  size_t done = 0;
  while (done < out.size()) {
    const ssize_t n = ::pread(fd, out.data() + done, std::min(out.size() - done, kIoChunk),
                              static_cast<off_t>(offset + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      Fail(ErrorKind::kIo, "cannot read checkpoint {}: {}", PathText(path), std::strerror(errno));
    }
    if (n == 0) break;
    done += static_cast<size_t>(n);
  }
  return done;
}

Fd OpenForReading(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    Fail(ErrorKind::kIo, "cannot open checkpoint {}: {}", PathText(path), std::strerror(errno));
  }
  return Fd(fd);
}

void FsyncDirectory(const std::filesystem::path& dir, const std::filesystem::path& file) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0 || ::fsync(fd) != 0) {
    const int err = errno;
    if (fd >= 0) ::close(fd);
    Fail(ErrorKind::kIo, "cannot sync the folder of {}: {}", PathText(file),
         std::strerror(err));
  }
  ::close(fd);
}

}  // namespace

uint32_t Crc32(std::span<const std::byte> bytes, uint32_t crc) {
  uLong c = crc;
  while (!bytes.empty()) {
    const size_t n = std::min<size_t>(bytes.size(), std::numeric_limits<uInt>::max());
    c = ::crc32(c, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(n));
    bytes = bytes.subspan(n);
  }
  return static_cast<uint32_t>(c);
}

std::string SectionName(std::string_view prefix, std::string_view field) {
  std::string name(prefix);
  name += '.';
  name += field;
  return name;
}

void CheckpointWriter::AddSection(std::string_view name, std::span<const std::byte> bytes) {
  PBAC_CHECK(!name.empty() && name.size() <= kCheckpointMaxNameLength &&
                 name.find('\0') == std::string_view::npos,
             "checkpoint section name '{}' must have 1..{} bytes and no NUL", name,
             kCheckpointMaxNameLength);
  PBAC_CHECK(sections_.size() < kCheckpointMaxSections, "more than {} checkpoint sections",
             kCheckpointMaxSections);
  for (const Section& s : sections_) {
    PBAC_CHECK(s.name != name, "checkpoint section '{}' added twice", name);
  }
  sections_.push_back({std::string(name), bytes});
}

void CheckpointWriter::Add(std::string_view name, std::span<const std::byte> bytes) {
  AddSection(name, bytes);
}

void CheckpointWriter::AddCopy(std::string_view name, std::span<const std::byte> bytes) {
  copies_.emplace_back(bytes.begin(), bytes.end());
  AddSection(name, copies_.back());
}

uint64_t CheckpointWriter::FileSize() const {
  uint64_t size = kHeaderSize + kEntrySize * sections_.size();
  for (const Section& s : sections_) size += s.bytes.size();
  return size;
}

void CheckpointWriter::Commit(const std::filesystem::path& path) const {
  const uint64_t file_size = FileSize();
  const std::filesystem::path dir =
      path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  struct statvfs fs {};
  if (::statvfs(dir.c_str(), &fs) != 0) {
    Fail(ErrorKind::kIo, "cannot write {}: {}", PathText(path), std::strerror(errno));
  }
  const uint64_t available = static_cast<uint64_t>(fs.f_bavail) * fs.f_frsize;
  if (available < file_size) {
    Fail(ErrorKind::kIo,
         "not enough free space for checkpoint {}: it needs {:.1f} MB, {:.1f} MB are free",
         PathText(path), static_cast<double>(file_size) / 1e6,
         static_cast<double>(available) / 1e6);
  }

  // Header and table.
  std::vector<std::byte> head(kHeaderSize + kEntrySize * sections_.size());
  uint64_t offset = head.size();
  for (size_t i = 0; i < sections_.size(); ++i) {
    std::byte* e = head.data() + kHeaderSize + kEntrySize * i;
    std::memcpy(e, sections_[i].name.data(), sections_[i].name.size());
    Put64(e + 40, offset);
    Put64(e + 48, sections_[i].bytes.size());
    Put32(e + 56, Crc32(sections_[i].bytes));
    offset += sections_[i].bytes.size();
  }
  std::memcpy(head.data(), kMagic.data(), kMagic.size());
  Put32(head.data() + 8, kCheckpointFormatVersion);
  Put32(head.data() + 12, static_cast<uint32_t>(sections_.size()));
  Put64(head.data() + 16, file_size);
  Put64(head.data() + 24, kHeaderSize);
  Put32(head.data() + 32, Crc32(std::span(head).subspan(kHeaderSize)));
  Put32(head.data() + kHeaderCrcOffset,
        Crc32(std::span(head).first(kHeaderCrcOffset)));

  WriteFileAtomically(path, file_size, [&](int fd) {
    int err = WriteAll(fd, head);
    for (size_t i = 0; err == 0 && i < sections_.size(); ++i) err = WriteAll(fd, sections_[i].bytes);
    return err;
  });
}

void WriteFileAtomically(const std::filesystem::path& path, uint64_t size,
                         FunctionRef<int(int)> write) {
  const std::filesystem::path dir =
      path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  // Temp file in the same folder, so that the rename is atomic.
  const std::filesystem::path temp =
      dir / fmt::format(".{}.tmp.{}", path.filename().string(), ::getpid());
  Fd fd(::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (fd.get() < 0) {
    Fail(ErrorKind::kIo, "cannot write {}: {}", PathText(path), std::strerror(errno));
  }
  int err = write(fd.get());
  if (err == 0 && ::fsync(fd.get()) != 0) err = errno;
  if (fd.Close() != 0 && err == 0) err = errno;
  if (err == 0 && ::rename(temp.c_str(), path.c_str()) != 0) err = errno;
  if (err != 0) {
    ::unlink(temp.c_str());
    FailWrite(path, err, size);
  }
  FsyncDirectory(dir, path);
}

CheckpointReader CheckpointReader::Open(const std::filesystem::path& path) {
  const std::string name = PathText(path);
  Fd fd = OpenForReading(path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) {
    Fail(ErrorKind::kIo, "cannot read checkpoint {}: {}", name, std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) Fail(ErrorKind::kInputData, "checkpoint {} is not a regular file", name);
  const uint64_t actual = static_cast<uint64_t>(st.st_size);
  if (actual == 0) Fail(ErrorKind::kInputData, "checkpoint {} is empty", name);
  if (actual < kHeaderSize) {
    Fail(ErrorKind::kInputData, "checkpoint {} is truncated (header, expected {} bytes, found {})",
         name, kHeaderSize, actual);
  }
  std::array<std::byte, kHeaderSize> h{};
  if (ReadAt(fd.get(), 0, h, path) != kHeaderSize) {
    Fail(ErrorKind::kInputData, "checkpoint {} is truncated (header)", name);
  }
  if (std::memcmp(h.data(), kMagic.data(), kMagic.size()) != 0) {
    Fail(ErrorKind::kInputData, "{} is not a pbac checkpoint (its first bytes are not PBACCKPT)",
         name);
  }
  if (Get32(h.data() + kHeaderCrcOffset) != Crc32(std::span(h).first(kHeaderCrcOffset))) {
    Fail(ErrorKind::kInputData, "checkpoint {} is damaged (header CRC mismatch)", name);
  }
  const uint32_t version = Get32(h.data() + 8);
  if (version != kCheckpointFormatVersion) {
    Fail(ErrorKind::kInputData, "checkpoint {} has format version {}, this pbac reads version {} ({})",
         name, version, kCheckpointFormatVersion,
         version > kCheckpointFormatVersion ? "written by a newer pbac" : "too old");
  }
  const uint32_t count = Get32(h.data() + 12);
  const uint64_t declared = Get64(h.data() + 16);
  if (count > kCheckpointMaxSections || Get64(h.data() + 24) != kHeaderSize ||
      declared < kHeaderSize + kEntrySize * count) {
    Fail(ErrorKind::kInputData, "checkpoint {} is damaged (header fields out of range)", name);
  }
  const uint64_t table_end = kHeaderSize + kEntrySize * count;
  if (actual < table_end) {
    Fail(ErrorKind::kInputData,
         "checkpoint {} is truncated (section table, expected {} bytes, found {})", name, declared,
         actual);
  }
  std::vector<std::byte> table(kEntrySize * count);
  if (ReadAt(fd.get(), kHeaderSize, table, path) != table.size()) {
    Fail(ErrorKind::kInputData, "checkpoint {} is truncated (section table)", name);
  }
  if (Get32(h.data() + 32) != Crc32(table)) {
    Fail(ErrorKind::kInputData, "checkpoint {} is damaged (section table CRC mismatch)", name);
  }

  CheckpointReader r;
  r.path_ = path;
  r.file_size_ = declared;
  uint64_t expected_offset = table_end;
  for (uint32_t i = 0; i < count; ++i) {
    const std::byte* e = table.data() + kEntrySize * i;
    const auto* chars = reinterpret_cast<const char*>(e);
    const size_t len = strnlen(chars, kNameBytes);
    SectionInfo s{std::string(chars, len), Get64(e + 40), Get64(e + 48), Get32(e + 56)};
    const bool padded = std::all_of(e + len, e + kNameBytes, [](std::byte b) { return b == std::byte{0}; });
    if (len == 0 || len == kNameBytes || !padded || Get32(e + 60) != 0 || r.Has(s.name)) {
      Fail(ErrorKind::kInputData, "checkpoint {} is damaged (section table entry {})", name, i);
    }
    if (s.offset != expected_offset || s.size > declared - s.offset) {
      Fail(ErrorKind::kInputData,
           "checkpoint {} is damaged (section '{}' claims bytes {}..{} of a {}-byte file)", name,
           s.name, s.offset, s.offset + std::min(s.size, declared), declared);
    }
    expected_offset = s.offset + s.size;
    r.sections_.push_back(std::move(s));
  }
  if (expected_offset != declared) {
    Fail(ErrorKind::kInputData, "checkpoint {} is damaged (sections end at byte {}, file size {})",
         name, expected_offset, declared);
  }
  if (actual < declared) {
    const auto cut = std::find_if(r.sections_.begin(), r.sections_.end(),
                                  [&](const SectionInfo& s) { return s.offset + s.size > actual; });
    Fail(ErrorKind::kInputData, "checkpoint {} is truncated (section '{}', expected {} bytes, found {})",
         name, cut->name, declared, actual);
  }
  if (actual > declared) {
    Fail(ErrorKind::kInputData, "checkpoint {} is damaged ({} bytes after its declared end)", name,
         actual - declared);
  }
  return r;
}

bool CheckpointReader::Has(std::string_view name) const {
  return std::any_of(sections_.begin(), sections_.end(),
                     [&](const SectionInfo& s) { return s.name == name; });
}

const CheckpointReader::SectionInfo& CheckpointReader::Section(std::string_view name) const {
  for (const SectionInfo& s : sections_) {
    if (s.name == name) return s;
  }
  Fail(ErrorKind::kInputData, "checkpoint {} has no section '{}'", PathText(path_), name);
}

void CheckpointReader::Read(std::string_view name, std::span<std::byte> out) const {
  const SectionInfo& s = Section(name);
  if (out.size() != s.size) {
    Fail(ErrorKind::kInputData, "checkpoint {}: section '{}' has {} bytes, expected {}",
         PathText(path_), name, s.size, out.size());
  }
  Fd fd = OpenForReading(path_);
  if (ReadAt(fd.get(), s.offset, out, path_) != out.size()) {
    Fail(ErrorKind::kInputData, "checkpoint {} is truncated (section '{}')", PathText(path_), name);
  }
  if (Crc32(out) != s.crc) {
    Fail(ErrorKind::kInputData, "checkpoint {} is damaged (section '{}' CRC mismatch)",
         PathText(path_), name);
  }
}

void CheckpointReader::VerifyAll() const {
  Fd fd = OpenForReading(path_);
  std::vector<std::byte> chunk(kIoChunk);
  for (const SectionInfo& s : sections_) {
    uint32_t crc = 0;
    for (uint64_t done = 0; done < s.size;) {
      const size_t n = static_cast<size_t>(std::min<uint64_t>(kIoChunk, s.size - done));
      if (ReadAt(fd.get(), s.offset + done, std::span(chunk).first(n), path_) != n) {
        Fail(ErrorKind::kInputData, "checkpoint {} is truncated (section '{}')", PathText(path_),
             s.name);
      }
      crc = Crc32(std::span(chunk).first(n), crc);
      done += n;
    }
    if (crc != s.crc) {
      Fail(ErrorKind::kInputData, "checkpoint {} is damaged (section '{}' CRC mismatch)",
           PathText(path_), s.name);
    }
  }
}

std::vector<std::byte> CheckpointReader::ReadAll(std::string_view name) const {
  std::vector<std::byte> out(Section(name).size);
  Read(name, out);
  return out;
}

}  // namespace pbac::core
