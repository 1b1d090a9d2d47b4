# lcm-spy's view of our messages: DecodeLog finds each event's class in our jar by its
# fingerprint, as lcm-spy does, and decodes it. Over the fixture logs (one message of every
# type, written by the C++ side) all 14 types must decode.
include(UseJava)
add_jar(gcslam_decode_log SOURCES DecodeLog.java INCLUDE_JARS ${LCM_JAR})
get_target_property(decode_jar gcslam_decode_log JAR_FILE)
add_test(NAME LcmSpy.EveryTypeDecodesInJava
  COMMAND ${Java_JAVA_EXECUTABLE} -cp ${LCM_JAR}:${CMAKE_BINARY_DIR}/share/java/gcslam_lcmtypes.jar:${decode_jar}
          DecodeLog ${CMAKE_BINARY_DIR}/share/java/gcslam_lcmtypes.jar
          ${CMAKE_SOURCE_DIR}/tests/data/lcmtypes_v1.lcmlog ${CMAKE_SOURCE_DIR}/tests/data/lcmtypes_v2.lcmlog
          ${CMAKE_SOURCE_DIR}/tests/data/lcmtypes_v3.lcmlog)
set_tests_properties(LcmSpy.EveryTypeDecodesInJava PROPERTIES
  PASS_REGULAR_EXPRESSION "14 types decoded, 0 failures" TIMEOUT 60)
add_dependencies(gcslam_decode_log gcslam_lcmtypes_jar)
