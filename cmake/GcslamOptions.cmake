# The target blocks every CMakeLists.txt of the tree uses (docs/DECISIONS.md, "Layering").

# gcslam_set_target_options(<target>): language level and warnings shared by every target.
function(gcslam_set_target_options target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  if(GCSLAM_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# gcslam_add_library(<name> SOURCES <src>... [PUBLIC <dep>...] [PRIVATE <dep>...])
# Library gcslam_<name> with the alias gcslam::<name>; the calling folder's include/ is public.
function(gcslam_add_library name)
  cmake_parse_arguments(arg "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(gcslam_${name} ${arg_SOURCES})
  add_library(gcslam::${name} ALIAS gcslam_${name})
  gcslam_set_target_options(gcslam_${name})
  target_include_directories(gcslam_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(gcslam_${name} PUBLIC ${arg_PUBLIC} PRIVATE ${arg_PRIVATE})
endfunction()

# gcslam_add_module_node(<name> SOURCES <src>... MAIN <main.cpp> [PUBLIC <dep>...])
# A module's LCM side: the node library gcslam::<name>_node (linking the core gcslam::<name>
# and gcslam::lcm) and the executable gcslam-<name>. Records <name> as a config section that
# every process of the stack accepts (gcslam/lcm/stack_modules.hpp, generated).
function(gcslam_add_module_node name)
  cmake_parse_arguments(arg "" "MAIN" "SOURCES;PUBLIC" ${ARGN})
  gcslam_add_library(${name}_node SOURCES ${arg_SOURCES} PUBLIC gcslam::${name} gcslam::lcm ${arg_PUBLIC})
  add_executable(gcslam-${name} ${arg_MAIN})
  gcslam_set_target_options(gcslam-${name})
  target_link_libraries(gcslam-${name} PRIVATE gcslam::${name}_node)
  set_property(GLOBAL APPEND PROPERTY GCSLAM_MODULES ${name})
endfunction()

# gcslam_add_test(<target> SOURCES <src>... LIBS <dep>... [TIMEOUT <s>] [PROCESSORS <n>] [LABELS <l>...])
# A GoogleTest executable, discovered by ctest; tests/common (data folder, process helpers) on
# its include path and the default location of the shared real data compiled in.
function(gcslam_add_test target)
  cmake_parse_arguments(arg "" "TIMEOUT;PROCESSORS" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${target} ${arg_SOURCES})
  gcslam_set_target_options(${target})
  target_link_libraries(${target} PRIVATE ${arg_LIBS} GTest::gtest_main)
  target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR}/tests/common)
  target_compile_definitions(${target} PRIVATE GCSLAM_DATA_DIR_DEFAULT="${GCSLAM_DATA_DIR_DEFAULT}"
                                               GCSLAM_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                               GCSLAM_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  if(NOT arg_TIMEOUT)
    set(arg_TIMEOUT 300)
  endif()
  if(NOT arg_PROCESSORS)
    set(arg_PROCESSORS 1)
  endif()
  set(labels "")
  if(arg_LABELS)
    set(labels LABELS "${arg_LABELS}")
  endif()
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${arg_TIMEOUT} PROCESSORS ${arg_PROCESSORS}
                       ${labels})
endfunction()

# gcslam_write_stack_modules(): after every module's folder, writes the list of the modules of
# this build into the header that gcslam::lcm compiles against.
function(gcslam_write_stack_modules)
  get_property(modules GLOBAL PROPERTY GCSLAM_MODULES)
  set(names "")
  foreach(m ${modules})
    string(APPEND names "\"${m}\", ")
  endforeach()
  configure_file(${CMAKE_SOURCE_DIR}/lcm/stack_modules.hpp.in
                 ${CMAKE_BINARY_DIR}/gen/gcslam/lcm/stack_modules.hpp @ONLY)
endfunction()
