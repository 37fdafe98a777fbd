cmake_minimum_required(VERSION 3.20)
project(yieldscale VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(YS_WERROR "Treat warnings as errors (CI)" OFF)
option(YS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(YS_BENCHMARKS "Build the Google Benchmark targets" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(tomlplusplus REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)

# Warnings and sanitizers apply to the project's own targets only.
add_library(ys_options INTERFACE)
target_compile_options(ys_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow)
if(YS_WERROR)
  target_compile_options(ys_options INTERFACE -Werror)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports -Wrestrict inside libstdc++'s std::string operator+ at -O2/-O3, a false
  # positive fixed in GCC 13 (GCC bug 105329); it would break -Werror builds on Debian 12.
  target_compile_options(ys_options INTERFACE -Wno-restrict)
endif()
if(YS_SANITIZE)
  target_compile_options(ys_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                              -fno-sanitize-recover=undefined)
  target_link_options(ys_options INTERFACE -fsanitize=address,undefined)
  # Eigen picks its allocator from __SANITIZE_ADDRESS__: under ASan it switches to its own
  # offset-based aligned malloc, while the prebuilt libceres.a (no ASan) uses plain malloc/free.
  # Template code instantiated on both sides (BDCSVD in Ceres' covariance) then frees with one
  # and allocates with the other. glibc and ASan both return 16-byte aligned blocks, which is
  # all Eigen needs without -mavx, so keep the plain allocator everywhere.
  target_compile_definitions(ys_options INTERFACE EIGEN_MALLOC_ALREADY_ALIGNED=1)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # With sanitizers GCC reports -Wmaybe-uninitialized inside libstdc++ (std::regex,
    # std::function) that its own documentation warns may be spurious; it would break -Werror.
    target_compile_options(ys_options INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  # No -ffast-math: bitwise reproducibility and NaN checks depend on IEEE semantics.
  target_compile_options(ys_options INTERFACE -O3)
endif()

# Version and git revision are baked into one generated header, rewritten at every build (only
# when its text changes): see cmake/git_revision.cmake.
set(YS_VERSION_HEADER ${CMAKE_BINARY_DIR}/generated/yieldscale/version.h)
set(YS_VERSION_COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR}
    -DIN=${CMAKE_SOURCE_DIR}/cmake/version.h.in -DOUT=${YS_VERSION_HEADER}
    -DPROJECT_VERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/cmake/git_revision.cmake)
execute_process(COMMAND ${YS_VERSION_COMMAND})
add_custom_target(ys_version ALL COMMAND ${YS_VERSION_COMMAND} BYPRODUCTS ${YS_VERSION_HEADER}
                  COMMENT "Git revision for the version header")

# One library per stage; sources are the .cc files of its folder tree.
function(ys_library name dir)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${dir}/*.cc)
  add_library(${name} STATIC ${srcs})
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
  target_link_libraries(${name} PRIVATE ys_options)
  add_dependencies(${name} ys_version)
endfunction()

ys_library(ys_common common)

ys_library(ys_h5 h5)
target_link_libraries(ys_h5 PUBLIC HDF5::HDF5)

ys_library(ys_sim sim)
target_link_libraries(ys_sim PUBLIC Eigen3::Eigen ys_h5 PRIVATE tomlplusplus::tomlplusplus)

foreach(stage pipeline fits)
  file(GLOB_RECURSE stage_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${stage}/*.cc)
  if(stage_srcs)
    ys_library(ys_${stage} ${stage})
  endif()
endforeach()
if(TARGET ys_pipeline)
  target_link_libraries(ys_pipeline PUBLIC ys_h5 ys_common
                                    PRIVATE tomlplusplus::tomlplusplus Threads::Threads)
endif()
if(TARGET ys_fits)
  find_package(Ceres REQUIRED)
  target_link_libraries(ys_fits PUBLIC Ceres::ceres ys_common
                                PRIVATE Boost::program_options HDF5::HDF5)
endif()

find_package(nlohmann_json 3 REQUIRED)
ys_library(ys_reports reports)
target_link_libraries(ys_reports PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(ys_reports PRIVATE YS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

ys_library(ys_study study)
target_link_libraries(ys_study PUBLIC ys_sim PRIVATE tomlplusplus::tomlplusplus)

file(GLOB_RECURSE app_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/app/*.cc)
add_executable(yieldscale ${app_srcs})
add_dependencies(yieldscale ys_version)
target_link_libraries(yieldscale PRIVATE ys_study ys_reports ys_sim Boost::program_options
                                         nlohmann_json::nlohmann_json ys_options)
if(TARGET ys_pipeline)
  target_link_libraries(yieldscale PRIVATE ys_pipeline)
  if(EXISTS ${CMAKE_SOURCE_DIR}/pipeline/cli.h)
    target_compile_definitions(yieldscale PRIVATE YS_HAVE_PIPELINE)
  endif()
endif()
if(TARGET ys_fits)
  target_link_libraries(yieldscale PRIVATE ys_fits)
  if(EXISTS ${CMAKE_SOURCE_DIR}/fits/cli.h)
    target_compile_definitions(yieldscale PRIVATE YS_HAVE_FITS)
  endif()
endif()

enable_testing()
add_subdirectory(tests)
