# Distributed runs (mpirun): only when r2m was built with MPI, and not in the sanitizer builds,
# where OpenMPI itself is not instrumented (whether it runs clean under ASan/LSan/TSan is untested).
if(TARGET r2m_distributed AND MPIEXEC_EXECUTABLE AND NOT R2M_SANITIZE)
  set(bit_identical ${CMAKE_CURRENT_SOURCE_DIR}/bit_identical.sh $<TARGET_FILE:r2m> ${MPIEXEC_EXECUTABLE})
  # Lightcuts per pixel (lightcut_constant) and direct light rendered by band.
  add_test(NAME distributed_reference_two_processes
           COMMAND ${bit_identical} 2 ${CMAKE_SOURCE_DIR}/pipelines/cornell-box-reference.yaml)
  # The coupled pipeline with per-pixel cuts: the threshold map of every frame steers the
  # bands' cuts of the next, and the encoder's rate control sees the whole frame.
  add_test(NAME distributed_coupled_per_pixel_two_processes
           COMMAND ${bit_identical} 2 ${CMAKE_SOURCE_DIR}/pipelines/cornell-box.yaml --set indirect.strategy=per_pixel)
  # The irradiance cache is computed whole on every process (its record placement depends on
  # the whole frame); direct light is still split.
  add_test(NAME distributed_coupled_cache_two_processes
           COMMAND ${bit_identical} 2 ${CMAKE_SOURCE_DIR}/pipelines/cornell-box.yaml)
  set_tests_properties(distributed_reference_two_processes distributed_coupled_per_pixel_two_processes
                       distributed_coupled_cache_two_processes
                       PROPERTIES TIMEOUT 120 LABELS integration ENVIRONMENT "R2M_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endif()
