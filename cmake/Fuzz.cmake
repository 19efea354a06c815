# libFuzzer targets (tests/fuzz), with clang only: -DDISMANTLE_FUZZ=ON instruments every target
# of the project with coverage, ASan and UBSan, and adds the fuzzers once the library targets
# exist. scripts/fuzz.sh configures build-fuzz/ this way and runs them; the README says more.
option(DISMANTLE_FUZZ "Build the libFuzzer targets (clang; instruments the whole project)" OFF)
if(NOT DISMANTLE_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "DISMANTLE_FUZZ needs clang (libFuzzer): configure with CXX=clang++, "
                      "or run scripts/fuzz.sh")
endif()

# Set before the first target so that every library of the project is instrumented, the C++17
# physics library included. Undefined behaviour aborts (a crash for libFuzzer, not a log line);
# asserts and libstdc++'s bounds checks stay on whatever the build type, so that a broken
# invariant is found rather than skipped.
add_compile_options(
  -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
  -fno-omit-frame-pointer -g -UNDEBUG -D_GLIBCXX_ASSERTIONS)
# Instrumented static libraries need the sanitizer runtimes in every executable that links them
# (the dismantle binary too); the fuzzers add libFuzzer's main on top.
add_link_options(-fsanitize=address,undefined)
# The warning set is written for gcc (-Wno-restrict is gcc's).
target_compile_options(dismantle_warnings INTERFACE -Wno-unknown-warning-option)

# The fuzzers name library targets defined further down the top-level file, which CMake
# resolves when it generates the build.
add_subdirectory(${PROJECT_SOURCE_DIR}/tests/fuzz ${PROJECT_BINARY_DIR}/tests/fuzz)
