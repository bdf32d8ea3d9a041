/*
 * stop_at -- asks the importer to end the simulation (test FMU, values ours).
 *
 *     y = t + u;  after the step that reaches t >= stop_time the model requests termination
 *     (FMI 3 terminateSimulation, FMI 2 fmi2Discard + fmi2Terminated).
 */
#include "model.h"

enum { VR_U = 1, VR_Y, VR_STOP_TIME, N_REALS };

static void defaults(double *r)
{
    r[VR_STOP_TIME] = 0.5;
}

static void outputs(double t, const double *x, double *r)
{
    (void)x;
    r[VR_Y] = t + r[VR_U];
}

static const char *stop(double t, const double *x, const double *r)
{
    (void)x;
    /* half a nanosecond of slack so t = k*h lands on the stop time despite rounding */
    return t >= r[VR_STOP_TIME] - 5e-10 ? "stop_time reached" : NULL;
}

const Model MODEL = {
    .n_reals = N_REALS,
    .n_states = 0,
    .max_step_s = 0.0,
    .defaults = defaults,
    .outputs = outputs,
    .stop = stop,
};
