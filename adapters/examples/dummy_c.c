/* A solver dummy in C through the C API (celeris/participant.h): the same participant as
 * dummy_cpp.cpp (see there for the closed-form checks), written as a C or Fortran code would.
 *
 *   dummy_c euler|lagrange --scene S --endpoint E --grid lx,ly,lz,ux,uy,uz,nx,ny,nz
 *           --body lx,ly,lz,ux,uy,uz,nx,ny,nz [--p P --rho-e R --rho-l R --u ux,uy,uz --dt DT
 *           --sleep S]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "celeris/participant.h"

typedef struct {
  const char *role, *scene, *endpoint;
  double grid[9], body[9];
  double p, rho_e, rho_l, dt, sleep, u[3];
} options;

static void parse_list(const char* s, double* out, int n) {
  for (int i = 0; i < n; ++i) {
    char* end = NULL;
    out[i] = strtod(s, &end);
    if (*end != ',') break;
    s = end + 1;
  }
}

#define CHECK(call)                                                            \
  do {                                                                         \
    if ((call) != CELERIS_OK) {                                                \
      fprintf(stderr, "dummy_c %s: %s\n", o->role, celeris_last_error());     \
      celeris_participant_destroy(p);                                          \
      return 1;                                                                \
    }                                                                          \
  } while (0)

static double fmax2(double a, double b) { return a > b ? a : b; }

static int run_euler(const options* o) {
  const double* g = o->grid;
  const long n[3] = {(long)g[6], (long)g[7], (long)g[8]};
  const double h[3] = {(g[3] - g[0]) / n[0], (g[4] - g[1]) / n[1], (g[5] - g[2]) / n[2]};
  const long lo[3] = {0, 0, 0}, hi[3] = {n[0], n[1], n[2]};
  const long cells = n[0] * n[1] * n[2], nodes = (n[0] + 1) * (n[1] + 1) * (n[2] + 1);
  double* stress   = calloc(6 * cells, sizeof(double));
  double* density  = malloc(cells * sizeof(double));
  double* energy   = malloc(cells * sizeof(double));
  double* velocity = malloc(3 * nodes * sizeof(double));
  double* mass     = malloc(nodes * sizeof(double));
  double* force    = malloc(3 * nodes * sizeof(double));
  double* dmass    = malloc(nodes * sizeof(double));
  double* fraction = malloc(cells * sizeof(double));
  for (long c = 0; c < cells; ++c) {
    stress[6 * c] = stress[6 * c + 1] = stress[6 * c + 2] = -o->p;
    density[c] = o->rho_e;
    energy[c]  = 2.5e5;
  }
  for (long i = 0; i < nodes; ++i) {
    for (int d = 0; d < 3; ++d) velocity[3 * i + d] = o->u[d];
    mass[i] = o->rho_e * h[0] * h[1] * h[2];
  }
  celeris_participant* p = NULL;
  CHECK(celeris_participant_create("euler", o->scene, 0, 1, o->endpoint, &p));
  CHECK(celeris_set_grid(p, lo, hi));
  CHECK(celeris_set_stable_time_step(p, o->dt));
  CHECK(celeris_write_data(p, "cell_stress", stress, 6 * cells));
  CHECK(celeris_write_data(p, "cell_density", density, cells));
  CHECK(celeris_write_data(p, "node_velocity", velocity, 3 * nodes));
  CHECK(celeris_write_data(p, "cell_energy", energy, cells));
  CHECK(celeris_write_data(p, "node_mass", mass, nodes));
  CHECK(celeris_initialize(p));
  const double* b = o->body;
  const double V = (b[3] - b[0]) * (b[4] - b[1]) * (b[5] - b[2]);
  double worst_f = 0, worst_v = 0, worst_m = 0;
  long steps = 0;
  int ongoing = 0;
  CHECK(celeris_ongoing(p, &ongoing));
  while (ongoing) {
    CHECK(celeris_read_data(p, "node_force", force, 3 * nodes));
    CHECK(celeris_read_data(p, "node_mass_increment", dmass, nodes));
    CHECK(celeris_read_data(p, "cell_artificial_fraction", fraction, cells));
    double vsum = 0, msum = 0;
    for (long i = 0; i < 3 * nodes; ++i) worst_f = fmax2(worst_f, fabs(force[i]));
    for (long i = 0; i < nodes; ++i) msum += dmass[i];
    for (long c = 0; c < cells; ++c) vsum += fraction[c] * h[0] * h[1] * h[2];
    worst_v = fmax2(worst_v, fabs(vsum - V) / V);
    worst_m = fmax2(worst_m, fabs(msum - (o->rho_l - o->rho_e) * V) / ((o->rho_l - o->rho_e) * V));
    double dt = 0;
    CHECK(celeris_time_step(p, &dt));
    if (o->sleep > 0) usleep((useconds_t)(o->sleep * 1e6));
    ++steps;
    CHECK(celeris_advance(p, dt));
    CHECK(celeris_ongoing(p, &ongoing));
  }
  CHECK(celeris_finalize(p));
  celeris_participant_destroy(p);
  const double scale = o->p * h[0] * h[1];
  printf("dummy_c euler: %ld steps; max |F| = %.3e N (%.2e of p h^2); artificial volume rel error "
         "%.2e; sum dM rel error %.2e\n",
         steps, worst_f, worst_f / scale, worst_v, worst_m);
  free(stress), free(density), free(energy), free(velocity), free(mass), free(force), free(dmass),
      free(fraction);
  return (worst_f <= 1e-9 * scale && worst_v <= 1e-9 && worst_m <= 1e-9 && steps > 0) ? 0 : 1;
}

static int run_lagrange(const options* o) {
  const double* b = o->body;
  const long n[3] = {(long)b[6], (long)b[7], (long)b[8]};
  const long nn = (n[0] + 1) * (n[1] + 1) * (n[2] + 1), ne = n[0] * n[1] * n[2];
  const long nf = 2 * (n[0] * n[1] + n[1] * n[2] + n[0] * n[2]);
  int64_t* node_id = malloc(nn * sizeof(int64_t));
  int64_t* hex     = malloc(8 * ne * sizeof(int64_t));
  int64_t* elem_id = malloc(ne * sizeof(int64_t));
  int64_t* faces   = malloc(4 * nf * sizeof(int64_t));
  uint8_t* owned   = malloc(nn);
  double* x0 = malloc(3 * nn * sizeof(double));
  double* x  = malloc(3 * nn * sizeof(double));
  double* v  = malloc(3 * nn * sizeof(double));
  double* a  = calloc(3 * nn, sizeof(double));
  double* mass   = malloc(nn * sizeof(double));
  double* force  = malloc(3 * nn * sizeof(double));
  double* stress = calloc(6 * ne, sizeof(double));
  double* rho    = malloc(ne * sizeof(double));
#define ID(i, j, k) ((i) + (n[0] + 1) * ((j) + (n[1] + 1) * (k)))
  for (long k = 0; k <= n[2]; ++k)
    for (long j = 0; j <= n[1]; ++j)
      for (long i = 0; i <= n[0]; ++i) {
        const long q = ID(i, j, k), ijk[3] = {i, j, k};
        node_id[q] = q;
        owned[q]   = 1;
        mass[q]    = 1.0;
        for (int d = 0; d < 3; ++d) {
          x0[3 * q + d] = x[3 * q + d] = b[d] + (b[3 + d] - b[d]) * ijk[d] / n[d];
          v[3 * q + d] = o->u[d];
        }
      }
  static const int fl[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                               {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
  long f = 0;
  for (long k = 0; k < n[2]; ++k)
    for (long j = 0; j < n[1]; ++j)
      for (long i = 0; i < n[0]; ++i) {
        const long e = i + n[0] * (j + n[1] * k);
        const int64_t c[8] = {ID(i, j, k),         ID(i + 1, j, k),     ID(i + 1, j + 1, k),
                              ID(i, j + 1, k),     ID(i, j, k + 1),     ID(i + 1, j, k + 1),
                              ID(i + 1, j + 1, k + 1), ID(i, j + 1, k + 1)};
        memcpy(hex + 8 * e, c, sizeof(c));
        elem_id[e] = e;
        rho[e]     = o->rho_l;
        stress[6 * e] = stress[6 * e + 1] = stress[6 * e + 2] = -o->p;
        const int on[6] = {k == 0, k == n[2] - 1, j == 0, i == n[0] - 1, j == n[1] - 1, i == 0};
        for (int s = 0; s < 6; ++s)
          if (on[s]) {
            for (int q = 0; q < 4; ++q) faces[4 * f + q] = c[fl[s][q]];
            ++f;
          }
      }
#undef ID
  celeris_participant* p = NULL;
  CHECK(celeris_participant_create("lagrange", o->scene, 0, 1, o->endpoint, &p));
  CHECK(celeris_set_mesh(p, nn, node_id, owned, ne, hex, elem_id));
  CHECK(celeris_set_surface(p, f, faces, 1));
  CHECK(celeris_set_stable_time_step(p, o->dt));
  CHECK(celeris_set_early_kinematics(p)); /* the kinematics go before the stress update */
  CHECK(celeris_write_data(p, "node_position", x, 3 * nn));
  CHECK(celeris_write_data(p, "node_velocity", v, 3 * nn));
  CHECK(celeris_write_data(p, "node_acceleration", a, 3 * nn));
  CHECK(celeris_write_data(p, "element_stress", stress, 6 * ne));
  CHECK(celeris_write_data(p, "element_density", rho, ne));
  CHECK(celeris_write_data(p, "node_mass", mass, nn));
  CHECK(celeris_initialize(p));
  const double V = (b[3] - b[0]) * (b[4] - b[1]) * (b[5] - b[2]);
  double worst_sum = 0, worst_vir = 0, t = 0;
  long steps = 0;
  int ongoing = 0;
  CHECK(celeris_ongoing(p, &ongoing));
  while (ongoing) {
    CHECK(celeris_read_data(p, "node_force", force, 3 * nn));
    double sum[3] = {0, 0, 0}, vir[3][3] = {{0}};
    for (long i = 0; i < nn; ++i)
      for (int r = 0; r < 3; ++r) {
        sum[r] += force[3 * i + r];
        for (int c = 0; c < 3; ++c) vir[r][c] += force[3 * i + r] * x[3 * i + c];
      }
    for (int r = 0; r < 3; ++r) {
      worst_sum = fmax2(worst_sum, fabs(sum[r]));
      for (int c = 0; c < 3; ++c) worst_vir = fmax2(worst_vir, fabs(vir[r][c] + (r == c ? o->p * V : 0)));
    }
    double dt = 0;
    CHECK(celeris_time_step(p, &dt));
    if (o->sleep > 0) usleep((useconds_t)(o->sleep * 1e6));
    t += dt;
    for (long i = 0; i < 3 * nn; ++i) x[i] = x0[i] + o->u[i % 3] * t;
    /* early if the coupler asked (docs/protocol.md §4.4) */
    CHECK(celeris_send_kinematics(p, x, v, a, 3 * nn));
    ++steps;
    CHECK(celeris_advance(p, dt));
    CHECK(celeris_ongoing(p, &ongoing));
  }
  CHECK(celeris_finalize(p));
  celeris_participant_destroy(p);
  const double area = 2 * ((b[3] - b[0]) * (b[4] - b[1]) + (b[4] - b[1]) * (b[5] - b[2]) +
                           (b[3] - b[0]) * (b[5] - b[2]));
  printf("dummy_c lagrange: %ld steps; |sum f| = %.3e N (%.2e of p A); |virial + p V I| = %.3e N m "
         "(%.2e of p V)\n",
         steps, worst_sum, worst_sum / (o->p * area), worst_vir, worst_vir / (o->p * V));
  free(node_id), free(hex), free(elem_id), free(faces), free(owned), free(x0), free(x), free(v),
      free(a), free(mass), free(force), free(stress), free(rho);
  return (worst_sum <= 1e-9 * o->p * area && worst_vir <= 1e-9 * o->p * V && steps > 0) ? 0 : 1;
}

int main(int argc, char** argv) {
  options o = {0};
  o.p = 1e5, o.rho_e = 1.2, o.rho_l = 2700, o.dt = 1e-3;
  if (argc < 2) {
    fprintf(stderr, "usage: dummy_c euler|lagrange --scene S --endpoint E ...\n");
    return 2;
  }
  o.role = argv[1];
  for (int i = 2; i + 1 < argc; i += 2) {
    const char *k = argv[i], *v = argv[i + 1];
    if (!strcmp(k, "--scene")) o.scene = v;
    else if (!strcmp(k, "--endpoint")) o.endpoint = v;
    else if (!strcmp(k, "--grid")) parse_list(v, o.grid, 9);
    else if (!strcmp(k, "--body")) parse_list(v, o.body, 9);
    else if (!strcmp(k, "--p")) o.p = atof(v);
    else if (!strcmp(k, "--rho-e")) o.rho_e = atof(v);
    else if (!strcmp(k, "--rho-l")) o.rho_l = atof(v);
    else if (!strcmp(k, "--dt")) o.dt = atof(v);
    else if (!strcmp(k, "--sleep")) o.sleep = atof(v);
    else if (!strcmp(k, "--u")) parse_list(v, o.u, 3);
    else if (!strcmp(k, "--rank") || !strcmp(k, "--size")) continue;
    else {
      fprintf(stderr, "dummy_c: unknown option %s\n", k);
      return 2;
    }
  }
  if (!o.scene) {
    fprintf(stderr, "dummy_c: --scene is required\n");
    return 2;
  }
  if (!strcmp(o.role, "euler")) return run_euler(&o);
  if (!strcmp(o.role, "lagrange")) return run_lagrange(&o);
  fprintf(stderr, "dummy_c: role must be euler or lagrange\n");
  return 2;
}
