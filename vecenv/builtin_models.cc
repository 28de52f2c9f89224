#include "vecenv/builtin_models.h"

#include "core/error.h"

namespace pbac::vecenv {

std::string_view BuiltinModelXml(std::string_view file_name) {
  for (const ModelText& m : BuiltinModels()) {
    if (m.file_name == file_name) return m.xml;
  }
  PBAC_CHECK(false, "no built-in model file {} (vecenv/models/)", file_name);
  return {};
}

}  // namespace pbac::vecenv
