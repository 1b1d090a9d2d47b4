add_subdirectory(integration)
add_subdirectory(fuzz)
