/*
 * model.h -- the interface one model implements to become an FMI 2.0 and FMI 3.0
 * Co-Simulation FMU with the bench framework (fmus/common/).  See fmus/README.md.
 *
 * A model is a set of Real (FMI 2) / Float64 (FMI 3) variables addressed by value
 * reference, r[0] .. r[n_reals-1], plus continuous states x[0] .. x[n_states-1].
 * Value reference 0 is reserved for time (the FMI 3 independent variable); the framework
 * keeps r[0] equal to the current time.  Each doStep integrates dx/dt = derivatives(t, x, r)
 * from t to t+h with inputs held, by classic RK4 in ceil(h / max_step_s) equal sub-steps.
 *
 * The model source defines exactly one object:
 *
 *     const Model MODEL = { .n_reals = 4, .n_states = 1, .max_step_s = 1e-3,
 *                           .defaults = lag_defaults, .derivatives = lag_derivatives,
 *                           .outputs = lag_outputs };
 *
 * Everything not marked "optional" is required.  All functions are pure C callbacks with no
 * FMI types, so the same source compiles for FMI 2 and FMI 3 (-DFMI_VERSION=2|3).
 */
#ifndef BENCH_MODEL_H
#define BENCH_MODEL_H

#include <stddef.h>

/* value reference of time; model variables start at 1 */
#define VR_TIME 0

typedef struct Model {
    /* number of Real value references including VR_TIME (so variables are 1 .. n_reals-1) */
    size_t n_reals;
    /* number of continuous states integrated by the framework (may be 0) */
    size_t n_states;
    /* largest internal integration step [s]; <= 0 means one RK4 step per doStep */
    double max_step_s;

    /* write the start value of every variable into r (r[0] is set by the framework) */
    void (*defaults)(double *r);

    /* optional: after initialisation, check parameters; return NULL when valid, else a
       message such as "T must be > 0" (exitInitializationMode then fails with it) */
    const char *(*check)(const double *r);

    /* optional: initial state from parameters/inputs at the start time (NULL: x = 0) */
    void (*init)(double t, const double *r, double *x);

    /* state derivatives dx/dt at (t, x) with parameters and inputs in r
       (required when n_states > 0) */
    void (*derivatives)(double t, const double *x, const double *r, double *dx);

    /* compute outputs (and calculated locals) into r from t, x and the inputs in r;
       called after initialisation, after every doStep and lazily after an input changed */
    void (*outputs)(double t, const double *x, double *r);

    /* optional: called after every doStep; return NULL to continue or a short reason to
       request the end of the simulation (FMI 3 terminateSimulation, FMI 2 fmi2Discard with
       fmi2Terminated) -- outputs at the end of that step are valid */
    const char *(*stop)(double t, const double *x, const double *r);
} Model;

extern const Model MODEL;

#endif
