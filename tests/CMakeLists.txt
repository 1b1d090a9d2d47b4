add_subdirectory(integration)
add_subdirectory(java)
add_subdirectory(fuzz)

# The layering: a module's core never includes LCM (tests/structure/check_layering.sh).
add_test(NAME Structure.CoresIncludeNoLcm COMMAND ${CMAKE_SOURCE_DIR}/tests/structure/check_layering.sh ${CMAKE_SOURCE_DIR})
