/* The bare plant in C: MuJoCo stepping a model in a plain C loop, timed.
 *
 * This is the floor the co-simulation is measured against: mj_step and
 * nothing else, no interpreter and no FMI layer between the steps.
 * benchmarks/_bare_c.py builds it on first use (cmake, against the libmujoco
 * of the installed mujoco wheel), gives it the plant FMU's own model and the
 * state the FMU starts its first step from, and runs it; it is also the
 * program callgrind counts.
 *
 * usage: bare_plant MODEL INITIAL NSTEP REPS CTRL_1 ... CTRL_nu
 *   MODEL    an MJCF (.xml) or a compiled model (.mjb)
 *   INITIAL  a file of mj_stateSize(m, mjSTATE_INTEGRATION) doubles in the
 *            machine's byte order (what mj_getState writes), or "key" for
 *            the model's keyframe 0
 *   NSTEP    mj_step calls per repetition
 *   REPS     repetitions; each starts from INITIAL (untimed) with the
 *            controls given, negated on every other repetition (the driven
 *            platform goes back and forth instead of leaving the workspace)
 *
 * Prints one JSON object: the wall time of each repetition's NSTEP steps
 * (s, CLOCK_MONOTONIC), the integration state after the last repetition
 * (17 significant digits, so that it reads back to the bit: the check that
 * this loop computes what the plant FMU computes) and the warnings MuJoCo
 * counted.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mujoco/mujoco.h>

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* the state every repetition starts from: read from a file, or keyframe 0 */
static int initial_state(const mjModel* m, mjData* d, const char* path, mjtNum* state, int size) {
  if (strcmp(path, "key") == 0) {
    if (m->nkey < 1) {
      fprintf(stderr, "the model has no keyframe to start from\n");
      return -1;
    }
    mj_resetDataKeyframe(m, d, 0);
    mj_getState(m, d, state, mjSTATE_INTEGRATION);
    return 0;
  }
  FILE* f = fopen(path, "rb");
  if (!f) {
    fprintf(stderr, "cannot open %s\n", path);
    return -1;
  }
  size_t got = fread(state, sizeof(mjtNum), (size_t)size, f);
  int extra = fgetc(f) != EOF;
  fclose(f);
  if (got != (size_t)size || extra) {
    fprintf(stderr, "%s does not hold the %d numbers of this model's integration state\n", path, size);
    return -1;
  }
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 5) {
    fprintf(stderr, "usage: %s MODEL INITIAL NSTEP REPS CTRL...\n", argv[0]);
    return 2;
  }
  const char* path = argv[1];
  long nstep = atol(argv[3]);
  int reps = atoi(argv[4]);
  char error[1000] = "";
  size_t len = strlen(path);
  mjModel* m = (len > 4 && strcmp(path + len - 4, ".mjb") == 0)
                   ? mj_loadModel(path, NULL)
                   : mj_loadXML(path, NULL, error, sizeof(error));
  if (!m) {
    fprintf(stderr, "cannot load %s: %s\n", path, error);
    return 1;
  }
  if (argc - 5 != m->nu) {
    fprintf(stderr, "the model has %d controls, %d given\n", m->nu, argc - 5);
    return 2;
  }
  mjData* d = mj_makeData(m);
  int size = mj_stateSize(m, mjSTATE_INTEGRATION);
  mjtNum* state = (mjtNum*)malloc(sizeof(mjtNum) * (size_t)size);
  if (initial_state(m, d, argv[2], state, size) != 0) return 2;
  double* ctrl = (double*)malloc(sizeof(double) * (size_t)m->nu);
  for (int i = 0; i < m->nu; i++) ctrl[i] = atof(argv[5 + i]);
  double* wall = (double*)malloc(sizeof(double) * (size_t)(reps > 0 ? reps : 1));

  for (int r = 0; r < reps; r++) {
    mj_resetData(m, d);
    mj_setState(m, d, state, mjSTATE_INTEGRATION);
    double sign = (r % 2) ? -1.0 : 1.0;
    for (int i = 0; i < m->nu; i++) d->ctrl[i] = sign * ctrl[i];
    double t0 = now_s();
    for (long k = 0; k < nstep; k++) mj_step(m, d);
    wall[r] = now_s() - t0;
  }

  int warnings = 0;
  for (int i = 0; i < mjNWARNING; i++) warnings += d->warning[i].number;
  mj_getState(m, d, state, mjSTATE_INTEGRATION);
  printf("{\"mujoco\": \"%s\", \"nstep\": %ld, \"wall_s\": [", mj_versionString(), nstep);
  for (int r = 0; r < reps; r++) printf("%s%.9e", r ? ", " : "", wall[r]);
  printf("], \"state\": [");
  for (int i = 0; i < size; i++) printf("%s%.17g", i ? ", " : "", state[i]);
  printf("], \"warnings\": %d}\n", warnings);

  mj_deleteData(d);
  mj_deleteModel(m);
  free(state);
  free(ctrl);
  free(wall);
  return 0;
}
