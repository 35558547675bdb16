# r2m_distributed: graph::Cluster over MPI, for `mpirun -np N r2m run PIPELINE`.
if(MPI_CXX_FOUND)
  add_library(r2m_distributed STATIC mpi_cluster.cpp)
  target_link_libraries(r2m_distributed PUBLIC r2m_graph MPI::MPI_CXX)
endif()
