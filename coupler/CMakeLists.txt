# coupler: celeris-coupler, the coupling daemon (DESIGN §3-§5; docs/protocol.md, docs/coupling.md).
add_library(celeris_coupler_lib STATIC mifem_kernels.cpp state.cpp method.cpp mifem.cpp stabilization.cpp
            workers.cpp
            daemon.cpp)
target_link_libraries(celeris_coupler_lib PUBLIC celeris_core celeris_wire celeris_h5)

add_executable(celeris-coupler main.cpp)
target_link_libraries(celeris-coupler PRIVATE celeris_coupler_lib)
