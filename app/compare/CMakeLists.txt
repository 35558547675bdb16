# The verbs beside `run`: compare (strategies against the ground truth, report.html) and
# bench (the paper's study, scaling), with the run function they share with `r2m run`.
add_library(r2m_app STATIC pipeline_run.cpp image_files.cpp svg_chart.cpp measurement.cpp compare.cpp report.cpp
            scoped_override.cpp bench.cpp)
target_link_libraries(r2m_app PUBLIC r2m_nodes r2m_sink)

r2m_test(compare_unit_test SOURCES svg_chart_test.cpp image_files_test.cpp measurement_test.cpp LIBS r2m_app)
