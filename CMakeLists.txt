cmake_minimum_required(VERSION 3.20)
project(pbac VERSION 0.1.0 LANGUAGES C CXX)

# ---- options -------------------------------------------------------------------------------------
option(PBAC_BUILD_TESTS "Build the ctest suite" ON)
option(PBAC_BUILD_BENCH "Build the google-benchmark micro-benchmarks" ON)
option(PBAC_ENABLE_AVX2 "Compile the AVX2/FMA variants of hot translation units" ON)
option(PBAC_ENABLE_AVX512 "Compile the AVX-512 variants of hot translation units (needs AVX2)" ON)
option(PBAC_NATIVE "Compile everything with -march=native (local runs only; binary not portable)" OFF)
option(PBAC_WERROR "Treat warnings as errors" OFF)
option(PBAC_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; ASan + UBSan everywhere)" OFF)
option(PBAC_PYTHON "Build the Python package (python/; needs pybind11-dev and python3-dev)" ON)
set(PBAC_SANITIZE "" CACHE STRING "Sanitizer for every target: address, thread, undefined or empty")

if(PBAC_ENABLE_AVX512 AND NOT PBAC_ENABLE_AVX2)
  message(FATAL_ERROR "PBAC_ENABLE_AVX512=ON needs PBAC_ENABLE_AVX2=ON")
endif()
# Every target sees which ISA variants the build has (core::ActiveIsa() never picks a missing one).
add_compile_definitions($<$<BOOL:${PBAC_ENABLE_AVX2}>:PBAC_HAVE_AVX2=1>
                        $<$<BOOL:${PBAC_ENABLE_AVX512}>:PBAC_HAVE_AVX512=1>)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(PBAC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PBAC_FUZZ=ON needs clang (-DCMAKE_CXX_COMPILER=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(PbacHelpers)

# ---- dependencies: Debian 12 packages only (scripts/install_deps.sh), never downloaded ----------
find_package(mujoco 2.2 REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenMP REQUIRED)
find_package(dnnl 2.6 REQUIRED CONFIG)  # oneDNN: the kernels' GEMM (kernels/gemm.h)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(spdlog REQUIRED)
find_path(RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)
find_package(ZLIB REQUIRED)  # CRC-32 of checkpoint sections
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-256 of a user's model file
if(PBAC_PYTHON)
  # Debian's interpreter (/usr/bin/python3), whatever python3 comes first on PATH (a pip build
  # passes its own with -DPython3_EXECUTABLE).
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.10 CONFIG REQUIRED)
endif()
if(PBAC_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(PBAC_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

# ---- modules, in dependency order: core <- kernels <- agents <- train; core <- vecenv <- train;
# core <- plot (PNG figures, used by the modules above) ------------------------------------------
add_subdirectory(core)
add_subdirectory(kernels)
add_subdirectory(vecenv)
add_subdirectory(provenance)  # what produced a result (run folders, benchmarks)
add_subdirectory(plot)    # PNG figures (matplotlib)
add_subdirectory(render)  # headless MuJoCo rendering and video files (pbac render)
add_subdirectory(agents)
add_subdirectory(modelio)  # safetensors export / import of an agent
add_subdirectory(run)    # one run around its loop (pbac train), sweeps (pbac sweep)
add_subdirectory(report) # pbac report: statistics, tables, figures
add_subdirectory(bench)  # pbac_bench_lib (for pbac-bench) always; the micro-benchmarks if PBAC_BUILD_BENCH
add_subdirectory(apps)
if(PBAC_PYTHON)
  add_subdirectory(python) # the Python package over vecenv
endif()
if(PBAC_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(PBAC_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
