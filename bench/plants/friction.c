/* Coulomb friction with sticking (Karnopp) along a rate simulated from rest.
 *
 * The C twin of bench.diagnose.replay.friction_sample, which it must match to the last bit:
 * per sample k the applied angular acceleration a[k] is held, the rate p' = a - c p + f is
 * stepped `sub` times with h / sub, and out[k] is the mean friction over the sample.  The
 * fitter calls this a few hundred times per record; in Python the loop costs ~3 ms a record,
 * here ~0.03 ms.
 */
#include <math.h>

void friction_sim(const double *a, double *out, long n, double level, double c, double h,
                  long sub, double *p_io)
{
    const double dt = h / (double)sub;
    double p = *p_io;
    for (long k = 0; k < n; ++k) {
        const double ak = a[k];
        double acc = 0.0;
        for (long j = 0; j < sub; ++j) {
            double f;
            if (p == 0.0 && -level <= ak && ak <= level) {
                f = -ak;                                    /* stuck: friction holds it */
            } else {
                f = (p > 0.0 || (p == 0.0 && ak > 0.0)) ? -level : level;
                const double p_new = p + dt * (ak - c * p + f);
                if (((p_new < 0.0 && 0.0 < p) || (p < 0.0 && 0.0 < p_new))
                    && -level <= ak && ak <= level) {
                    f = -p / dt - ak + c * p;               /* stops within the step, sticks */
                    p = 0.0;
                } else {
                    p = p_new;
                }
            }
            acc += f;
        }
        out[k] = acc / (double)sub;
    }
    *p_io = p;
}
