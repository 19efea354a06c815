cmake_minimum_required(VERSION 3.25)
project(dismantle VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the stability checks are the product's hot path.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DISMANTLE_WERROR "Treat warnings as errors" OFF)
option(DISMANTLE_BUILD_TESTS "Build the tests" ON)
option(DISMANTLE_BUILD_BENCH "Build the benchmarks" ON)

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)
include(cmake/Fuzz.cmake)  # -DDISMANTLE_FUZZ=ON: libFuzzer targets (tests/fuzz), clang only

# --- core: scene model, geometry (FCL), pure C++20 ------------------------------------------
file(GLOB DISMANTLE_CORE_SOURCES CONFIGURE_DEPENDS
  core/common/*.cc core/scene/*.cc core/geometry/*.cc core/graph/*.cc)
add_library(dismantle_core STATIC ${DISMANTLE_CORE_SOURCES})
add_library(dismantle::core ALIAS dismantle_core)
target_include_directories(dismantle_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dismantle_core
  PUBLIC Eigen3::Eigen tl::expected
  PRIVATE fcl dismantle_qhull dismantle_hacd dismantle_warnings)

# --- physics: everything that includes Simbody, C++17 (Simbody 3.7 headers fail as C++20) ---
file(GLOB DISMANTLE_PHYSICS_SOURCES CONFIGURE_DEPENDS core/physics/*.cc)
add_library(dismantle_physics STATIC ${DISMANTLE_PHYSICS_SOURCES})
add_library(dismantle::physics ALIAS dismantle_physics)
set_target_properties(dismantle_physics PROPERTIES CXX_STANDARD 17)
# Debian's libsimbody is built without NDEBUG; inline State code compiled with it segfaults in
# realizeTopology(). -UNDEBUG comes after the configuration's -DNDEBUG on the command line.
target_compile_options(dismantle_physics PRIVATE -UNDEBUG)
target_link_libraries(dismantle_physics
  PUBLIC dismantle_core
  PRIVATE SimTKsimbody PkgConfig::CLP dismantle_warnings)

# --- motion: straight-line and targetless-RRT removal motions (FCL, OMPL) ---------------------
# Debian's OMPL CMake config names Boost .so files that are not installed: link libompl alone.
# OMPL headers are included by core/motion/*.cc only.
find_library(DISMANTLE_OMPL_LIB NAMES ompl REQUIRED)
file(GLOB DISMANTLE_MOTION_SOURCES CONFIGURE_DEPENDS core/motion/*.cc)
add_library(dismantle_motion STATIC ${DISMANTLE_MOTION_SOURCES})
add_library(dismantle::motion ALIAS dismantle_motion)
target_include_directories(dismantle_motion SYSTEM PRIVATE /usr/include/ompl-1.5)
target_link_libraries(dismantle_motion
  PUBLIC dismantle_core
  PRIVATE fcl ${DISMANTLE_OMPL_LIB} dismantle_warnings)

# --- planning: orchestration of core parts (plans, goals, motion jobs), no I/O --------------
file(GLOB DISMANTLE_PLANNING_SOURCES CONFIGURE_DEPENDS core/planning/*.cc)
add_library(dismantle_planning STATIC ${DISMANTLE_PLANNING_SOURCES})
add_library(dismantle::planning ALIAS dismantle_planning)
target_link_libraries(dismantle_planning
  PUBLIC dismantle_core dismantle_physics dismantle_motion
  PRIVATE dismantle_warnings)

# --- api: JSON codecs, handlers and problem+json (nlohmann), HTTP as plain data -------------
# The OpenAPI document is embedded in the binary, regenerated when api/openapi.json changes.
set(DISMANTLE_OPENAPI_CC ${CMAKE_CURRENT_BINARY_DIR}/generated/openapi_document.cc)
add_custom_command(
  OUTPUT ${DISMANTLE_OPENAPI_CC}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${PROJECT_SOURCE_DIR}/api/openapi.json
          -DOUTPUT=${DISMANTLE_OPENAPI_CC} -DFUNCTION=dismantle::api::OpenApiDocument
          -DHEADER=api/openapi.h -P ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
  DEPENDS ${PROJECT_SOURCE_DIR}/api/openapi.json ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
  COMMENT "Embedding api/openapi.json")
file(GLOB DISMANTLE_API_SOURCES CONFIGURE_DEPENDS api/*.cc)
add_library(dismantle_api STATIC ${DISMANTLE_API_SOURCES} ${DISMANTLE_OPENAPI_CC})
add_library(dismantle::api ALIAS dismantle_api)
target_link_libraries(dismantle_api
  PUBLIC dismantle_core dismantle_physics dismantle_motion dismantle_planning dismantle_db
  PRIVATE nlohmann_json::nlohmann_json OpenSSL::Crypto dismantle_warnings)

# --- db: the store on SQLite or PostgreSQL (schema, jobs, graphs), no JSON, no HTTP ----------
file(GLOB DISMANTLE_DB_SOURCES CONFIGURE_DEPENDS db/*.cc)
add_library(dismantle_db STATIC ${DISMANTLE_DB_SOURCES})
add_library(dismantle::db ALIAS dismantle_db)
target_link_libraries(dismantle_db
  PUBLIC dismantle_core
  PRIVATE SQLite::SQLite3 PkgConfig::PQ Threads::Threads dismantle_warnings)

# --- server: CLI and process (CLI11); main() lives alone in server/exe ----------------------
file(GLOB DISMANTLE_SERVER_SOURCES CONFIGURE_DEPENDS server/*.cc)
add_library(dismantle_server STATIC ${DISMANTLE_SERVER_SOURCES})
target_link_libraries(dismantle_server
  PUBLIC dismantle_core dismantle_physics dismantle_api dismantle_motion
  PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json PkgConfig::HTTPLIB spdlog::spdlog
          Threads::Threads dismantle_warnings)
# The viewer's files are found in the source tree unless --web-root says otherwise.
set_source_files_properties(server/cli.cc PROPERTIES
  COMPILE_DEFINITIONS "DISMANTLE_SOURCE_DIR=\"${CMAKE_SOURCE_DIR}\"")
add_executable(dismantle server/exe/main.cc)
target_link_libraries(dismantle PRIVATE dismantle_server dismantle_warnings)

if(DISMANTLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  # The viewer's tests (tests/web): node --test, with playwright-core driving Debian's Chromium
  # against the real server. They need node, `npm ci` and chromium (scripts/test.sh installs all).
  option(DISMANTLE_WEB_TESTS "run the viewer's browser tests under ctest" ON)
  if(DISMANTLE_WEB_TESTS)
    find_program(DISMANTLE_NODE node)
    if(NOT DISMANTLE_NODE)
      message(FATAL_ERROR "node not found for the viewer's tests: run scripts/install-deps.sh "
                          "with DISMANTLE_WITH_BROWSER=1, or configure with -DDISMANTLE_WEB_TESTS=OFF")
    endif()
    add_test(NAME web_viewer COMMAND ${DISMANTLE_NODE} --test tests/web/
             WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    set_tests_properties(web_viewer PROPERTIES TIMEOUT 600 ENVIRONMENT
      "DISMANTLE_BIN=$<TARGET_FILE:dismantle>;WEB_ARTIFACTS=${CMAKE_BINARY_DIR}/web-artifacts")
  endif()
endif()
if(DISMANTLE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
