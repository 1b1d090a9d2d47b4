# cmake -DOUT=<web_assets.cpp> -DDIR=<web folder> -DFILES=a,b -P embed_web.cmake
# Compiles the page's files into the viewer, so that the executable serves them from anywhere.
string(REPLACE "," ";" FILES "${FILES}")
set(body "")
foreach(f ${FILES})
  file(READ "${DIR}/${f}" hex HEX)
  string(LENGTH "${hex}" n)
  math(EXPR bytes "${n} / 2")
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," hex "${hex}")
  string(MAKE_C_IDENTIFIER "${f}" id)
  string(APPEND body "const char k_${id}[] = {${hex} 0};\n")
  string(APPEND list "    {\"${f}\", std::string(k_${id}, ${bytes})},\n")
endforeach()
file(WRITE "${OUT}.tmp" "// Generated from modules/view/web by embed_web.cmake: do not edit.\n"
  "#include \"web_assets.hpp\"\nnamespace gcslam::view {\nnamespace {\n${body}}  // namespace\n"
  "const std::map<std::string, std::string>& webAssets() {\n  static const std::map<std::string, std::string> files = {\n${list}  };\n  return files;\n}\n}  // namespace gcslam::view\n")
file(RENAME "${OUT}.tmp" "${OUT}")
