include(GoogleTest)

# One test executable per folder; each test is labelled with its folder name so that
# `ctest -L unit` (fast) or `ctest -L physics` can be run alone.
set(YS_TEST_DATA_DIR ${CMAKE_SOURCE_DIR}/data)
function(ys_test_folder folder libs)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cc)
  if(NOT srcs)
    return()
  endif()
  set(target ys_test_${folder})
  add_executable(${target} ${srcs})
  target_link_libraries(${target} PRIVATE ${libs} GTest::gtest_main GTest::gmock ys_options)
  target_compile_definitions(${target} PRIVATE
    YS_TEST_DATA_DIR="${YS_TEST_DATA_DIR}"
    YS_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    YS_BINARY="$<TARGET_FILE:yieldscale>")
  add_dependencies(${target} yieldscale)
  gtest_discover_tests(${target} PROPERTIES LABELS ${folder} DISCOVERY_TIMEOUT 60)
endfunction()

ys_test_folder(unit "ys_sim")
ys_test_folder(physics "ys_sim")
ys_test_folder(io "ys_sim")
ys_test_folder(e2e "ys_sim")
ys_test_folder(study "ys_study;ys_sim")
if(TARGET ys_pipeline)
  ys_test_folder(pipeline "ys_pipeline;ys_sim")
endif()

if(YS_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_custom_target(benchmarks)
  file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cc)
  foreach(src ${bench_srcs})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} EXCLUDE_FROM_ALL ${src})
    target_link_libraries(${name} PRIVATE ys_sim benchmark::benchmark ys_options)
    add_dependencies(benchmarks ${name})
  endforeach()
endif()
