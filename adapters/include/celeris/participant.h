/* The C API of the Celeris adapter (for C and Fortran codes). It mirrors celeris::Participant
 * (celeris/participant.hpp, which documents every call's preconditions): an opaque handle, every
 * call returns a status code, and celeris_last_error() gives the message of the last failure on
 * this thread. The library never aborts the process.
 *
 *   celeris_participant* p;
 *   if (celeris_participant_create("lagrange", "scene.yaml", rank, size, endpoint, &p)) {
 *     fprintf(stderr, "%s\n", celeris_last_error()); exit(2);
 *   }
 *   celeris_set_mesh(p, ...); celeris_set_surface(p, ...); celeris_set_stable_time_step(p, dt);
 *   celeris_write_data(p, "node_position", x, 3 * n); ...
 *   celeris_initialize(p);
 *   int ongoing;
 *   while (celeris_ongoing(p, &ongoing) == CELERIS_OK && ongoing) {
 *     double dt; celeris_time_step(p, &dt);
 *     celeris_read_data(p, "node_force", f, 3 * n);
 *     ... solve ...
 *     celeris_write_data(...); celeris_advance(p, dt);
 *   }
 *   celeris_finalize(p); celeris_participant_destroy(p);
 */
#ifndef CELERIS_PARTICIPANT_H
#define CELERIS_PARTICIPANT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct celeris_participant celeris_participant;

typedef enum {
  CELERIS_OK = 0,
  CELERIS_ERROR_INTERNAL = 1, /* a bug or an unexpected exception */
  CELERIS_ERROR_INPUT = 2,    /* the scene file does not validate */
  CELERIS_ERROR_COMM = 3,     /* refused, coupler lost or timed out */
  CELERIS_ERROR_STOPPED = 4,  /* the coupler aborted the run (another process failed) */
  CELERIS_ERROR_USAGE = 5     /* a call whose preconditions do not hold */
} celeris_status;

/* The message of the last failed call on this thread ("" if none). Valid until the next call. */
const char* celeris_last_error(void);

/* endpoint: NULL or "" reads CELERIS_COUPLER_ENDPOINT. */
celeris_status celeris_participant_create(const char* name, const char* scene_file, int rank,
                                          int size, const char* endpoint,
                                          celeris_participant** out);
/* Without celeris_finalize, tells the coupler this rank failed. NULL is allowed. */
void celeris_participant_destroy(celeris_participant* p);

/* Grid participant: this rank's cells [lo, hi) (3 each). */
celeris_status celeris_set_grid(celeris_participant* p, const long lo[3], const long hi[3]);
/* Mesh participant: n nodes (global ids, ownership 0/1), e hex8 elements (8 ids each). */
celeris_status celeris_set_mesh(celeris_participant* p, size_t n, const int64_t* node_id,
                                const uint8_t* node_owned, size_t e, const int64_t* hex8,
                                const int64_t* element_id);
/* Mesh participant: f boundary quads (4 ids each, outward), version increasing on change. */
celeris_status celeris_set_surface(celeris_participant* p, size_t f, const int64_t* faces,
                                   long version);

celeris_status celeris_set_stable_time_step(celeris_participant* p, double dt);
/* The array is not copied: keep it valid until the next initialize/advance returns. */
celeris_status celeris_write_data(celeris_participant* p, const char* name, const double* values,
                                  size_t count);
/* Mesh participant, before initialize: this solver can send a step's node kinematics before its
 * stress update (docs/protocol.md §4.4; Participant::setEarlyKinematics). */
celeris_status celeris_set_early_kinematics(celeris_participant* p);
/* Mesh participant, while ongoing, once the step's positions, velocities and accelerations are
 * final (3 * nodes values each): sent early if the step asked for them, else nothing happens. */
celeris_status celeris_send_kinematics(celeris_participant* p, const double* position,
                                       const double* velocity, const double* acceleration,
                                       size_t count);
celeris_status celeris_initialize(celeris_participant* p);
celeris_status celeris_ongoing(const celeris_participant* p, int* ongoing);
celeris_status celeris_time_step(const celeris_participant* p, double* dt);
celeris_status celeris_time(const celeris_participant* p, double* t);
celeris_status celeris_needs_totals(const celeris_participant* p, int* needs);
/* Copy a received array into out[count] (the whole local block or all local nodes). */
celeris_status celeris_read_data(const celeris_participant* p, const char* name, double* out,
                                 size_t count);
celeris_status celeris_advance(celeris_participant* p, double dt);
celeris_status celeris_finalize(celeris_participant* p);
/* Tell the coupler this rank failed; the reason goes into the run's summary. */
celeris_status celeris_abort(celeris_participant* p, const char* reason);

#ifdef __cplusplus
}
#endif

#endif /* CELERIS_PARTICIPANT_H */
