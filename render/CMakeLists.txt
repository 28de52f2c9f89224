# pbac::render: headless MuJoCo rendering (EGL or OSMesa from Debian's Mesa) and video files
# (Debian's FFmpeg libraries), for pbac render. Depends on core and MuJoCo only.
find_package(PkgConfig REQUIRED)
pkg_check_modules(PBAC_FFMPEG REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale)
# EGL and OSMesa: their headers only; the libraries are opened at run time (gl_context.cc).
pkg_check_modules(PBAC_OSMESA REQUIRED osmesa)
find_path(PBAC_EGL_INCLUDE_DIR EGL/egl.h REQUIRED)
add_library(pbac_render STATIC gl_context.cc scene_renderer.cc video_writer.cc)
add_library(pbac::render ALIAS pbac_render)
target_link_libraries(pbac_render PUBLIC pbac::core mujoco::mujoco
                      PRIVATE PkgConfig::PBAC_FFMPEG ${CMAKE_DL_LIBS})
target_include_directories(pbac_render PRIVATE ${PBAC_OSMESA_INCLUDE_DIRS} ${PBAC_EGL_INCLUDE_DIR})
pbac_set_warnings(pbac_render)
