// A headless OpenGL context for MuJoCo's renderer: no display, no window. EGL on Mesa's
// surfaceless platform first (libegl-mesa0), OSMesa (libosmesa6) where EGL cannot start one.
// PBAC_GL=egl or PBAC_GL=osmesa forces one of them.
//
//   render::GlContext gl = render::GlContext::Create();   // current on this thread
//
// Failure is core::Error(kIo) naming what failed and the Debian packages that provide it.
#pragma once

#include <memory>
#include <string>

namespace pbac::render {

class GlContext {
 public:
  static GlContext Create();
  GlContext(GlContext&&) noexcept;
  GlContext& operator=(GlContext&&) noexcept;
  ~GlContext();

  const std::string& backend() const { return backend_; }  // "egl" or "osmesa"

  struct Impl;  // the EGL or OSMesa handles (gl_context.cc)

 private:
  GlContext(std::unique_ptr<Impl> impl, std::string backend);
  std::unique_ptr<Impl> impl_;
  std::string backend_;
};

}  // namespace pbac::render
