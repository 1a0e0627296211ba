cmake_minimum_required(VERSION 3.18)

# deal.II's configuration sets compiler flags and targets; find it before project() as the
# deal.II manual recommends, so its compiler (with MPI) is used.
find_package(deal.II 9.4 REQUIRED HINTS ${DEAL_II_DIR} $ENV{DEAL_II_DIR})
deal_ii_initialize_cached_variables()

project(shard VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SHARD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SHARD_BUILD_TESTS "Build the test suite" ON)
option(SHARD_BUILD_BENCH "Build the benchmarks" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel IOXML)
find_package(MPI REQUIRED COMPONENTS CXX)

# Version and git revision for --version, refreshed at every build.
add_custom_target(shard_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DPROJECT_VERSION=${PROJECT_VERSION}
          -DOUTPUT=${CMAKE_BINARY_DIR}/generated/shard/base/version.h -P ${CMAKE_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/shard/base/version.h)

# The default example is compiled in, so `shard run` with no input always has it.
file(READ ${CMAKE_SOURCE_DIR}/examples/wave_bar/wave_bar.prm SHARD_DEFAULT_EXAMPLE)
configure_file(src/app/default_example.cc.in ${CMAKE_BINARY_DIR}/generated/default_example.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/examples/wave_bar/wave_bar.prm)
# So is the plot script of `shard study`, which writes it into each study's folder.
file(READ ${CMAKE_SOURCE_DIR}/scripts/plot-study SHARD_STUDY_PLOT_SCRIPT)
configure_file(src/app/study_plot_script.cc.in ${CMAKE_BINARY_DIR}/generated/study_plot_script.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/scripts/plot-study)

# The constitutive library needs Eigen only (no deal.II, no MPI): its own small target, so it
# builds in seconds and the single-point tests link nothing heavy.
file(GLOB_RECURSE SHARD_MATERIAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/materials/*.cc)
add_library(shard_materials ${SHARD_MATERIAL_SOURCES})
target_include_directories(shard_materials PUBLIC ${CMAKE_SOURCE_DIR}/include)
target_link_libraries(shard_materials PUBLIC Eigen3::Eigen)
target_compile_definitions(shard_materials PUBLIC SHARD_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_compile_options(shard_materials PRIVATE -Wall -Wextra -Wpedantic)
# deal.II's cached-variable set-up empties CMAKE_CXX_FLAGS_RELEASE (its targets get deal.II's
# flags from deal_ii_setup_target); targets without deal.II get the optimisation here.
set(SHARD_PLAIN_RELEASE_FLAGS $<$<CONFIG:Release>:-O2 -DNDEBUG> $<$<CONFIG:Debug>:-O0 -g>)
target_compile_options(shard_materials PUBLIC ${SHARD_PLAIN_RELEASE_FLAGS})
set_target_properties(shard_materials PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The explicit integrator and the error types: plain C++, shared by every model.
file(GLOB_RECURSE SHARD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/time/*.cc)
add_library(shard_core ${SHARD_CORE_SOURCES} ${CMAKE_SOURCE_DIR}/src/base/errors.cc)
target_include_directories(shard_core PUBLIC ${CMAKE_SOURCE_DIR}/include)
target_compile_options(shard_core PRIVATE -Wall -Wextra -Wpedantic)
target_compile_options(shard_core PUBLIC ${SHARD_PLAIN_RELEASE_FLAGS})
set_target_properties(shard_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The peridynamic core: Eigen only as well (it must not know FE or coupling).
file(GLOB_RECURSE SHARD_PD_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/pd/*.cc ${CMAKE_SOURCE_DIR}/src/contact/*.cc)
add_library(shard_pd ${SHARD_PD_SOURCES})
target_link_libraries(shard_pd PUBLIC shard_materials shard_core MPI::MPI_CXX)
target_compile_options(shard_pd PRIVATE -Wall -Wextra -Wpedantic)
# The bond loops gain 1.3x at -O3 over -O2 (bench/results/pd_throughput.txt); source-level options
# come after the -O2 the target inherits from shard_materials.
set_source_files_properties(${SHARD_PD_SOURCES} PROPERTIES COMPILE_OPTIONS $<$<CONFIG:Release>:-O3>)
set_target_properties(shard_pd PROPERTIES POSITION_INDEPENDENT_CODE ON)

file(GLOB_RECURSE SHARD_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cc)
list(FILTER SHARD_SOURCES EXCLUDE REGEX ".*/src/app/main\\.cc$")
list(FILTER SHARD_SOURCES EXCLUDE REGEX ".*/src/materials/.*")
list(FILTER SHARD_SOURCES EXCLUDE REGEX ".*/src/pd/.*")
list(FILTER SHARD_SOURCES EXCLUDE REGEX ".*/src/contact/.*")
list(FILTER SHARD_SOURCES EXCLUDE REGEX ".*/src/time/.*")
list(FILTER SHARD_SOURCES EXCLUDE REGEX ".*/src/base/errors\\.cc$")

add_library(shard_lib ${SHARD_SOURCES} ${CMAKE_BINARY_DIR}/generated/default_example.cc
                      ${CMAKE_BINARY_DIR}/generated/study_plot_script.cc)
target_include_directories(shard_lib PUBLIC
  ${CMAKE_SOURCE_DIR}/include ${CMAKE_BINARY_DIR}/generated)
add_dependencies(shard_lib shard_version)
deal_ii_setup_target(shard_lib)
target_link_libraries(shard_lib shard_pd shard_materials shard_core Eigen3::Eigen MPI::MPI_CXX ${VTK_LIBRARIES})
target_compile_options(shard_lib PRIVATE -Wall -Wextra -Wpedantic)
set_target_properties(shard_lib PROPERTIES OUTPUT_NAME shard)

if(SHARD_SANITIZE)
  foreach(t shard_materials shard_core shard_pd shard_lib)
    target_compile_options(${t} PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer)
    target_link_options(${t} PUBLIC -fsanitize=address,undefined)
  endforeach()
endif()

add_executable(shard src/app/main.cc)
deal_ii_setup_target(shard)
target_link_libraries(shard shard_lib)

if(SHARD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SHARD_BUILD_BENCH)
  add_subdirectory(bench)
endif()
