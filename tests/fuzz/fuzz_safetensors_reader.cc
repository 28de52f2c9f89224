// libFuzzer target: arbitrary bytes as a safetensors file. SafetensorsFile::Read and reading every
// F32 tensor must either succeed or throw core::Error(kInputData/kIo); never crash, never allocate
// more than the file holds, never let a library exception escape (ASan/UBSan report the rest).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "modelio/safetensors_file.h"
#include "core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/pbac_fuzz_st_" + std::to_string(::getpid()) + ".safetensors";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  if (size > 0) std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    const pbac::modelio::SafetensorsFile file = pbac::modelio::SafetensorsFile::Read(path);
    for (const std::string& name : file.names()) {
      const pbac::modelio::SafetensorsTensorInfo* info = file.Find(name);
      if (info == nullptr || info->end - info->begin > size) __builtin_trap();
      if (info->dtype != "F32") continue;
      std::vector<float> values((info->end - info->begin) / sizeof(float));
      file.ReadF32(name, info->shape, values);
    }
  } catch (const pbac::core::Error& e) {
    if (e.kind() != pbac::core::ErrorKind::kInputData && e.kind() != pbac::core::ErrorKind::kIo) {
      __builtin_trap();
    }
  }
  return 0;
}
