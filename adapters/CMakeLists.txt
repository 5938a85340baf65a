# adapters: libceleris_adapter (C++ API celeris/participant.hpp, C API celeris/participant.h) and
# the wire protocol (src/wire, src/link) that the daemon shares. DESIGN §1, §5; docs/protocol.md.

find_package(Threads REQUIRED)

# The wire protocol and the heartbeating socket thread, for the adapter and the daemon.
add_library(celeris_wire STATIC src/wire.cpp src/link.cpp src/shm.cpp src/channel.cpp)
target_link_libraries(celeris_wire PUBLIC celeris_core PkgConfig::ZMQ Threads::Threads)
target_include_directories(celeris_wire PUBLIC ${CPPZMQ_INCLUDE} ${CMAKE_SOURCE_DIR})

add_library(celeris_adapter SHARED src/participant.cpp src/participant_c.cpp)
target_link_libraries(celeris_adapter PRIVATE celeris_wire PUBLIC celeris_core)
target_include_directories(celeris_adapter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
set_target_properties(celeris_adapter PROPERTIES OUTPUT_NAME celeris_adapter)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/examples/CMakeLists.txt)
  add_subdirectory(examples)
endif()
