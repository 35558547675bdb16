add_library(r2m_camera STATIC eye_ray_tracing.cpp specular_chain.cpp gbuffer_motion.cpp eye_rays.cpp)
target_link_libraries(r2m_camera PUBLIC r2m_accel)

r2m_test(r2m_camera_test SOURCES camera_test.cpp LIBS r2m_camera)
r2m_test(r2m_specular_chain_test SOURCES specular_chain_test.cpp LIBS r2m_camera)
