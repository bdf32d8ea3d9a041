/*
 * core.h -- version-independent part of the bench FMU framework (internal).
 * fmi2.c and fmi3.c translate the FMI calls into these functions.
 */
#ifndef BENCH_CORE_H
#define BENCH_CORE_H

#include <stddef.h>

#include "model.h"

/* status codes; numerically equal to fmi2Status and fmi3Status (OK, Warning, Discard, Error) */
enum { CORE_OK = 0, CORE_WARNING = 1, CORE_DISCARD = 2, CORE_ERROR = 3 };

/* life-cycle phase, to refuse calls in the wrong state with a message rather than a crash */
typedef enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEP, PHASE_TERMINATED } Phase;

struct Instance;
typedef void (*CoreLogger)(struct Instance *inst, int status, const char *message);

typedef struct Instance {
    char *name;
    double t;           /* current time [s] */
    double *r;          /* Real variables by value reference, r[0] = t */
    double *x;          /* continuous states */
    double *work;       /* RK4 scratch, 5 * n_states */
    int dirty;          /* an input changed since the outputs were computed */
    int stop_requested; /* the model asked to end the simulation */
    int logging_on;
    Phase phase;
    CoreLogger logger;  /* set by the FMI wrapper */
    void *env;          /* the importer's environment/callbacks, for the wrapper's logger */
} Instance;

Instance *core_new(const char *name, const char *token, CoreLogger logger, void *env,
                   int logging_on);
void core_free(Instance *inst);
void core_log(Instance *inst, int status, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
void core_reset(Instance *inst);
int core_enter_init(Instance *inst, double start_time);
int core_exit_init(Instance *inst);
int core_get_real(Instance *inst, const unsigned int vr[], size_t n, double value[]);
int core_set_real(Instance *inst, const unsigned int vr[], size_t n, const double value[]);
int core_step(Instance *inst, double t, double h);

/* FMU state: a flat array of doubles (t, stop flag, phase, r, x), so serialisation is a copy */
size_t core_state_len(void);
void core_state_save(const Instance *inst, double *buf);
int core_state_load(Instance *inst, const double *buf);

#endif
