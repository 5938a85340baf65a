# Coupler tests: the mIFEM kernels (unit), the daemon with dummy participants and fault injection
# (multi-process ctest entries with timeouts).
celeris_unit_test(test_mifem_kernels LIBS celeris_coupler_lib SOURCES test_mifem_kernels.cpp)
add_executable(coupler_intruder intruder.cpp)
target_link_libraries(coupler_intruder PRIVATE celeris_wire)
add_executable(coupler_rogue_lagrange rogue_lagrange.cpp)
target_link_libraries(coupler_rogue_lagrange PRIVATE celeris_wire celeris_core)

# Faults (docs/protocol.md §5): kill -9 or SIGSTOP of each process mid-run ends the run within
# 5 s, non-zero, with the coupler's summary naming who and when; strangers' bad frames are
# rejected and the run goes on; a participant started with another scene is refused.
set(couple ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/adapters/couple.py --sleep 0.01
    --u 0.5,0.2,0.1 --set scene.end_time=0.5)
foreach(victim euler lagrange coupler)
  celeris_launch_test(coupler_fault_kill_${victim} TIMEOUT 60
    COMMAND ${couple} --euler cpp --lagrange py --kill ${victim}@1.0)
  celeris_launch_test(coupler_fault_hang_${victim} TIMEOUT 60
    COMMAND ${couple} --euler c --lagrange cpp --hang ${victim}@1.0)
endforeach()
celeris_launch_test(coupler_fault_strangers TIMEOUT 60
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/adapters/couple.py --sleep 0.005
          --u 0.5,0.2,0.1 --set scene.end_time=0.1 --intrude 0.5)
# A participant busy in a step longer than the liveness period (heartbeat_interval 0.1 s x
# liveness 10 = 1 s; each dummy sleeps 1.3 s per step) is not declared lost: its heartbeat thread
# beats while the user thread computes (docs/protocol.md §1).
celeris_launch_test(coupler_busy_participant_is_not_lost TIMEOUT 60
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/adapters/couple.py --sleep 1.3
          --euler cpp --lagrange py --u 0.5,0.2,0.1 --set scene.end_time=0.002)
celeris_launch_test(coupler_refuses_another_scene TIMEOUT 60
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/adapters/couple.py
          --mismatch lagrange.mesh.cells=[7,6,4])
# The early kinematics' rules (docs/protocol.md §4.4): a lagrange rank that sends an early DATA
# nobody asked for, sends it twice, or answers an EARLY_KINEMATICS STEP without it is refused with
# an ERROR and the run ends naming it.
foreach(mode unasked missing twice)
  celeris_launch_test(coupler_refuses_early_${mode} TIMEOUT 60
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/tests/adapters/couple.py --rogue ${mode})
endforeach()
