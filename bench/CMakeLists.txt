file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
# GLPK against Clp on the certificate's programs: only on request, as the product links Clp alone.
option(DISMANTLE_LP_COMPARISON "build lp_solver_bench (needs libglpk-dev as well)" OFF)
list(REMOVE_ITEM bench_sources ${CMAKE_CURRENT_SOURCE_DIR}/lp_solver_bench.cc)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE dismantle_physics dismantle_planning dismantle_api
    dismantle_server dismantle_warnings
    Threads::Threads)
  if(TARGET dismantle_test_support)
    target_link_libraries(${name} PRIVATE dismantle_test_support)
  endif()
endforeach()
target_compile_definitions(table1_bench PRIVATE DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# T1 load: the real `dismantle serve` under closed-loop keep-alive clients while workers simulate.
if(TARGET load_bench)
  target_link_libraries(load_bench PRIVATE dismantle_test_support nlohmann_json::nlohmann_json
    Threads::Threads)
  target_compile_definitions(load_bench PRIVATE DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DISMANTLE_BINARY="$<TARGET_FILE:dismantle>")
  add_dependencies(load_bench dismantle)
endif()
# Soak: kill -9 the real `dismantle serve` at random moments under a load of plans and reads,
# then count lost jobs, jobs never ending and corrupt rows (SQLite opened read-only).
if(TARGET soak_bench)
  target_link_libraries(soak_bench PRIVATE dismantle_test_support nlohmann_json::nlohmann_json
    Threads::Threads)
  target_compile_definitions(soak_bench PRIVATE DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DISMANTLE_BINARY="$<TARGET_FILE:dismantle>")
  add_dependencies(soak_bench dismantle)
endif()
# Several machines on this one: a plan's checks over 1 and 2 `dismantle worker` processes on a
# PostgreSQL of its own, and the same plan with remembered verdicts.
if(TARGET cluster_bench)
  if(TARGET dismantle_test_postgres)
    target_link_libraries(cluster_bench PRIVATE dismantle_test_support dismantle_test_postgres
      nlohmann_json::nlohmann_json Threads::Threads PkgConfig::PQ)
    target_compile_definitions(cluster_bench PRIVATE DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      DISMANTLE_BINARY="$<TARGET_FILE:dismantle>")
    add_dependencies(cluster_bench dismantle)
  else()
    set_target_properties(cluster_bench PROPERTIES EXCLUDE_FROM_ALL ON)
  endif()
endif()
# Removal motions: straight lines and the targetless RRT on the cage, peg and beam cases.
if(TARGET motion_bench)
  target_link_libraries(motion_bench PRIVATE dismantle_motion)
endif()
if(DISMANTLE_LP_COMPARISON)
  find_path(GLPK_INCLUDE_DIR glpk.h REQUIRED)
  find_library(GLPK_LIB NAMES glpk REQUIRED)
  add_executable(lp_solver_bench lp_solver_bench.cc)
  target_include_directories(lp_solver_bench SYSTEM PRIVATE ${GLPK_INCLUDE_DIR})
  target_compile_definitions(lp_solver_bench PRIVATE DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(lp_solver_bench PRIVATE dismantle_physics dismantle_test_support
    PkgConfig::CLP ${GLPK_LIB} dismantle_warnings)
endif()
