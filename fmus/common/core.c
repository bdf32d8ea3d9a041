/*
 * core.c -- version-independent FMU logic: variables by value reference, fixed-step RK4
 * with sub-steps, life-cycle checks and the FMU state snapshot.
 */
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The builder passes the GUID (FMI 2) / instantiationToken (FMI 3) read from the model
   description, so the XML stays the one place it is written. */
#ifndef MODEL_TOKEN
#error "MODEL_TOKEN must be defined (the builder passes it from the modelDescription)"
#endif

/* relative tolerance for "currentCommunicationPoint equals the FMU's time" (ours): loose enough
   for t = k*h computed by the importer, tight enough to catch accumulated-float clocks */
#define TIME_RTOL 1e-9

void core_log(Instance *inst, int status, const char *fmt, ...)
{
    char message[512];
    va_list ap;

    if (!inst || !inst->logger || (status == CORE_OK && !inst->logging_on)) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(message, sizeof message, fmt, ap);
    va_end(ap);
    inst->logger(inst, status, message);
}

Instance *core_new(const char *name, const char *token, CoreLogger logger, void *env,
                   int logging_on)
{
    Instance tmp;
    Instance *inst;
    size_t ns = MODEL.n_states;

    memset(&tmp, 0, sizeof tmp);
    tmp.logger = logger;
    tmp.env = env;
    tmp.logging_on = 1;
    if (token && token[0] && strcmp(token, MODEL_TOKEN) != 0) {
        core_log(&tmp, CORE_ERROR, "instantiation token %s does not match the model's %s",
                 token, MODEL_TOKEN);
        return NULL;
    }
    if (MODEL.n_reals < 1 || !MODEL.defaults || !MODEL.outputs ||
        (ns > 0 && !MODEL.derivatives)) {
        core_log(&tmp, CORE_ERROR, "model is incomplete: n_reals >= 1, defaults, outputs and "
                 "(with states) derivatives are required");
        return NULL;
    }
    inst = calloc(1, sizeof *inst);
    if (!inst) {
        return NULL;
    }
    *inst = tmp;
    inst->logging_on = logging_on;
    inst->name = malloc(strlen(name ? name : "") + 1);
    inst->r = calloc(MODEL.n_reals, sizeof(double));
    /* +1 so that a stateless model still gets valid (unused) pointers */
    inst->x = calloc(ns + 1, sizeof(double));
    inst->work = calloc(5 * ns + 1, sizeof(double));
    if (!inst->name || !inst->r || !inst->x || !inst->work) {
        core_free(inst);
        return NULL;
    }
    strcpy(inst->name, name ? name : "");
    core_reset(inst);
    return inst;
}

void core_free(Instance *inst)
{
    if (!inst) {
        return;
    }
    free(inst->name);
    free(inst->r);
    free(inst->x);
    free(inst->work);
    free(inst);
}

void core_reset(Instance *inst)
{
    memset(inst->r, 0, MODEL.n_reals * sizeof(double));
    memset(inst->x, 0, (MODEL.n_states + 1) * sizeof(double));
    MODEL.defaults(inst->r);
    inst->t = 0.0;
    inst->r[VR_TIME] = 0.0;
    inst->dirty = 1;
    inst->stop_requested = 0;
    inst->phase = PHASE_INSTANTIATED;
}

int core_enter_init(Instance *inst, double start_time)
{
    if (inst->phase != PHASE_INSTANTIATED) {
        core_log(inst, CORE_ERROR, "enterInitializationMode called twice or after initialisation");
        return CORE_ERROR;
    }
    inst->t = start_time;
    inst->r[VR_TIME] = start_time;
    inst->phase = PHASE_INIT;
    return CORE_OK;
}

static void refresh_outputs(Instance *inst)
{
    inst->r[VR_TIME] = inst->t;
    MODEL.outputs(inst->t, inst->x, inst->r);
    inst->dirty = 0;
}

int core_exit_init(Instance *inst)
{
    const char *problem;

    if (inst->phase != PHASE_INIT) {
        core_log(inst, CORE_ERROR, "exitInitializationMode called outside initialisation mode");
        return CORE_ERROR;
    }
    if (MODEL.check && (problem = MODEL.check(inst->r)) != NULL) {
        core_log(inst, CORE_ERROR, "invalid parameters: %s", problem);
        return CORE_ERROR;
    }
    if (MODEL.init) {
        MODEL.init(inst->t, inst->r, inst->x);
    }
    refresh_outputs(inst);
    inst->phase = PHASE_STEP;
    return CORE_OK;
}

static int check_vr(Instance *inst, unsigned int vr, const char *what)
{
    if (vr >= MODEL.n_reals) {
        core_log(inst, CORE_ERROR, "%s: value reference %u out of range 0..%zu", what, vr,
                 MODEL.n_reals - 1);
        return 0;
    }
    return 1;
}

int core_get_real(Instance *inst, const unsigned int vr[], size_t n, double value[])
{
    size_t i;

    if (inst->dirty && inst->phase != PHASE_INSTANTIATED) {
        refresh_outputs(inst);
    }
    for (i = 0; i < n; i++) {
        if (!check_vr(inst, vr[i], "get")) {
            return CORE_ERROR;
        }
        value[i] = inst->r[vr[i]];
    }
    return CORE_OK;
}

int core_set_real(Instance *inst, const unsigned int vr[], size_t n, const double value[])
{
    size_t i;

    for (i = 0; i < n; i++) {
        if (!check_vr(inst, vr[i], "set")) {
            return CORE_ERROR;
        }
        if (vr[i] == VR_TIME) {
            core_log(inst, CORE_ERROR, "set: time (value reference 0) cannot be set");
            return CORE_ERROR;
        }
        inst->r[vr[i]] = value[i];
    }
    inst->dirty = 1;
    return CORE_OK;
}

/* one classic RK4 step of size h from (t, x); k1..k4 and the trial state live in work */
static void rk4(Instance *inst, double t, double h)
{
    size_t i, n = MODEL.n_states;
    double *x = inst->x, *r = inst->r;
    double *k1 = inst->work, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n, *xt = k4 + n;

    MODEL.derivatives(t, x, r, k1);
    for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * h * k1[i];
    MODEL.derivatives(t + 0.5 * h, xt, r, k2);
    for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * h * k2[i];
    MODEL.derivatives(t + 0.5 * h, xt, r, k3);
    for (i = 0; i < n; i++) xt[i] = x[i] + h * k3[i];
    MODEL.derivatives(t + h, xt, r, k4);
    for (i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

int core_step(Instance *inst, double t, double h)
{
    const char *reason;
    size_t k, nsub = 1;
    double hs;

    if (inst->phase != PHASE_STEP) {
        core_log(inst, CORE_ERROR, "doStep called before initialisation ended or after terminate");
        return CORE_ERROR;
    }
    if (inst->stop_requested) {
        core_log(inst, CORE_ERROR, "doStep called after the model asked to terminate");
        return CORE_ERROR;
    }
    if (!(h > 0.0)) {
        core_log(inst, CORE_ERROR, "communication step size must be > 0, got %g", h);
        return CORE_ERROR;
    }
    if (fabs(t - inst->t) > TIME_RTOL * fmax(1.0, fabs(t))) {
        core_log(inst, CORE_ERROR, "currentCommunicationPoint %.17g differs from the FMU time "
                 "%.17g", t, inst->t);
        return CORE_ERROR;
    }
    if (MODEL.n_states > 0) {
        if (MODEL.max_step_s > 0.0) {
            /* the 1e-9 slack keeps h = 1e-3 with max_step 1e-3 at one sub-step despite rounding */
            nsub = (size_t)ceil(h / MODEL.max_step_s - 1e-9);
            if (nsub < 1) nsub = 1;
        }
        hs = h / (double)nsub;
        for (k = 0; k < nsub; k++) {
            rk4(inst, t + (double)k * hs, hs);
        }
    }
    /* t + h, not an accumulated sum of sub-steps */
    inst->t = t + h;
    refresh_outputs(inst);
    if (MODEL.stop && (reason = MODEL.stop(inst->t, inst->x, inst->r)) != NULL) {
        inst->stop_requested = 1;
        core_log(inst, CORE_OK, "model requests termination at t = %g: %s", inst->t, reason);
    }
    return CORE_OK;
}

size_t core_state_len(void)
{
    return 3 + MODEL.n_reals + MODEL.n_states;
}

void core_state_save(const Instance *inst, double *buf)
{
    buf[0] = inst->t;
    buf[1] = (double)inst->stop_requested;
    buf[2] = (double)inst->phase;
    memcpy(buf + 3, inst->r, MODEL.n_reals * sizeof(double));
    memcpy(buf + 3 + MODEL.n_reals, inst->x, MODEL.n_states * sizeof(double));
}

int core_state_load(Instance *inst, const double *buf)
{
    int phase = (int)buf[2];

    if (phase < PHASE_INSTANTIATED || phase > PHASE_TERMINATED) {
        core_log(inst, CORE_ERROR, "FMU state is corrupt (phase %d)", phase);
        return CORE_ERROR;
    }
    inst->t = buf[0];
    inst->stop_requested = (int)buf[1];
    inst->phase = (Phase)phase;
    memcpy(inst->r, buf + 3, MODEL.n_reals * sizeof(double));
    memcpy(inst->x, buf + 3 + MODEL.n_reals, MODEL.n_states * sizeof(double));
    inst->dirty = 0;
    return CORE_OK;
}
