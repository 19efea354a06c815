# Writes a C++ source that defines `std::string_view <FUNCTION>()` returning the text of INPUT.
# cmake -DINPUT=... -DOUTPUT=... -DFUNCTION=ns::Name -DHEADER=api/x.h -P EmbedText.cmake
file(READ "${INPUT}" text)
string(REGEX MATCH "^(.*)::([^:]+)$" _ "${FUNCTION}")
set(ns "${CMAKE_MATCH_1}")
set(name "${CMAKE_MATCH_2}")
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${INPUT} by cmake/EmbedText.cmake; do not edit.\n"
  "#include \"${HEADER}\"\n\nnamespace ${ns} {\n\n"
  "std::string_view ${name}() {\n  static constexpr std::string_view kText = R\"EMBEDDED(${text})EMBEDDED\";\n"
  "  return kText;\n}\n\n}  // namespace ${ns}\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
