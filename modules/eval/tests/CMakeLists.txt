gcslam_add_test(gcslam_eval_tests SOURCES test_metrics.cpp test_significance.cpp test_report.cpp
  LIBS gcslam::eval)
