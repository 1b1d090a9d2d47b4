add_subdirectory(integration)
add_subdirectory(java)
add_subdirectory(fuzz)
