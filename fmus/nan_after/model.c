/*
 * nan_after -- produces a non-finite output (test FMU, values ours).
 *
 *     y = sqrt(t_nan - t): finite up to t_nan, NaN afterwards, so the master's non-finite
 *     check can be tested against a real FMU.
 */
#include <math.h>

#include "model.h"

enum { VR_Y = 1, VR_T_NAN, N_REALS };

static void defaults(double *r)
{
    r[VR_T_NAN] = 0.25;
}

static void outputs(double t, const double *x, double *r)
{
    (void)x;
    r[VR_Y] = sqrt(r[VR_T_NAN] - t);
}

const Model MODEL = {
    .n_reals = N_REALS,
    .n_states = 0,
    .max_step_s = 0.0,
    .defaults = defaults,
    .outputs = outputs,
};
