# One interface target carries the project's warning flags; linked PRIVATE into every target.
add_library(dismantle_warnings INTERFACE)
target_compile_options(dismantle_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Woverloaded-virtual
  -Wimplicit-fallthrough)
if(DISMANTLE_WERROR)
  target_compile_options(dismantle_warnings INTERFACE -Werror)
endif()
