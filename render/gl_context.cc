#include "render/gl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <cstdlib>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"

namespace pbac::render {

// EGL and OSMesa are opened at run time (dlopen), not linked: pbac starts on machines without
// Mesa, says which package is missing, and only the library of the context in use is loaded.
// That matters: MuJoCo's GL loader takes its functions from libEGL whenever libEGL is loaded in
// the process, so an OSMesa context works only if libEGL was never loaded.
struct GlContext::Impl {
  void* egl_library = nullptr;
  void* osmesa_library = nullptr;
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext egl = EGL_NO_CONTEXT;
  OSMesaContext osmesa = nullptr;
  // OSMesa renders into a caller-owned colour buffer; MuJoCo draws into its own framebuffer
  // object, so a 1 x 1 one is enough.
  std::vector<unsigned char> osmesa_buffer = std::vector<unsigned char>(4);

  template <typename F>
  F Egl(const char* name) const { return reinterpret_cast<F>(dlsym(egl_library, name)); }
  template <typename F>
  F Osmesa(const char* name) const { return reinterpret_cast<F>(dlsym(osmesa_library, name)); }

  ~Impl() {
    if (egl != EGL_NO_CONTEXT) {
      Egl<PFNEGLMAKECURRENTPROC>("eglMakeCurrent")(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      Egl<PFNEGLDESTROYCONTEXTPROC>("eglDestroyContext")(display, egl);
    }
    if (display != EGL_NO_DISPLAY) Egl<PFNEGLTERMINATEPROC>("eglTerminate")(display);
    if (osmesa != nullptr) {
      Osmesa<void (*)(OSMesaContext)>("OSMesaDestroyContext")(osmesa);
    }
  }
};

namespace {

// An EGL context on Mesa's surfaceless platform; false with `why` otherwise.
bool StartEgl(GlContext::Impl& g, std::string& why) {
  g.egl_library = dlopen("libEGL.so.1", RTLD_NOW | RTLD_GLOBAL);
  if (g.egl_library == nullptr) {
    why = "libEGL.so.1 is not installed";
    return false;
  }
  const auto get_proc = g.Egl<PFNEGLGETPROCADDRESSPROC>("eglGetProcAddress");
  const auto get_error = g.Egl<PFNEGLGETERRORPROC>("eglGetError");
  const auto get_platform_display = get_proc == nullptr ? nullptr
      : reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(get_proc("eglGetPlatformDisplayEXT"));
  if (get_platform_display == nullptr || get_error == nullptr) {
    why = "EGL has no eglGetPlatformDisplayEXT";
    return false;
  }
  g.display = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  EGLint major = 0, minor = 0;
  if (g.display == EGL_NO_DISPLAY ||
      g.Egl<PFNEGLINITIALIZEPROC>("eglInitialize")(g.display, &major, &minor) != EGL_TRUE) {
    why = fmt::format("eglInitialize failed (EGL error 0x{:x})", get_error());
    g.display = EGL_NO_DISPLAY;
    return false;
  }
  if (g.Egl<PFNEGLBINDAPIPROC>("eglBindAPI")(EGL_OPENGL_API) != EGL_TRUE) {
    why = "EGL cannot bind desktop OpenGL";
    return false;
  }
  g.egl = g.Egl<PFNEGLCREATECONTEXTPROC>("eglCreateContext")(g.display, EGL_NO_CONFIG_KHR,
                                                            EGL_NO_CONTEXT, nullptr);
  if (g.egl == EGL_NO_CONTEXT ||
      g.Egl<PFNEGLMAKECURRENTPROC>("eglMakeCurrent")(g.display, EGL_NO_SURFACE, EGL_NO_SURFACE,
                                                    g.egl) != EGL_TRUE) {
    why = fmt::format("no surfaceless EGL context (EGL error 0x{:x})", get_error());
    return false;
  }
  return true;
}

bool StartOsmesa(GlContext::Impl& g, std::string& why) {
  g.osmesa_library = dlopen("libOSMesa.so.8", RTLD_NOW | RTLD_GLOBAL);
  if (g.osmesa_library == nullptr) {
    why = "libOSMesa.so.8 is not installed";
    return false;
  }
  const auto create = g.Osmesa<OSMesaContext (*)(GLenum, GLint, GLint, GLint, OSMesaContext)>(
      "OSMesaCreateContextExt");
  const auto make_current =
      g.Osmesa<GLboolean (*)(OSMesaContext, void*, GLenum, GLsizei, GLsizei)>("OSMesaMakeCurrent");
  if (create == nullptr || make_current == nullptr) {
    why = "libOSMesa lacks OSMesaCreateContextExt";
    return false;
  }
  g.osmesa = create(OSMESA_RGBA, 24, 8, 0, nullptr);
  if (g.osmesa == nullptr ||
      make_current(g.osmesa, g.osmesa_buffer.data(), GL_UNSIGNED_BYTE, 1, 1) != GL_TRUE) {
    why = "OSMesa could not create a context";
    return false;
  }
  return true;
}

}  // namespace

GlContext::GlContext(std::unique_ptr<Impl> impl, std::string backend)
    : impl_(std::move(impl)), backend_(std::move(backend)) {}
GlContext::GlContext(GlContext&&) noexcept = default;
GlContext& GlContext::operator=(GlContext&&) noexcept = default;
GlContext::~GlContext() = default;

GlContext GlContext::Create() {
  const char* forced = std::getenv("PBAC_GL");
  const std::string_view choice = forced != nullptr ? forced : "";
  if (!choice.empty() && choice != "egl" && choice != "osmesa") {
    core::Fail(core::ErrorKind::kUsage, "PBAC_GL = \"{}\": expected egl or osmesa", choice);
  }
  std::string egl_why, osmesa_why;
  if (choice != "osmesa") {
    auto impl = std::make_unique<Impl>();
    if (StartEgl(*impl, egl_why)) return {std::move(impl), "egl"};
    const bool loaded = impl->egl_library != nullptr;
    void* library = impl->egl_library;
    impl.reset();
    if (loaded) dlclose(library);
  }
  if (choice != "egl") {
    if (dlopen("libEGL.so.1", RTLD_NOW | RTLD_NOLOAD) != nullptr) {
      // Still resident after the failed EGL attempt: MuJoCo would load its GL functions from it.
      osmesa_why = "not usable in a process that loaded libEGL (run with PBAC_GL=osmesa)";
    } else {
      auto impl = std::make_unique<Impl>();
      if (StartOsmesa(*impl, osmesa_why)) return {std::move(impl), "osmesa"};
    }
  }
  core::Fail(core::ErrorKind::kIo,
             "no headless OpenGL: {}{}{}; install Mesa's libegl-mesa0 and libgl1-mesa-dri (EGL) "
             "or libosmesa6 (OSMesa)",
             egl_why.empty() ? "" : "EGL: " + egl_why, !egl_why.empty() && !osmesa_why.empty() ? "; " : "",
             osmesa_why.empty() ? "" : "OSMesa: " + osmesa_why);
}

}  // namespace pbac::render
