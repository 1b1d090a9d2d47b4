# gcslam::view (core, no LCM): the viewer's scene, wire format, web server (civetweb), the
# loader of a finished run and the headless-Chromium screenshot; gcslam::view_node subscribes
# to the stack's channels; gcslam-view serves the page (`gcslam view` runs it).
# civetweb's CMake config needs the civetweb package too (../shared/PITFALLS.md).
find_package(civetweb CONFIG REQUIRED)

set(web_files index.html view.css view.js)
set(web_sources)
foreach(f ${web_files})
  list(APPEND web_sources ${CMAKE_CURRENT_SOURCE_DIR}/web/${f})
endforeach()
string(JOIN "," web_list ${web_files})
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/web
          -DFILES=${web_list} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_web.cmake
  DEPENDS ${web_sources} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_web.cmake
  COMMENT "Embedding the viewer's page")

gcslam_add_library(view
  SOURCES src/assembler.cpp src/protocol.cpp src/run_loader.cpp src/scene.cpp src/screenshot.cpp src/server.cpp
          ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  PUBLIC gcslam::common nlohmann_json::nlohmann_json Eigen3::Eigen
  PRIVATE civetweb::civetweb gcslam::mapping mrpt::topography)
target_include_directories(gcslam_view PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)

gcslam_add_library(view_node SOURCES src/node.cpp PUBLIC gcslam::view gcslam::lcm)

add_executable(gcslam-view app/main.cpp)
gcslam_set_target_options(gcslam-view)
target_link_libraries(gcslam-view PRIVATE gcslam::view_node CLI11::CLI11)

if(GCSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
