cmake_minimum_required(VERSION 3.20)
# The version lives here only; pyproject.toml reads it with a regex.
project(quadpath VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

# ccache, when present, makes a rebuild of unchanged sources (a second `pip install .`, scripts/test.sh again)
# take seconds; a launcher the user chose wins.
find_program(QUADPATH_CCACHE ccache)
if(QUADPATH_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${QUADPATH_CCACHE})
endif()

option(QUADPATH_BUILD_TESTS "Build the GoogleTest suite" OFF)
if(SKBUILD)
  set(_quadpath_python_default ON)
else()
  set(_quadpath_python_default OFF)
endif()
option(QUADPATH_BUILD_PYTHON "Build the pybind11 module _core" ${_quadpath_python_default})
option(QUADPATH_BUILD_APPS "Build the LCM executables (quadpath-node, ...)" ON)
option(QUADPATH_WERROR "Treat warnings as errors on quadpath's own targets" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# JSON for the QGroundControl .plan reader (cpp/src/core/waypoints.cpp only; header-only, never installed or exported).
find_package(nlohmann_json 3 REQUIRED)
include(GNUInstallDirs)
# Where the devel component (headers, libquadpath_core.a, the CMake package) goes, below the install prefix: in
# a wheel, quadpath/cmake_prefix/ inside the package (quadpath.cmake_prefix() prints it), never include/ and lib/
# at the top of site-packages; under plain `cmake --install`, the prefix itself.
if(SKBUILD)
  set(QUADPATH_DEVEL_INCLUDEDIR quadpath/cmake_prefix/include)
  set(QUADPATH_DEVEL_LIBDIR quadpath/cmake_prefix/lib)  # lib, never lib64: quadpath.cmake_prefix() looks there
else()
  set(QUADPATH_DEVEL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR})
  set(QUADPATH_DEVEL_LIBDIR ${CMAKE_INSTALL_LIBDIR})
endif()

# Warnings for quadpath's own targets only (never for consumers).
add_library(quadpath_warnings INTERFACE)
target_compile_options(quadpath_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${QUADPATH_WERROR}>:-Werror>)

# ---- the library, in folders by layer (docs/architecture.md): core < models < sim, energy; core < policy.
#      The math. No I/O, clocks, threads, LCM or pybind11 in here (tests/python/test_architecture.py). ----
set(QUADPATH_CORE_SOURCES
  cpp/src/core/controller.cpp
  cpp/src/core/frames.cpp
  cpp/src/core/kinematics.cpp
  cpp/src/core/path.cpp
  cpp/src/core/path_spec.cpp
  cpp/src/core/speed_profile.cpp
  cpp/src/core/waypoints.cpp
  cpp/src/models/adaptation.cpp
  cpp/src/models/battery.cpp
  cpp/src/models/dead_reckoning.cpp
  cpp/src/models/model_spec.cpp
  cpp/src/models/navdata.cpp
  cpp/src/models/power.cpp
  cpp/src/models/vehicle.cpp
  cpp/src/models/vehicle_models.cpp
  cpp/src/sim/simulation_setup.cpp
  cpp/src/sim/simulator.cpp
  cpp/src/energy/battery_estimator.cpp
  cpp/src/energy/energy_profile.cpp
  cpp/src/energy/energy_reserve.cpp
  cpp/src/policy/bridge_policy.cpp
  cpp/src/policy/command_policy.cpp
  cpp/src/policy/path_switch_policy.cpp)
add_library(quadpath_core STATIC ${QUADPATH_CORE_SOURCES})
add_library(quadpath::core ALIAS quadpath_core)
set_target_properties(quadpath_core PROPERTIES EXPORT_NAME core OUTPUT_NAME quadpath_core)
target_include_directories(quadpath_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:${QUADPATH_DEVEL_INCLUDEDIR}>
  # The library's own internals (cpp/src/common/validation.hpp as "common/validation.hpp"), never installed.
  PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_link_libraries(quadpath_core PUBLIC Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:quadpath_warnings> $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
# Eigen's run-time malloc check, switched on for the library itself inside the build tree, so the
# allocation tests catch any dynamic Eigen allocation in update(). Installed consumers do not get it.
target_compile_definitions(quadpath_core PUBLIC $<BUILD_INTERFACE:EIGEN_RUNTIME_NO_MALLOC>)
# Position-independent code lets another library interpose any exported function, so GCC would not inline the
# core's own public functions into each other (the simulator's 1 kHz step is a chain of them: Battery::step_power
# -> current_for_power, advance -> cell_ocv, ...). The core promises no such interposition.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(quadpath_core PRIVATE -fno-semantic-interposition)
endif()
# No errno from libm in the core (it never reads errno): sqrt becomes one instruction instead of a call with a
# NaN check; results are unchanged.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(quadpath_core PRIVATE -fno-math-errno)
endif()


# ---- Python module ----
if(QUADPATH_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core bindings/module.cpp bindings/bind_core.cpp bindings/bind_paths.cpp bindings/bind_sim.cpp
    bindings/bind_timing.cpp bindings/bind_energy.cpp bindings/bind_frames.cpp bindings/bind_battery_estimator.cpp)
  target_link_libraries(_core PRIVATE quadpath_core quadpath_warnings)
  # The module is link-time optimised with the core it links (pybind11 already links it with -flto; the core's
  # objects must carry LTO code too), so the simulator's 1 kHz step inlines across vehicle.cpp, power.cpp and
  # battery.cpp. The installed static library stays plain object code.
  include(CheckIPOSupported)
  check_ipo_supported(RESULT _quadpath_ipo LANGUAGES CXX)
  if(_quadpath_ipo AND SKBUILD)
    set_property(TARGET quadpath_core PROPERTY INTERPROCEDURAL_OPTIMIZATION ON)
    # The wheel installs this library for C++ users too (the devel component): fat objects carry machine code
    # beside the LTO code, so any compiler and linker can link it, not only this GCC with -flto.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(quadpath_core PRIVATE -ffat-lto-objects)
    endif()
  endif()
  target_compile_definitions(_core PRIVATE QUADPATH_VERSION="${PROJECT_VERSION}")
  install(TARGETS _core LIBRARY DESTINATION quadpath COMPONENT python)
endif()

# ---- apps (LCM node, simulated vehicle): own their clocks and sockets ----
if(QUADPATH_BUILD_APPS AND EXISTS ${PROJECT_SOURCE_DIR}/cpp/apps/CMakeLists.txt)
  add_subdirectory(cpp/apps)
endif()

# ---- tests ----
if(QUADPATH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  # Asserts stay on in the test build so Eigen's malloc check (eigen_assert) is live inside the library.
  target_compile_options(quadpath_core PUBLIC $<BUILD_INTERFACE:-UNDEBUG>)
  add_executable(quadpath_tests
    tests/cpp/adaptation_test.cpp
    tests/cpp/alloc_counter.cpp
    tests/cpp/battery_estimator_test.cpp
    tests/cpp/battery_test.cpp
    tests/cpp/bridge_policy_test.cpp
    tests/cpp/command_policy_test.cpp
    tests/cpp/controller_test.cpp
    tests/cpp/dead_reckoning_test.cpp
    tests/cpp/frames_test.cpp
    tests/cpp/energy_profile_test.cpp
    tests/cpp/energy_reserve_test.cpp
    tests/cpp/kinematics_test.cpp
    tests/cpp/model_spec_test.cpp
    tests/cpp/navdata_test.cpp
    tests/cpp/path_spec_test.cpp
    tests/cpp/path_switch_policy_test.cpp
    tests/cpp/path_test.cpp
    tests/cpp/power_test.cpp
    tests/cpp/simulation_setup_test.cpp
    tests/cpp/simulator_test.cpp
    tests/cpp/speed_profile_test.cpp
    tests/cpp/vehicle_models_test.cpp
    tests/cpp/vehicle_test.cpp
    tests/cpp/waypoints_test.cpp)
  target_link_libraries(quadpath_tests PRIVATE quadpath_core quadpath_warnings GTest::gtest GTest::gtest_main)
  include(GoogleTest)
  gtest_discover_tests(quadpath_tests DISCOVERY_TIMEOUT 60)
endif()

# ---- install: headers, library and a CMake package for find_package(quadpath) ----
set(_quadpath_cmake_dir ${QUADPATH_DEVEL_LIBDIR}/cmake/quadpath)
install(DIRECTORY cpp/include/quadpath DESTINATION ${QUADPATH_DEVEL_INCLUDEDIR} COMPONENT devel)
install(TARGETS quadpath_core EXPORT quadpathTargets
  ARCHIVE DESTINATION ${QUADPATH_DEVEL_LIBDIR} COMPONENT devel)
install(EXPORT quadpathTargets NAMESPACE quadpath:: FILE quadpathTargets.cmake
  DESTINATION ${_quadpath_cmake_dir} COMPONENT devel)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/quadpathConfig.cmake.in
  ${PROJECT_BINARY_DIR}/quadpathConfig.cmake INSTALL_DESTINATION ${_quadpath_cmake_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/quadpathConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/quadpathConfig.cmake ${PROJECT_BINARY_DIR}/quadpathConfigVersion.cmake
  DESTINATION ${_quadpath_cmake_dir} COMPONENT devel)
