# gcslam_set_target_options(<target>): language level and warnings shared by every target.
function(gcslam_set_target_options target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  if(GCSLAM_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
