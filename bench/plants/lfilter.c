/* A linear filter from rest: scipy.signal.lfilter(b, a, x) for one real signal, compiled.
 *
 * The C twin of scipy's own loop (direct form II transposed), which it must match to the last
 * bit: b and a padded with zeros to the same length nc, divided by a[0], then the same
 * products and sums in the same order, from zero delays.  nb, na >= 1 and nb or na >= 2
 * (bench.plants.dsp filters a == [a0] by a convolution, as scipy does); a[0] != 0.
 */

void lfilter(const double *b, long nb, const double *a, long na, const double *x, double *y,
             long n)
{
    const long nc = nb > na ? nb : na;
    const double a0 = a[0];
    double bn[nc], an[nc], z[nc - 1];
    for (long i = 0; i < nc; ++i) {
        bn[i] = (i < nb ? b[i] : 0.0) / a0;
        an[i] = (i < na ? a[i] : 0.0) / a0;
    }
    for (long i = 0; i < nc - 1; ++i)
        z[i] = 0.0;
    for (long k = 0; k < n; ++k) {
        const double xn = x[k];
        const double yn = z[0] + bn[0] * xn;
        for (long i = 0; i < nc - 2; ++i)
            z[i] = z[i + 1] + xn * bn[i + 1] - yn * an[i + 1];
        z[nc - 2] = xn * bn[nc - 1] - yn * an[nc - 1];
        y[k] = yn;
    }
}
