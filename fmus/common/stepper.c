/*
 * stepper.c -- importer-side accelerator for bench's FMU block (not part of any FMU).
 *
 * A Python ctypes call costs about 0.7 us; a master tick of an FMU block needs three FMI calls
 * (set inputs, doStep, get outputs).  bench_step makes them in C from one ctypes call, with
 * the value-reference arrays and the block's u/y memory given once in a Stepper struct.
 * Compiled on first use by bench.blocks.fmu_build.stepper_library(); without a C compiler the
 * block falls back to three raw ctypes calls per tick (bench.fmi.fast).
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

typedef int (*Set2)(void *, const unsigned int *, size_t, const double *);
typedef int (*Get2)(void *, const unsigned int *, size_t, double *);
typedef int (*Step2)(void *, double, double, int);
typedef int (*Set3)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*Get3)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*Step3)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* mirrored by bench.fmi.fast._Stepper -- keep the field order in sync */
typedef struct {
    void *inst;
    void *set;      /* fmi2SetReal / fmi3SetFloat64 */
    void *get;      /* fmi2GetReal / fmi3GetFloat64 */
    void *do_step;  /* fmi2DoStep / fmi3DoStep */
    const unsigned int *vr_in;
    const double *u;
    size_t n_in;
    const unsigned int *vr_out;
    double *y;
    size_t n_out;
    int version;
    int no_set_prior;
    int substeps;
    /* results of the last call */
    int failed;     /* 0 none, 1 set, 2 doStep, 3 get */
    int terminate;  /* FMI 3 terminateSimulation */
    double last_t;  /* start of the doStep that returned non-OK (or terminate) */
    double last_h;
    double last_successful; /* FMI 3 lastSuccessfulTime */
    int status;     /* FMI status of the call that stopped (failed != 0) */
    int bad_output; /* bench_run: index of the first non-finite output (failed == 4) */
} Stepper;

static int set_inputs(Stepper *s)
{
    if (s->n_in == 0) return 0;
    if (s->version == 2) return ((Set2)s->set)(s->inst, s->vr_in, s->n_in, s->u);
    return ((Set3)s->set)(s->inst, s->vr_in, s->n_in, s->u, s->n_in);
}

static int get_outputs(Stepper *s)
{
    if (s->n_out == 0) return 0;
    if (s->version == 2) return ((Get2)s->get)(s->inst, s->vr_out, s->n_out, s->y);
    return ((Get3)s->get)(s->inst, s->vr_out, s->n_out, s->y, s->n_out);
}

/* set inputs (when with_inputs), doStep(s) from t over h, get outputs.  Warnings pass (the
   FMU's logger has the message); returns 0 when every call succeeded, the first status >
   Warning, or -1 when the FMU asked to terminate (s->terminate set); s->failed says which
   call stopped (0 none, 1 set, 2 doStep, 3 get) and s->status its FMI status. */
int bench_step(Stepper *s, double t, double h, int with_inputs)
{
    int status, k, n = s->substeps > 0 ? s->substeps : 1;
    double hs = h / n, tk;
    bool event = false, term = false, early = false;

    s->failed = 0;
    s->terminate = 0;
    if (with_inputs && (status = set_inputs(s)) > 1) {
        s->failed = 1;
        s->status = status;
        return status;
    }
    for (k = 0; k < n; k++) {
        tk = t + k * hs; /* offsets from t, never an accumulated sum */
        if (s->version == 2) {
            status = ((Step2)s->do_step)(s->inst, tk, hs, s->no_set_prior);
        } else {
            status = ((Step3)s->do_step)(s->inst, tk, hs, s->no_set_prior != 0, &event, &term,
                                         &early, &s->last_successful);
        }
        if (status > 1 || term) {
            s->failed = 2;
            s->status = status;
            s->terminate = term;
            s->last_t = tk;
            s->last_h = hs;
            return status > 1 ? status : -1;
        }
    }
    if ((status = get_outputs(s)) > 1) {
        s->failed = 3;
        s->status = status;
        return status;
    }
    return 0;
}

/* set inputs and get outputs (feedthrough output pass) */
int bench_io(Stepper *s)
{
    int status;

    s->failed = 0;
    if ((status = set_inputs(s)) > 1) {
        s->failed = 1;
        s->status = status;
        return status;
    }
    if ((status = get_outputs(s)) > 1) {
        s->failed = 3;
        s->status = status;
        return status;
    }
    return 0;
}

/* n ticks of a block running alone with its inputs held, from tick k0 (t = k * h, never an
   accumulated sum): each tick steps (bench_step; a feedthrough block then sets its inputs and
   reads its outputs again, as the master's output pass does) and copies y into out[i * n_out],
   after checking it finite.  Returns 0 after n ticks, the code of the bench_step / bench_io
   that stopped a tick (s->failed says which call), or -2 when an output is not finite
   (s->failed = 4, s->bad_output its index); *done is the number of rows written. */
int bench_run(Stepper *s, long k0, long n, double h, int feedthrough, double *out, long *done)
{
    long i;
    size_t j;
    int status;

    *done = 0;
    for (i = 0; i < n; i++) {
        status = bench_step(s, (double)(k0 + i) * h, h, !feedthrough);
        if (status == 0 && feedthrough) status = bench_io(s);
        if (status != 0) return status;
        for (j = 0; j < s->n_out; j++) {
            if (!isfinite(s->y[j])) {
                s->failed = 4;
                s->bad_output = (int)j;
                return -2;
            }
        }
        memcpy(out + i * s->n_out, s->y, s->n_out * sizeof(double));
        *done = i + 1;
    }
    return 0;
}
