// libFuzzer target: arbitrary bytes as a checkpoint file. CheckpointReader::Open and reading every
// section must either succeed or throw core::Error(kInputData/kIo); never crash, never allocate
// more than the file holds (ASan/UBSan report anything else).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "core/checkpoint_file.h"
#include "core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/pbac_fuzz_ckpt_" + std::to_string(::getpid()) + ".pbac";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  if (size > 0) std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    const pbac::core::CheckpointReader r = pbac::core::CheckpointReader::Open(path);
    for (const auto& s : r.sections()) {
      if (s.size > size) __builtin_trap();  // the header's claims are bounded by the file
      r.ReadAll(s.name);
    }
    r.VerifyAll();
  } catch (const pbac::core::Error& e) {
    if (e.kind() != pbac::core::ErrorKind::kInputData && e.kind() != pbac::core::ErrorKind::kIo) {
      __builtin_trap();
    }
  }
  return 0;
}
