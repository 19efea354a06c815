include(GoogleTest)

# Test binaries per area; sources are globbed so adding a *_test.cc needs no edit here.
function(dismantle_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${T_SOURCES})
  if(NOT srcs)
    return()
  endif()
  add_executable(${name} ${srcs})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gmock GTest::gtest_main
    dismantle_warnings)
  target_compile_definitions(${name} PRIVATE
    DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DISMANTLE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
    DISMANTLE_BINARY="$<TARGET_FILE:dismantle>")
  # Labelled by binary: `ctest -L server_tests` runs one suite (scripts/sanitize.sh does).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS ${name})
endfunction()

dismantle_test(core_tests
  SOURCES core/scene/*_test.cc core/geometry/*_test.cc core/graph/*_test.cc
  LIBS dismantle_core)
dismantle_test(physics_tests
  SOURCES core/physics/*_test.cc
  LIBS dismantle_physics dismantle_api dismantle_server)
# Plans and goals as core code: graph, removable, sequence, free.
dismantle_test(planning_tests
  SOURCES core/planning/*_test.cc
  LIBS dismantle_planning dismantle_api)
dismantle_test(api_tests
  SOURCES api/*_test.cc
  LIBS dismantle_api nlohmann_json::nlohmann_json)
# Removal motions: straight lines and the targetless RRT (FCL, OMPL).
dismantle_test(motion_tests
  SOURCES core/motion/*_test.cc
  LIBS dismantle_motion dismantle_api nlohmann_json::nlohmann_json)
dismantle_test(db_tests
  SOURCES db/*_test.cc
  LIBS dismantle_db SQLite::SQLite3)
dismantle_test(cli_tests
  SOURCES cli/*_test.cc
  LIBS dismantle_core nlohmann_json::nlohmann_json)
# The real server on port 0: the HTTP session, hostile input, crash and restart.
dismantle_test(server_tests
  SOURCES server/*_test.cc
  LIBS dismantle_server dismantle_api nlohmann_json::nlohmann_json SQLite::SQLite3)
foreach(t cli_tests server_tests)
  if(TARGET ${t})
    add_dependencies(${t} dismantle)
  endif()
endforeach()

# Scene families with analytic truth, shared by the physics tests and the benchmarks.
add_library(dismantle_test_support STATIC support/scene_families.cc support/scene_files.cc
  support/bad_scenes.cc support/http_client.cc support/server_process.cc support/sql_rows.cc)
target_link_libraries(dismantle_test_support
  PUBLIC dismantle_core dismantle_api
  PRIVATE nlohmann_json::nlohmann_json SQLite::SQLite3 dismantle_warnings)
target_compile_definitions(dismantle_test_support PRIVATE
  DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DISMANTLE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  DISMANTLE_BINARY="$<TARGET_FILE:dismantle>")
foreach(t core_tests physics_tests planning_tests api_tests server_tests motion_tests)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE dismantle_test_support)
  endif()
endforeach()
