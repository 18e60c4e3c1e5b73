# The edge of quadpath: executables that own a clock, a socket or a file (conventions.md).
# LCM comes from the system (Debian: liblcm-dev + liblcm-bin). The PyPI lcm wheel's CMake config is
# deliberately not used: its lcm-static target needs a GLib2::glib target that it does not define.

# ---- liblcm: pkg-config first, else the headers and library directly ----
# Debian's lcm.pc requires glib-2.0.pc, which only libglib2.0-dev installs; liblcm-dev does not pull it
# in, so on a fresh machine pkg-config fails and the direct search below is what finds liblcm.
find_package(PkgConfig QUIET)
if(PKG_CONFIG_FOUND)
  pkg_check_modules(LCM QUIET IMPORTED_TARGET lcm)
endif()
add_library(quadpath_lcm INTERFACE)
if(TARGET PkgConfig::LCM)
  target_link_libraries(quadpath_lcm INTERFACE PkgConfig::LCM)
  set(QUADPATH_LCM_FOUND_BY "pkg-config (lcm ${LCM_VERSION})")
else()
  # NO_CMAKE_PATH/NO_CMAKE_ENVIRONMENT_PATH: skip CMAKE_PREFIX_PATH, which under scikit-build-core points
  # into site-packages, where the lcm wheel keeps another liblcm.so and lcm.h of a different version.
  find_path(LCM_INCLUDE_DIR lcm/lcm.h HINTS ${LCM_ROOT}/include NO_CMAKE_PATH NO_CMAKE_ENVIRONMENT_PATH)
  find_library(LCM_LIBRARY NAMES lcm HINTS ${LCM_ROOT}/lib NO_CMAKE_PATH NO_CMAKE_ENVIRONMENT_PATH)
  if(NOT LCM_INCLUDE_DIR OR NOT LCM_LIBRARY)
    message(FATAL_ERROR "quadpath apps need liblcm (Debian: apt-get install liblcm-dev liblcm-bin), "
                        "or set LCM_ROOT, or configure with -DQUADPATH_BUILD_APPS=OFF")
  endif()
  target_include_directories(quadpath_lcm INTERFACE ${LCM_INCLUDE_DIR})
  target_link_libraries(quadpath_lcm INTERFACE ${LCM_LIBRARY})
  set(QUADPATH_LCM_FOUND_BY "${LCM_LIBRARY}")
endif()
message(STATUS "quadpath apps: liblcm from ${QUADPATH_LCM_FOUND_BY}")

# ---- lcm-gen: Debian's first (it matches the Debian headers), else whatever is on PATH ----
find_program(QUADPATH_LCM_GEN NAMES lcm-gen HINTS /usr/bin NO_CMAKE_PATH NO_CMAKE_ENVIRONMENT_PATH)
if(NOT QUADPATH_LCM_GEN)
  message(FATAL_ERROR "lcm-gen not found (Debian: apt-get install liblcm-bin)")
endif()
message(STATUS "quadpath apps: lcm-gen ${QUADPATH_LCM_GEN}")

# ---- the message types: C++ headers and the Python package, generated into the build tree only ----
set(QUADPATH_LCM_TYPES battery_state_t controller_status_t path_t vehicle_state_t velocity_command_t)
set(QUADPATH_LCM_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/lcmgen)
set(QUADPATH_LCM_FILES "")
set(QUADPATH_MSGS_OUTPUTS ${QUADPATH_LCM_GEN_DIR}/python/quadpath_msgs/__init__.py
    ${QUADPATH_LCM_GEN_DIR}/cpp/quadpath_msgs/channels.hpp ${QUADPATH_LCM_GEN_DIR}/python/quadpath_msgs/channels.py)
foreach(type_name ${QUADPATH_LCM_TYPES})
  list(APPEND QUADPATH_LCM_FILES ${PROJECT_SOURCE_DIR}/lcm_types/${type_name}.lcm)
  list(APPEND QUADPATH_MSGS_OUTPUTS ${QUADPATH_LCM_GEN_DIR}/cpp/quadpath_msgs/${type_name}.hpp
       ${QUADPATH_LCM_GEN_DIR}/python/quadpath_msgs/${type_name}.py)
endforeach()
# The channel names: `// @channel NAME = CHANNEL` lines of the .lcm files (cmake/lcm_channels.cmake).
list(JOIN QUADPATH_LCM_FILES "|" QUADPATH_LCM_FILES_JOINED)
add_custom_command(
  OUTPUT ${QUADPATH_MSGS_OUTPUTS}
  # lcm-gen appends to an existing __init__.py: start clean so a removed type does not linger.
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${QUADPATH_LCM_GEN_DIR}
  COMMAND ${QUADPATH_LCM_GEN} --cpp --cpp-hpath ${QUADPATH_LCM_GEN_DIR}/cpp
          --python --ppath ${QUADPATH_LCM_GEN_DIR}/python ${QUADPATH_LCM_FILES}
  COMMAND ${CMAKE_COMMAND} -E copy ${QUADPATH_LCM_FILES} ${QUADPATH_LCM_GEN_DIR}/python/quadpath_msgs/
  COMMAND ${CMAKE_COMMAND} "-DLCM_FILES=${QUADPATH_LCM_FILES_JOINED}"
          -DCPP_OUT=${QUADPATH_LCM_GEN_DIR}/cpp/quadpath_msgs/channels.hpp
          -DPY_OUT=${QUADPATH_LCM_GEN_DIR}/python/quadpath_msgs/channels.py
          -P ${PROJECT_SOURCE_DIR}/cmake/lcm_channels.cmake
  DEPENDS ${QUADPATH_LCM_FILES} ${PROJECT_SOURCE_DIR}/cmake/lcm_channels.cmake
  COMMENT "lcm-gen: quadpath_msgs (C++ and Python) and its channel names"
  VERBATIM)
add_custom_target(quadpath_msgs_gen ALL DEPENDS ${QUADPATH_MSGS_OUTPUTS})
add_library(quadpath_msgs INTERFACE)
target_include_directories(quadpath_msgs INTERFACE ${QUADPATH_LCM_GEN_DIR}/cpp)
target_link_libraries(quadpath_msgs INTERFACE quadpath_lcm)

# ---- MAVLink 2 C headers: generated at build time into the build tree, never committed ----
# By pymavlink's own generator (mavgen) from the common.xml its wheel ships, with the Python that configures the
# build: .venv's under scripts/test.sh (-DPython_EXECUTABLE), the isolated build environment under `pip install .`
# (pymavlink is in [build-system] requires). -DQUADPATH_MAVLINK_DIR=DIR takes pre-generated headers instead (a
# folder holding common/mavlink.h, e.g. a checkout of mavlink/c_library_v2) for a machine without Python.
set(QUADPATH_MAVLINK_DIR "" CACHE PATH "Pre-generated MAVLink 2 C headers (a folder with common/mavlink.h); empty: generate them with pymavlink")
add_library(quadpath_mavlink INTERFACE)
if(QUADPATH_MAVLINK_DIR)
  if(NOT EXISTS ${QUADPATH_MAVLINK_DIR}/common/mavlink.h)
    message(FATAL_ERROR "QUADPATH_MAVLINK_DIR=${QUADPATH_MAVLINK_DIR} has no common/mavlink.h")
  endif()
  target_include_directories(quadpath_mavlink SYSTEM INTERFACE ${QUADPATH_MAVLINK_DIR})
  add_custom_target(quadpath_mavlink_gen)
  message(STATUS "quadpath apps: MAVLink headers from ${QUADPATH_MAVLINK_DIR}")
else()
  find_package(Python 3.9 COMPONENTS Interpreter REQUIRED)
  execute_process(
    COMMAND ${Python_EXECUTABLE} -c "import os, pymavlink; print(os.path.join(os.path.dirname(pymavlink.__file__), 'dialects', 'v20', 'common.xml'))"
    OUTPUT_VARIABLE QUADPATH_MAVLINK_XML RESULT_VARIABLE _mavlink_rc OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT _mavlink_rc EQUAL 0 OR NOT EXISTS "${QUADPATH_MAVLINK_XML}")
    message(FATAL_ERROR "quadpath-mavlink generates its MAVLink headers with pymavlink, which ${Python_EXECUTABLE} "
                        "cannot import (pip install pymavlink; scripts/setup.sh does), or give pre-generated ones with "
                        "-DQUADPATH_MAVLINK_DIR=DIR, or configure with -DQUADPATH_BUILD_APPS=OFF")
  endif()
  set(QUADPATH_MAVLINK_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/mavlink)
  add_custom_command(
    OUTPUT ${QUADPATH_MAVLINK_GEN_DIR}/common/mavlink.h
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${QUADPATH_MAVLINK_GEN_DIR}
    COMMAND ${Python_EXECUTABLE} -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0
            --output=${QUADPATH_MAVLINK_GEN_DIR} ${QUADPATH_MAVLINK_XML}
    DEPENDS ${QUADPATH_MAVLINK_XML}
    COMMENT "mavgen: MAVLink 2 C headers from pymavlink's common.xml"
    VERBATIM)
  add_custom_target(quadpath_mavlink_gen DEPENDS ${QUADPATH_MAVLINK_GEN_DIR}/common/mavlink.h)
  # SYSTEM: the generated code's own warnings (packed members, casts) are not quadpath's -Werror's business.
  target_include_directories(quadpath_mavlink SYSTEM INTERFACE ${QUADPATH_MAVLINK_GEN_DIR})
  message(STATUS "quadpath apps: MAVLink headers generated from ${QUADPATH_MAVLINK_XML}")
endif()

# ---- the executables: one folder each, the toolkit they share in common/ (docs/architecture.md) ----
# Files are included by their folder ("common/event_loop.hpp", "node/node_path.hpp"), from this directory.
# The toolkit: timer, signals and loop; flags and config files; a user's files; --stats-json; datagram checks.
add_library(quadpath_apps_common STATIC common/app_util.cpp common/event_loop.cpp common/files.cpp
            common/json_writer.cpp common/loop_stats.cpp common/msg_guard.cpp common/options.cpp)
target_include_directories(quadpath_apps_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(quadpath_apps_common PUBLIC quadpath_core quadpath_msgs Threads::Threads PRIVATE quadpath_warnings)
add_dependencies(quadpath_apps_common quadpath_msgs_gen)

# The MAVLink link (UDP / serial, MAVLink's own parser) for the bridge and the simulated autopilot.
add_library(quadpath_apps_mavlink STATIC common/mavlink_link.cpp)
target_link_libraries(quadpath_apps_mavlink PUBLIC quadpath_apps_common quadpath_mavlink PRIVATE quadpath_warnings)
add_dependencies(quadpath_apps_mavlink quadpath_mavlink_gen)

# quadpath-node: its options, path intake, path builder (a worker thread), report and path specs, in a library
# that the apps' tests link too; the malloc interposer goes into the executable only.
add_library(quadpath_apps_node STATIC node/node_options.cpp node/node_path.cpp node/node_report.cpp
            node/path_builder.cpp node/path_spec.cpp)
target_link_libraries(quadpath_apps_node PUBLIC quadpath_apps_common PRIVATE quadpath_warnings)

add_executable(quadpath-node node/node_main.cpp node/alloc_counter.cpp)
target_link_libraries(quadpath-node PRIVATE quadpath_apps_node quadpath_warnings)
target_compile_definitions(quadpath-node PRIVATE QUADPATH_VERSION="${PROJECT_VERSION}")
set(QUADPATH_APP_TARGETS quadpath-node)

add_executable(quadpath-mavlink mavlink/mavlink_main.cpp)
target_link_libraries(quadpath-mavlink PRIVATE quadpath_apps_mavlink quadpath_warnings)
target_compile_definitions(quadpath-mavlink PRIVATE QUADPATH_VERSION="${PROJECT_VERSION}")
list(APPEND QUADPATH_APP_TARGETS quadpath-mavlink)

add_executable(quadpath-loop-probe loop_probe/loop_probe_main.cpp)
target_link_libraries(quadpath-loop-probe PRIVATE quadpath_apps_common quadpath_warnings)
list(APPEND QUADPATH_APP_TARGETS quadpath-loop-probe)

if(EXISTS ${PROJECT_SOURCE_DIR}/cpp/include/quadpath/models/vehicle.hpp AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim_vehicle/sim_vehicle_main.cpp)
  add_executable(quadpath-sim-vehicle sim_vehicle/sim_vehicle_main.cpp sim_vehicle/sim_mavlink.cpp)
  target_link_libraries(quadpath-sim-vehicle PRIVATE quadpath_apps_mavlink quadpath_warnings)
  target_compile_definitions(quadpath-sim-vehicle PRIVATE QUADPATH_VERSION="${PROJECT_VERSION}")
  list(APPEND QUADPATH_APP_TARGETS quadpath-sim-vehicle)
endif()

if(SKBUILD)
  # On PATH after `pip install .`; install.components = ["python"] in pyproject.toml.
  install(TARGETS ${QUADPATH_APP_TARGETS} RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
  # LCM-generated Python imports its package absolutely (`import quadpath_msgs`): a top-level package.
  install(DIRECTORY ${QUADPATH_LCM_GEN_DIR}/python/quadpath_msgs DESTINATION . COMPONENT python)
else()
  install(TARGETS ${QUADPATH_APP_TARGETS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT apps)
endif()

# ---- tests of the apps' helpers, listed (the core's tests are the top level's) ----
if(QUADPATH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  set(QUADPATH_APPS_TEST_DIR ${PROJECT_SOURCE_DIR}/tests/cpp/apps)
  add_executable(quadpath_apps_tests
    ${QUADPATH_APPS_TEST_DIR}/event_loop_test.cpp ${QUADPATH_APPS_TEST_DIR}/files_test.cpp
    ${QUADPATH_APPS_TEST_DIR}/json_writer_test.cpp ${QUADPATH_APPS_TEST_DIR}/loop_stats_test.cpp
    ${QUADPATH_APPS_TEST_DIR}/mavlink_link_test.cpp
    ${QUADPATH_APPS_TEST_DIR}/msg_guard_test.cpp ${QUADPATH_APPS_TEST_DIR}/node_options_test.cpp
    ${QUADPATH_APPS_TEST_DIR}/node_path_test.cpp ${QUADPATH_APPS_TEST_DIR}/node_report_test.cpp
    ${QUADPATH_APPS_TEST_DIR}/options_test.cpp ${QUADPATH_APPS_TEST_DIR}/path_builder_test.cpp
    ${QUADPATH_APPS_TEST_DIR}/path_spec_test.cpp
    ${PROJECT_SOURCE_DIR}/tests/cpp/alloc_counter.cpp)
  target_include_directories(quadpath_apps_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
  target_link_libraries(quadpath_apps_tests PRIVATE quadpath_apps_node quadpath_apps_mavlink quadpath_warnings GTest::gtest GTest::gtest_main)
  include(GoogleTest)
  gtest_discover_tests(quadpath_apps_tests DISCOVERY_TIMEOUT 60)
  find_package(Threads REQUIRED)
  # The malloc interposer in its own binary (it replaces malloc for the whole executable).
  add_executable(quadpath_alloc_counter_tests ${PROJECT_SOURCE_DIR}/tests/cpp/apps/alloc/alloc_counter_test.cpp node/alloc_counter.cpp)
  target_link_libraries(quadpath_alloc_counter_tests PRIVATE quadpath_warnings GTest::gtest GTest::gtest_main Threads::Threads)
  gtest_discover_tests(quadpath_alloc_counter_tests DISCOVERY_TIMEOUT 60)
endif()
