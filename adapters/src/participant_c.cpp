// The C API: every call catches everything and returns a status code.
#include "celeris/participant.h"

#include <exception>
#include <string>

#include "celeris/participant.hpp"

struct celeris_participant {
  celeris::Participant p;
};

namespace {
thread_local std::string g_last_error;

template <typename F>
celeris_status guard(F&& f) {
  try {
    f();
    g_last_error.clear();
    return CELERIS_OK;
  } catch (const celeris::StopRequest& e) {
    g_last_error = e.what();
    return CELERIS_ERROR_STOPPED;
  } catch (const celeris::CommError& e) {
    g_last_error = e.what();
    return CELERIS_ERROR_COMM;
  } catch (const celeris::UsageError& e) {
    g_last_error = e.what();
    return CELERIS_ERROR_USAGE;
  } catch (const celeris::SceneError& e) {
    g_last_error = e.what();
    return CELERIS_ERROR_INPUT;
  } catch (const celeris::InputError& e) {
    g_last_error = e.what();
    return CELERIS_ERROR_INPUT;
  } catch (const std::exception& e) {
    g_last_error = e.what();
    return CELERIS_ERROR_INTERNAL;
  } catch (...) {
    g_last_error = "unknown exception";
    return CELERIS_ERROR_INTERNAL;
  }
}

celeris_status nullHandle() {
  g_last_error = "the participant handle is NULL (did celeris_participant_create fail?)";
  return CELERIS_ERROR_USAGE;
}
}  // namespace

extern "C" {

const char* celeris_last_error(void) { return g_last_error.c_str(); }

celeris_status celeris_participant_create(const char* name, const char* scene_file, int rank,
                                          int size, const char* endpoint,
                                          celeris_participant** out) {
  if (!out || !name || !scene_file) {
    g_last_error = "celeris_participant_create: name, scene_file and out must not be NULL";
    return CELERIS_ERROR_USAGE;
  }
  *out = nullptr;
  return guard([&] {
    *out = new celeris_participant{
        celeris::Participant(name, scene_file, rank, size, endpoint ? endpoint : "")};
  });
}

void celeris_participant_destroy(celeris_participant* p) {
  try {
    delete p;
  } catch (...) {
  }
}

celeris_status celeris_set_grid(celeris_participant* p, const long lo[3], const long hi[3]) {
  if (!p) return nullHandle();
  return guard([&] { p->p.setGrid({lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}); });
}

celeris_status celeris_set_mesh(celeris_participant* p, size_t n, const int64_t* node_id,
                                const uint8_t* node_owned, size_t e, const int64_t* hex8,
                                const int64_t* element_id) {
  if (!p) return nullHandle();
  return guard([&] {
    p->p.setMesh({node_id, n}, {node_owned, n}, {hex8, 8 * e}, {element_id, e});
  });
}

celeris_status celeris_set_surface(celeris_participant* p, size_t f, const int64_t* faces,
                                   long version) {
  if (!p) return nullHandle();
  return guard([&] { p->p.setSurface({faces, 4 * f}, version); });
}

celeris_status celeris_set_stable_time_step(celeris_participant* p, double dt) {
  if (!p) return nullHandle();
  return guard([&] { p->p.setStableTimeStep(dt); });
}

celeris_status celeris_write_data(celeris_participant* p, const char* name, const double* values,
                                  size_t count) {
  if (!p) return nullHandle();
  return guard([&] { p->p.writeData(name ? name : "", {values, count}); });
}

celeris_status celeris_set_early_kinematics(celeris_participant* p) {
  if (!p) return nullHandle();
  return guard([&] { p->p.setEarlyKinematics(); });
}

celeris_status celeris_send_kinematics(celeris_participant* p, const double* position,
                                       const double* velocity, const double* acceleration,
                                       size_t count) {
  if (!p) return nullHandle();
  return guard([&] {
    p->p.sendKinematics({position, count}, {velocity, count}, {acceleration, count});
  });
}

celeris_status celeris_initialize(celeris_participant* p) {
  if (!p) return nullHandle();
  return guard([&] { p->p.initialize(); });
}

celeris_status celeris_ongoing(const celeris_participant* p, int* ongoing) {
  if (!p) return nullHandle();
  return guard([&] { *ongoing = p->p.ongoing() ? 1 : 0; });
}

celeris_status celeris_time_step(const celeris_participant* p, double* dt) {
  if (!p) return nullHandle();
  return guard([&] { *dt = p->p.timeStep(); });
}

celeris_status celeris_time(const celeris_participant* p, double* t) {
  if (!p) return nullHandle();
  return guard([&] { *t = p->p.time(); });
}

celeris_status celeris_needs_totals(const celeris_participant* p, int* needs) {
  if (!p) return nullHandle();
  return guard([&] { *needs = p->p.needsTotals() ? 1 : 0; });
}

celeris_status celeris_read_data(const celeris_participant* p, const char* name, double* out,
                                 size_t count) {
  if (!p) return nullHandle();
  return guard([&] { p->p.readData(name ? name : "", {out, count}); });
}

celeris_status celeris_advance(celeris_participant* p, double dt) {
  if (!p) return nullHandle();
  return guard([&] { p->p.advance(dt); });
}

celeris_status celeris_finalize(celeris_participant* p) {
  if (!p) return nullHandle();
  return guard([&] { p->p.finalize(); });
}

celeris_status celeris_abort(celeris_participant* p, const char* reason) {
  if (!p) return nullHandle();
  return guard([&] { p->p.abort(reason ? reason : "aborted"); });
}

}  // extern "C"
