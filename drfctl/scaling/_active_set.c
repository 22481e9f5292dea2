/* The per-cycle QP's active-set step, compiled: drfctl.scaling._active_set.iterate.
 *
 * The same primal-dual active-set iterations as drfctl.scaling.qp._active_set_iterations
 * (the numpy reference, used where this module is not built), for the box QP
 *     minimise 1/2 x^T P x + c^T x  subject to  lo <= x <= hi,  m = len(x) <= MAX_M:
 * fix the bounds in the set, solve the reduced KKT system exactly (LU with partial
 * pivoting), accept if x is within the bounds (1e-12) and every fixed bound's multiplier
 * has the right sign, else fix the bounds x crosses and free those whose multiplier has
 * the wrong sign (Hintermueller, Ito and Kunisch 2002). A singular reduced system gives
 * NaN, which every comparison rejects, exactly as in the reference.
 *
 * The numpy version spends ~50 us per call on ~20 calls into numpy for 7 x 7 matrices;
 * this spends well under 1 us in arithmetic. The results agree with the reference to
 * round-off (its LU and products are LAPACK's and BLAS's, with another summation order).
 *
 * Only the buffer protocol is used (no numpy headers): the caller passes C-contiguous
 * float64 P (m x m), c, lo, hi, bool at_lo, at_up (m), the iteration count, and writable
 * float64 x and bool lo_out, up_out (m) for the solution and its active set.
 * Returns 0 (no solution within max_iter), 1 (solved on the given set) or 2 (solved on
 * another set, written to lo_out/up_out).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define MAX_M 16 /* variables: n joints + 1 (n <= 15) */

/* Solve a x = b in place (a: k x k row-major, overwritten by its LU; b -> x).
 * Returns 0, or -1 for a zero pivot (x then NaN, as numpy's solve gives). */
static int lu_solve(double *a, double *b, int k) {
    for (int j = 0; j < k; ++j) {
        int p = j;
        double best = fabs(a[j * k + j]);
        for (int i = j + 1; i < k; ++i) {
            double v = fabs(a[i * k + j]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        if (!(best > 0.0)) { /* zero or NaN pivot */
            for (int i = 0; i < k; ++i) b[i] = NAN;
            return -1;
        }
        if (p != j) {
            for (int l = 0; l < k; ++l) {
                double t = a[j * k + l];
                a[j * k + l] = a[p * k + l];
                a[p * k + l] = t;
            }
            double t = b[j];
            b[j] = b[p];
            b[p] = t;
        }
        double pivot = a[j * k + j];
        for (int i = j + 1; i < k; ++i) {
            double f = a[i * k + j] / pivot;
            a[i * k + j] = f;
            for (int l = j + 1; l < k; ++l) a[i * k + l] -= f * a[j * k + l];
            b[i] -= f * b[j];
        }
    }
    for (int i = k - 1; i >= 0; --i) {
        double s = b[i];
        for (int l = i + 1; l < k; ++l) s -= a[i * k + l] * b[l];
        b[i] = s / a[i * k + i];
    }
    return 0;
}

/* One primal-dual active-set run; returns 0 / 1 / 2 as the module docstring says. */
static int iterate(const double *P, const double *c, const double *lo, const double *hi,
                   const char *at_lo0, const char *at_up0, int m, int max_iter, double *x,
                   char *lo_out, char *up_out) {
    char at_lo[MAX_M], at_up[MAX_M];
    int free_idx[MAX_M], fixed_idx[MAX_M];
    double a[MAX_M * MAX_M], rhs[MAX_M], g[MAX_M];
    memcpy(at_lo, at_lo0, (size_t)m);
    memcpy(at_up, at_up0, (size_t)m);
    double cmax = 0.0;
    for (int i = 0; i < m; ++i) {
        double v = fabs(c[i]);
        if (v > cmax) cmax = v; /* NaN never wins, as max(1.0, NaN) in the reference */
    }
    const double tol = 1e-12 * (cmax > 1.0 ? cmax : 1.0);
    int changed = 0;
    for (int it = 0; it < max_iter; ++it) {
        int nf = 0, nF = 0;
        for (int i = 0; i < m; ++i) {
            if (at_lo[i] || at_up[i]) {
                fixed_idx[nF++] = i;
                x[i] = at_lo[i] ? lo[i] : hi[i];
            } else {
                free_idx[nf++] = i;
            }
        }
        if (nf > 0) {
            for (int r = 0; r < nf; ++r) {
                const double *row = P + (size_t)free_idx[r] * m;
                double s = c[free_idx[r]];
                for (int l = 0; l < nF; ++l) s += row[fixed_idx[l]] * x[fixed_idx[l]];
                rhs[r] = -s;
                for (int l = 0; l < nf; ++l) a[r * nf + l] = row[free_idx[l]];
            }
            lu_solve(a, rhs, nf);
            for (int r = 0; r < nf; ++r) x[free_idx[r]] = rhs[r];
        }
        int ok = 1;
        for (int i = 0; i < m; ++i) {
            const double *row = P + (size_t)i * m;
            double s = 0.0;
            for (int l = 0; l < m; ++l) s += row[l] * x[l];
            g[i] = s + c[i];
        }
        char new_lo[MAX_M], new_up[MAX_M];
        for (int i = 0; i < m; ++i) {
            /* NaN fails every comparison: never accepted, as in the reference */
            int in_lo = x[i] >= lo[i] - 1e-12, in_hi = x[i] <= hi[i] + 1e-12;
            double sign = (double)(at_lo[i] != 0) - (double)(at_up[i] != 0);
            if (!in_lo || !in_hi || (nF > 0 && !(sign * g[i] >= -tol))) ok = 0;
            new_lo[i] = (char)((at_lo[i] && g[i] >= -tol) || !in_lo);
            new_up[i] = (char)((at_up[i] && g[i] <= tol) || !in_hi);
        }
        if (ok) {
            for (int i = 0; i < m; ++i) {
                double v = x[i] > lo[i] ? x[i] : lo[i];
                x[i] = v < hi[i] ? v : hi[i];
            }
            memcpy(lo_out, at_lo, (size_t)m);
            memcpy(up_out, at_up, (size_t)m);
            return changed ? 2 : 1;
        }
        memcpy(at_lo, new_lo, (size_t)m);
        memcpy(at_up, new_up, (size_t)m);
        changed = 1;
    }
    return 0;
}

static int take(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t itemsize,
                Py_ssize_t count, const char *name) {
    if (PyObject_GetBuffer(obj, view, writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
                                               : PyBUF_C_CONTIGUOUS) < 0)
        return -1;
    if (view->itemsize != itemsize || view->len != itemsize * count) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd items of %zd bytes", name, count,
                     itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static PyObject *py_iterate(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError,
                        "iterate(P, c, lo, hi, at_lo, at_up, max_iter, x, lo_out, up_out)");
        return NULL;
    }
    long max_iter = PyLong_AsLong(args[6]);
    if (max_iter == -1 && PyErr_Occurred()) return NULL;
    Py_buffer v[9];
    const int order[9] = {1, 2, 3, 4, 5, 7, 8, 9, 0}; /* P last: its size needs m */
    int got = 0;
    PyObject *result = NULL;
    /* c first, to learn m */
    if (PyObject_GetBuffer(args[1], &v[0], PyBUF_C_CONTIGUOUS) < 0) return NULL;
    got = 1;
    Py_ssize_t m = v[0].len / 8;
    if (v[0].itemsize != 8 || m < 1 || m > MAX_M) {
        PyErr_Format(PyExc_ValueError, "c: expected 1 to %d float64 values", MAX_M);
        goto done;
    }
    static const char *names[9] = {"c", "lo", "hi", "at_lo", "at_up", "x", "lo_out", "up_out",
                                   "P"};
    for (; got < 9; ++got) {
        int a = order[got];
        int writable = a >= 7;
        Py_ssize_t itemsize = (a == 4 || a == 5 || a == 8 || a == 9) ? 1 : 8;
        Py_ssize_t count = a == 0 ? m * m : m;
        if (take(args[a], &v[got], writable, itemsize, count, names[got]) < 0) goto done;
    }
    int status = iterate((const double *)v[8].buf, (const double *)v[0].buf,
                         (const double *)v[1].buf, (const double *)v[2].buf,
                         (const char *)v[3].buf, (const char *)v[4].buf, (int)m, (int)max_iter,
                         (double *)v[5].buf, (char *)v[6].buf, (char *)v[7].buf);
    result = PyLong_FromLong(status);
done:
    for (int i = 0; i < got; ++i) PyBuffer_Release(&v[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"iterate", (PyCFunction)(void (*)(void))py_iterate, METH_FASTCALL,
     "iterate(P, c, lo, hi, at_lo, at_up, max_iter, x, lo_out, up_out) -> 0, 1 or 2"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_active_set",
    "The per-cycle QP's active-set iterations, compiled (see drfctl.scaling.qp).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__active_set(void) { return PyModule_Create(&module); }
