# Coupler benchmarks: bulk transport (memcpy vs ZeroMQ ipc) and the exchange time per coupled step
# between two dummies at 20k interface vertices (exchange.py).
add_executable(bench_transport bench_transport.cpp)
target_link_libraries(bench_transport PRIVATE PkgConfig::ZMQ celeris_wire)
target_include_directories(bench_transport PRIVATE ${CPPZMQ_INCLUDE})
add_executable(bench_link bench_link.cpp)
target_link_libraries(bench_link PRIVATE celeris_wire)
# pin's location (interfaceVelocityNodes) on the seed's geometry in its steady state
add_executable(bench_pin bench_pin.cpp)
target_link_libraries(bench_pin PRIVATE celeris_coupler_lib)
