include(GoogleTest)

# Test binaries per area; sources are globbed so adding a *_test.cc needs no edit here.
function(dismantle_test name)
  cmake_parse_arguments(T "POSTGRES" "" "SOURCES;LIBS" ${ARGN})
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
  # POSTGRES: the suite also runs against the tests' PostgreSQL server (the fixture below).
  set(extra)
  if(T_POSTGRES)
    target_link_libraries(${name} PRIVATE dismantle_test_postgres)
    set(extra FIXTURES_REQUIRED postgres_server
              ENVIRONMENT DISMANTLE_TEST_PG_DIR=${DISMANTLE_TEST_PG_DIR})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS ${name}
                       ${extra})
endfunction()

# One PostgreSQL server for the whole ctest run, started as an unprivileged user in a temporary
# folder on a free port (scripts/pg-test-server.sh); each test makes a database of its own.
set(DISMANTLE_TEST_PG_DIR ${CMAKE_BINARY_DIR}/test-postgres)
add_test(NAME postgres_server_start
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/pg-test-server.sh start ${DISMANTLE_TEST_PG_DIR})
add_test(NAME postgres_server_stop
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/pg-test-server.sh stop ${DISMANTLE_TEST_PG_DIR})
set_tests_properties(postgres_server_start PROPERTIES FIXTURES_SETUP postgres_server TIMEOUT 120)
set_tests_properties(postgres_server_stop PROPERTIES FIXTURES_CLEANUP postgres_server TIMEOUT 120)
# scripts/cluster.sh end to end: its own PostgreSQL, two servers, three workers, one plan.
add_test(NAME cluster_script COMMAND ${PROJECT_SOURCE_DIR}/scripts/cluster.sh
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(cluster_script PROPERTIES TIMEOUT 300 LABELS cluster_script
                     ENVIRONMENT DISMANTLE_BUILD=${CMAKE_BINARY_DIR})
add_library(dismantle_test_postgres STATIC support/test_postgres.cc)
target_link_libraries(dismantle_test_postgres
  PUBLIC dismantle_core PRIVATE PkgConfig::PQ dismantle_warnings)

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
dismantle_test(db_tests POSTGRES
  SOURCES db/*_test.cc
  LIBS dismantle_db SQLite::SQLite3 PkgConfig::PQ)
dismantle_test(cli_tests
  SOURCES cli/*_test.cc
  LIBS dismantle_core nlohmann_json::nlohmann_json)
# The real server on port 0: the HTTP session, hostile input, crash and restart.
dismantle_test(server_tests POSTGRES
  SOURCES server/*_test.cc support/*_test.cc
  LIBS dismantle_server dismantle_api nlohmann_json::nlohmann_json SQLite::SQLite3)
foreach(t cli_tests server_tests)
  if(TARGET ${t})
    add_dependencies(${t} dismantle)
  endif()
endforeach()

# Scene families with analytic truth, shared by the physics tests and the benchmarks.
add_library(dismantle_test_support STATIC support/scene_families.cc support/scene_files.cc
  support/bad_scenes.cc support/delay_proxy.cc support/http_client.cc support/server_process.cc
  support/sql_rows.cc)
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
