# The solver dummies (adapters/examples) couple with each other through celeris-coupler: every
# pairing of the C, C++ and Python dummies as background and body, with the dummies' closed-form
# checks (traction balance and virial, zero coupling force, artificial volume, mass change). The
# C and Python bodies send their kinematics early (docs/protocol.md §4.4), asked for although
# the dummies' scene has no use for them (--ask-early), the C++ body does not.
foreach(euler cpp c py)
  foreach(lagrange cpp c py)
    celeris_launch_test(adapter_dummies_${euler}_${lagrange} TIMEOUT 60
      COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/couple.py
              --euler ${euler} --lagrange ${lagrange} --ask-early)
  endforeach()
endforeach()

# Bulk arrays through shared memory (docs/protocol.md §7): the segment, its descriptors' checks.
celeris_unit_test(test_wire_shm LIBS celeris_wire SOURCES test_wire_shm.cpp)

# The direct channel (docs/protocol.md §8): switch-over and order, malformed bytes, a killed peer
# seen through its channel, and the fallbacks to ZeroMQ.
celeris_unit_test(test_link_channel LIBS celeris_wire SOURCES test_link_channel.cpp)

# The adapter's checks of a STEP against a fake coupler (docs/protocol.md §4.1): sizes and ranges
# on arrival, finiteness in readData()'s copy, each bad value named.
celeris_unit_test(test_participant_step LIBS celeris_adapter celeris_wire
                  SOURCES test_participant_step.cpp)
# The body's kinematics early (docs/protocol.md §4.4), the adapter's side, against a fake coupler.
celeris_unit_test(test_participant_early LIBS celeris_adapter celeris_wire
                  SOURCES test_participant_early.cpp)
