/*
 * feedthrough -- direct feedthrough test FMU (values ours, a test model).
 *
 *     y = gain * u + offset        (direct feedthrough: y at t depends on u at t)
 *     d(integral)/dt = u           (no feedthrough: a state)
 *
 * Lets the tests check the master's ordering of feedthrough blocks and the FMU block's
 * feedthrough flag derived from the model structure.
 */
#include "model.h"

enum { VR_U = 1, VR_Y, VR_INTEGRAL, VR_GAIN, VR_OFFSET, N_REALS };

static void defaults(double *r)
{
    r[VR_U] = 0.0;
    r[VR_GAIN] = 2.0;
    r[VR_OFFSET] = 0.0;
}

static void derivatives(double t, const double *x, const double *r, double *dx)
{
    (void)t;
    (void)x;
    dx[0] = r[VR_U];
}

static void outputs(double t, const double *x, double *r)
{
    (void)t;
    r[VR_Y] = r[VR_GAIN] * r[VR_U] + r[VR_OFFSET];
    r[VR_INTEGRAL] = x[0];
}

const Model MODEL = {
    .n_reals = N_REALS,
    .n_states = 1,
    .max_step_s = 0.0, /* integral of a held input: one RK4 step is exact */
    .defaults = defaults,
    .derivatives = derivatives,
    .outputs = outputs,
};
