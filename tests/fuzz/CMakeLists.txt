# The libFuzzer targets (cmake/Fuzz.cmake adds this folder when DISMANTLE_FUZZ is ON). Each
# fuzz_<name> reads fuzz_<name>.cc; its seeds are in corpus/<name>/, its dictionary (if any)
# in dict/<name>.dict. scripts/fuzz.sh builds and runs them.
function(dismantle_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_link_libraries(fuzz_${name} PRIVATE ${F_LIBS} dismantle_warnings)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(fuzz_${name} PRIVATE DISMANTLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_property(GLOBAL APPEND PROPERTY DISMANTLE_FUZZERS fuzz_${name})
endfunction()

dismantle_fuzzer(scene_json LIBS dismantle_api)
dismantle_fuzzer(obj LIBS dismantle_core)
dismantle_fuzzer(stl LIBS dismantle_core)
dismantle_fuzzer(http LIBS dismantle_server dismantle_api dismantle_db)

# `cmake --build build-fuzz --target fuzzers` builds them all (and nothing else).
get_property(fuzzers GLOBAL PROPERTY DISMANTLE_FUZZERS)
add_custom_target(fuzzers DEPENDS ${fuzzers})
