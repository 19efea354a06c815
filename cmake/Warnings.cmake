# One interface target carries the project's warning flags; linked PRIVATE into every target.
add_library(dismantle_warnings INTERFACE)
target_compile_options(dismantle_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
  -Wimplicit-fallthrough
  # GCC 12 reports false -Wrestrict positives inside std::string's operator+ (GCC bug 105329).
  -Wno-restrict)
if(DISMANTLE_WERROR)
  target_compile_options(dismantle_warnings INTERFACE -Werror)
endif()
