/*
 * lag -- first-order lag K / (T s + 1), the bench's analytic test FMU.
 *
 *     dy/dt = (K u - y) / T,   y(0) = y0
 *
 * For a constant input the exact solution is y(t) = K u + (y0 - K u) exp(-t / T), which the
 * tests compare against.  Values are ours (a test model, not from the paper).
 */
#include "model.h"

enum { VR_U = 1, VR_Y, VR_K, VR_T, VR_Y0, N_REALS };

static void defaults(double *r)
{
    r[VR_U] = 0.0;
    r[VR_K] = 1.0;
    r[VR_T] = 0.1;
    r[VR_Y0] = 0.0;
}

static const char *check(const double *r)
{
    return r[VR_T] > 0.0 ? NULL : "T must be > 0";
}

static void init(double t, const double *r, double *x)
{
    (void)t;
    x[0] = r[VR_Y0];
}

static void derivatives(double t, const double *x, const double *r, double *dx)
{
    (void)t;
    dx[0] = (r[VR_K] * r[VR_U] - x[0]) / r[VR_T];
}

static void outputs(double t, const double *x, double *r)
{
    (void)t;
    r[VR_Y] = x[0];
}

const Model MODEL = {
    .n_reals = N_REALS,
    .n_states = 1,
    .max_step_s = 1e-3,
    .defaults = defaults,
    .check = check,
    .init = init,
    .derivatives = derivatives,
    .outputs = outputs,
};
