# Debian's LCM 1.3.1 ships no CMake package: find header, library and lcm-gen by path.
find_path(LCM_INCLUDE_DIR lcm/lcm-cpp.hpp REQUIRED)
find_library(LCM_LIBRARY lcm REQUIRED)
find_program(LCM_GEN_EXECUTABLE lcm-gen REQUIRED)
find_program(LCM_LOGGER_EXECUTABLE lcm-logger)
find_program(LCM_LOGPLAYER_EXECUTABLE lcm-logplayer)
if(NOT TARGET lcm::lcm)
  find_package(Threads REQUIRED)
  add_library(lcm::lcm UNKNOWN IMPORTED)
  set_target_properties(lcm::lcm PROPERTIES
    IMPORTED_LOCATION "${LCM_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${LCM_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES Threads::Threads)
endif()

# gcslam_lcm_generate(<target> <package> <file.lcm>...): C++ headers of the given LCM types,
# generated into the build tree at build time, exposed as INTERFACE library <target>.
function(gcslam_lcm_generate target package)
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
  set(headers)
  foreach(lcm_file ${ARGN})
    get_filename_component(abs ${lcm_file} ABSOLUTE)
    get_filename_component(name ${lcm_file} NAME_WE)
    # lcm-gen names the header after the struct: gcslam_foo_t.lcm holds struct foo_t.
    string(REGEX REPLACE "^${package}_" "" struct_name ${name})
    set(header ${out_dir}/${package}/${struct_name}.hpp)
    add_custom_command(
      OUTPUT ${header}
      COMMAND ${LCM_GEN_EXECUTABLE} -x --cpp-hpath ${out_dir} --cpp-std c++11 ${abs}
      DEPENDS ${abs}
      COMMENT "lcm-gen ${name}.lcm"
      VERBATIM)
    list(APPEND headers ${header})
  endforeach()
  add_custom_target(${target}_gen DEPENDS ${headers})
  add_library(${target} INTERFACE)
  add_dependencies(${target} ${target}_gen)
  target_include_directories(${target} SYSTEM INTERFACE ${out_dir})
  target_link_libraries(${target} INTERFACE lcm::lcm)
endfunction()

# gcslam_lcm_generate_jar(<target> <package> <file.lcm>...): the Java classes of the same types
# (lcm-gen -j), compiled against Debian's lcm.jar into <build>/share/java/<target>.jar, for
# lcm-spy (`gcslam spy`). Java 8 bytecode: lcm-spy's own jar is built for it.
function(gcslam_lcm_generate_jar target package)
  find_package(Java 1.8 REQUIRED COMPONENTS Development)
  include(UseJava)
  find_file(LCM_JAR lcm.jar PATHS /usr/share/java REQUIRED)
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/java)
  set(sources)
  foreach(lcm_file ${ARGN})
    get_filename_component(abs ${lcm_file} ABSOLUTE)
    get_filename_component(name ${lcm_file} NAME_WE)
    string(REGEX REPLACE "^${package}_" "" struct_name ${name})
    set(java ${out_dir}/${package}/${struct_name}.java)
    add_custom_command(
      OUTPUT ${java}
      COMMAND ${LCM_GEN_EXECUTABLE} -j --jpath ${out_dir} ${abs}
      DEPENDS ${abs}
      COMMENT "lcm-gen -j ${name}.lcm"
      VERBATIM)
    list(APPEND sources ${java})
  endforeach()
  set(CMAKE_JAVA_COMPILE_FLAGS --release 8 -nowarn -Xlint:-options)
  add_jar(${target} SOURCES ${sources} INCLUDE_JARS ${LCM_JAR} OUTPUT_NAME ${package}_lcmtypes
          OUTPUT_DIR ${CMAKE_BINARY_DIR}/share/java)
endfunction()
