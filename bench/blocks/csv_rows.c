/*
 * csv_rows.c -- CSV text of a float64 table at C speed, with Python's own float repr.
 *
 * bench fmu run writes every output of every tick: 2.4 million cells for the quadrotor FMU at
 * 1 ms for 100 s.  Each cell is repr(x) -- the shortest string that reads back as x -- computed
 * by CPython's PyOS_double_to_string (the function float.__repr__ uses), so the text is exactly
 * what the pure-Python writer in bench/blocks/fmu_run.py gives, without a Python object per
 * cell.  Integral values are written without ".0" and -0 as 0 (the writer's convention).
 * Compiled on first use by bench.blocks.fmu_build.shared_library against the running
 * interpreter's headers, loaded with ctypes.PyDLL (the GIL is held: PyMem is used).
 */
#include <Python.h>
#include <string.h>

/* rows (n x m, row-major) as CSV into out (cap bytes); returns the bytes written, -1 when
   out is too small, -2 when the conversion failed (out of memory) */
long bench_csv_rows(const double *x, long n, long m, char *out, long cap)
{
    long pos = 0, i, j;
    for (i = 0; i < n; i++) {
        for (j = 0; j < m; j++) {
            double v = x[i * m + j];
            char sep = (j + 1 < m) ? ',' : '\n';
            if (v == 0.0) { /* 0 and -0 */
                if (pos + 2 > cap) return -1;
                out[pos++] = '0';
                out[pos++] = sep;
                continue;
            }
            /* flags 0: no ".0" added to integral values, unlike float.__repr__ */
            char *s = PyOS_double_to_string(v, 'r', 0, 0, NULL);
            if (s == NULL) return -2;
            size_t len = strlen(s);
            if (pos + (long)len + 1 > cap) {
                PyMem_Free(s);
                return -1;
            }
            memcpy(out + pos, s, len);
            pos += (long)len;
            out[pos++] = sep;
            PyMem_Free(s);
        }
    }
    return pos;
}
