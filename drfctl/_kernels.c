/* drfctl._kernels: the per-cycle numerics of the scaling step, compiled.
 *
 * Each function here is the compiled form of a numpy implementation that stays in the
 * Python module named beside it: that one is the reference (tested against this) and what
 * runs where this module is not built (hatch_build.py compiles it at install). They exist
 * because the per-cycle arrays are tiny (3 to 16 values), where each numpy call costs more
 * than its arithmetic: the step made ~120 such calls a cycle.
 *
 *   active_set       drfctl.scaling.qp._active_set_iterations (the QP's exact solution)
 *   braking_box      drfctl.limits.position.PositionLimit.velocity_box
 *   intersect        drfctl.limits.JointBox.velocity_box (the limits' boxes intersected)
 *   default_box      drfctl.limits.JointBox.velocity_box of the default limits (position,
 *                    velocity, acceleration: the two above, one call)
 *   tracking_residual  drfctl.scaling.terms.tracking.Tracking.residual (after the log3s)
 *   weighted_gram    drfctl.scaling.terms.tracking.Tracking.objective_of
 *   qp_objective     drfctl.scaling.qp.QPScaler's sum of the default terms (tracking, speed
 *                    ratio, damping: the two above and their sum, one call)
 *   path_accel_range drfctl.scaling.envelope.SpeedEnvelope.path_accel_range
 *   min_cap          drfctl.scaling.envelope.SpeedEnvelope.min_cap
 *   envelope_bounds  drfctl.scaling.envelope.EnvelopeCap.bounds (the two above, one call)
 *   smallest_singular_value  drfctl.linalg.smallest_singular_value
 *   window_sum       numpy's sum, for drfctl.scaling.drf.FlyWheel.value
 *   integrate        drfctl.simulate.integrate (the closed loop's q + qdot T and qddot)
 *   drf_input        drfctl.scaling.drf.DelayRecovery.step's input to its scaler (the
 *                    fly-wheel's value, the PID and u, one call)
 *   flywheel_wind    drfctl.scaling.drf.DelayRecovery.step's fly-wheel push after the
 *                    scaler's step (what it winds on, and FlyWheel.push, one call)
 *   planner_motion   drfctl.planner.Planner.setpoint / .pose (the timing law, line or arc,
 *                    orientation spline; the rotation's exp3 and product stay in Python)
 *   hermite_motion   drfctl.stream.RecordedStream._setpoint / ._pose (the spline)
 *   nearest_segments drfctl.nearest.SegmentTree._nearest_numpy (the nearest segment of
 *                    each point: the path errors and path_miss of the metrics and run log)
 *   pack_cycles      drfctl.mcapio.packing.PackedRows.of (a batch of the run log's cycles
 *                    packed to send to its writer process: the same values, one buffer)
 *   keep_cycles      drfctl.mcapio.packing.keep and the list it is kept in (one call)
 *   send_cycles      drfctl.mcapio.logprocess.ItemWriter.send of a batch packed so and
 *                    framed by drfctl.mcapio.packing.frame_cycles (one call: nothing runs
 *                    between taking the loop's rows and sending them)
 *   quaternions      drfctl.rotations.quaternions_xyzw_numpy (Shepperd's method, row by
 *                    row: the run log's tool, desired and frame-tree poses, ~40 numpy calls
 *                    a batch)
 *
 * Element-wise kernels give numpy's bits exactly (IEEE +, -, *, /, sqrt, NaN propagated as
 * np.maximum/np.minimum do; compiled with -ffp-contract=off, so no fused multiply-add);
 * the sums of products (solves, matrix products) agree to round-off, LAPACK and BLAS
 * summing in another order.
 *
 * Arguments are read through the buffer protocol: callers pass C-contiguous float64 (or
 * bool) arrays and writable output arrays of the right sizes, which are checked (ValueError
 * naming the argument). numpy's own arrays (not its subclasses) are read directly through
 * numpy's C API instead, as the buffer protocol would give them: exporting a buffer costs
 * numpy ~0.2 us a call (0.15-0.3 us, measured; it builds the buffer's format and shape
 * first), more than most of these kernels' arithmetic, and the step passes ~50 arrays a
 * cycle, the run log's packer 8 a cycle.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <string.h>
#include <unistd.h>

/* A C-contiguous, aligned, native float64 or bool numpy array (not a subclass) into view,
 * as PyObject_GetBuffer would give it, without numpy's export: 1 if so (view->obj NULL, so
 * PyBuffer_Release does nothing: the caller's reference keeps the array alive, and nothing
 * can resize it while the call holds the GIL), else 0 (the buffer protocol then serves or
 * says why not; a read-only array asked for writable among them). */
static int numpy_view(PyObject *obj, Py_buffer *view, int flags) {
    if (!PyArray_CheckExact(obj)) return 0;
    PyArrayObject *a = (PyArrayObject *)obj;
    int type = PyArray_TYPE(a);
    if ((type != NPY_DOUBLE && type != NPY_BOOL) || !PyArray_IS_C_CONTIGUOUS(a) ||
        !PyArray_ISALIGNED(a) || !PyArray_ISNOTSWAPPED(a))
        return 0;
    int writeable = PyArray_ISWRITEABLE(a);
    if ((flags & PyBUF_WRITABLE) && !writeable) return 0;
    view->buf = PyArray_DATA(a);
    view->obj = NULL;
    view->itemsize = type == NPY_DOUBLE ? 8 : 1;
    view->len = (Py_ssize_t)PyArray_SIZE(a) * view->itemsize;
    view->readonly = !writeable;
    view->ndim = PyArray_NDIM(a);
    view->format = type == NPY_DOUBLE ? "d" : "?";
    view->shape = (Py_ssize_t *)PyArray_DIMS(a);
    view->strides = (Py_ssize_t *)PyArray_STRIDES(a);
    view->suboffsets = NULL;
    view->internal = NULL;
    return 1;
}

/* PyObject_GetBuffer with the format checked: float64 ("d") for 8-byte items, bool ("?")
 * for 1-byte ones, so that an int64 or uint8 array of the right size is refused (ValueError)
 * rather than read as doubles or flags. */
static int get_buffer(PyObject *obj, Py_buffer *view, int flags) {
    if (numpy_view(obj, view, flags)) return 0;
    if (PyObject_GetBuffer(obj, view, flags | PyBUF_FORMAT) < 0) return -1;
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@') ++f;
    int ok = (view->itemsize == 8 && strcmp(f, "d") == 0) ||
             (view->itemsize == 1 && strcmp(f, "?") == 0);
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "expected float64 or bool values, not format '%s'",
                     view->format ? view->format : "B");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#define MAX_M 16 /* QP variables: n joints + 1 (n <= 15) */
#define MAX_N 15 /* joints */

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

/* active_set: the box QP  min 1/2 x^T P x + c^T x  s.t.  lo <= x <= hi  from a start set
 * of fixed bounds: solve the reduced KKT system exactly (LU with partial pivoting), accept
 * if x is within the bounds (1e-12) and every fixed bound's multiplier has the right sign,
 * else fix the bounds x crosses and free those whose multiplier has the wrong sign
 * (Hintermueller, Ito and Kunisch 2002), up to max_iter solves. A singular reduced system
 * gives NaN, which every comparison rejects, as in the reference. Returns 0 (no solution),
 * 1 (solved on the start set) or 2 (on another set, written to lo_out/up_out). */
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
    if (get_buffer(obj, view, writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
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
                        "active_set(P, c, lo, hi, at_lo, at_up, max_iter, x, lo_out, up_out)");
        return NULL;
    }
    long max_iter = PyLong_AsLong(args[6]);
    if (max_iter == -1 && PyErr_Occurred()) return NULL;
    Py_buffer v[9];
    const int order[9] = {1, 2, 3, 4, 5, 7, 8, 9, 0}; /* P last: its size needs m */
    int got = 0;
    PyObject *result = NULL;
    /* c first, to learn m */
    if (get_buffer(args[1], &v[0], PyBUF_C_CONTIGUOUS) < 0) return NULL;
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

/* numpy's np.maximum / np.minimum: NaN if either is NaN, the first of two equal values */
static inline double np_max(double a, double b) {
    return isnan(a) ? a : (isnan(b) ? b : (a >= b ? a : b));
}
static inline double np_min(double a, double b) {
    return isnan(a) ? a : (isnan(b) ? b : (a <= b ? a : b));
}

/* Buffers of the arguments args[first .. first + count): float64 (itemsize 8) or bool
 * (itemsize 1) of `sizes[i]` items, writable where `writable[i]`. */
typedef struct {
    Py_buffer v[24];
    int got;
} Views;

static void release(Views *vs) {
    for (int i = 0; i < vs->got; ++i) PyBuffer_Release(&vs->v[i]);
    vs->got = 0;
}

static int view(Views *vs, PyObject *obj, Py_ssize_t itemsize, Py_ssize_t count, int writable,
                const char *name) {
    Py_buffer *b = &vs->v[vs->got];
    if (take(obj, b, writable, itemsize, count, name) < 0) return -1;
    vs->got++;
    return 0;
}

static double *f64(Views *vs, int i) { return (double *)vs->v[i].buf; }

/* The array of a call that sizes the others, appended to vs: float64, rows x k values with
 * lo <= k <= hi (hi < 0: no bound). Returns k, or -1 with ValueError naming it and vs
 * released. */
static Py_ssize_t sizing_view(Views *vs, PyObject *obj, int writable, Py_ssize_t rows,
                              Py_ssize_t lo, Py_ssize_t hi, const char *name) {
    Py_buffer *b = &vs->v[vs->got];
    if (get_buffer(obj, b, writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS
                                    : PyBUF_C_CONTIGUOUS) < 0) {
        release(vs);
        return -1;
    }
    vs->got++;
    Py_ssize_t k = b->len / (8 * rows);
    if (b->itemsize == 8 && b->len == 8 * rows * k && k >= lo && (hi < 0 || k <= hi)) return k;
    if (rows > 1)
        PyErr_Format(PyExc_ValueError, "%s: expected a %zd x k float64 array, %zd <= k <= %zd",
                     name, rows, lo, hi);
    else if (hi < 0)
        PyErr_Format(PyExc_ValueError, "%s: expected %zd or more float64 values", name, lo);
    else
        PyErr_Format(PyExc_ValueError, "%s: expected %zd to %zd float64 values", name, lo, hi);
    release(vs);
    return -1;
}

/* The position limit's box of joint i (braking_box below; default_box's first box). */
static inline void braking_bounds(const double *q, const double *q_min, const double *q_max,
                                  const double *aT, const double *aT2, const double *two_a,
                                  Py_ssize_t i, double *lo, double *hi) {
    double room_up = np_max(q_max[i] - q[i], 0.0);
    double room_down = np_max(q[i] - q_min[i], 0.0);
    *hi = sqrt(aT2[i] + two_a[i] * room_up) - aT[i];
    *lo = aT[i] - sqrt(aT2[i] + two_a[i] * room_down);
}

/* braking_box(q, q_min, q_max, aT, aT2, two_a, lower, upper): the position limit's box
 *   upper = sqrt(aT2 + two_a max(q_max - q, 0)) - aT,
 *   lower = aT - sqrt(aT2 + two_a max(q - q_min, 0)). */
static PyObject *py_braking_box(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "braking_box(q, q_min, q_max, aT, aT2, two_a, lower, upper)");
        return NULL;
    }
    Views vs = {.got = 0};
    static const char *names[8] = {"q", "q_min", "q_max", "aT", "aT2", "two_a", "lower",
                                   "upper"};
    Py_ssize_t n = sizing_view(&vs, args[0], 0, 1, 1, MAX_N, "q");
    if (n < 0) return NULL;
    for (int i = 1; i < 8; ++i)
        if (view(&vs, args[i], 8, n, i >= 6, names[i]) < 0) {
            release(&vs);
            return NULL;
        }
    const double *q = f64(&vs, 0), *q_min = f64(&vs, 1), *q_max = f64(&vs, 2);
    const double *aT = f64(&vs, 3), *aT2 = f64(&vs, 4), *two_a = f64(&vs, 5);
    double *lower = f64(&vs, 6), *upper = f64(&vs, 7);
    for (Py_ssize_t i = 0; i < n; ++i)
        braking_bounds(q, q_min, q_max, aT, aT2, two_a, i, &lower[i], &upper[i]);
    release(&vs);
    Py_RETURN_NONE;
}

/* default_box(q, q_min, q_max, aT, aT2, two_a, qdot_max, qdot_prev, step, lower, upper)
 * -> bool: JointBox.velocity_box of the default limits in one call: the position limit's
 * braking box (braking_box above), the velocity box [-qdot_max, qdot_max] and the
 * acceleration box [qdot_prev - step, qdot_prev + step] intersected in that order (as
 * intersect below), and whether the box is non-empty. */
static PyObject *py_default_box(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "default_box(q, q_min, q_max, aT, aT2, two_a, "
                                         "qdot_max, qdot_prev, step, lower, upper)");
        return NULL;
    }
    Views vs = {.got = 0};
    static const char *names[11] = {"q",        "q_min",     "q_max", "aT",    "aT2",  "two_a",
                                    "qdot_max", "qdot_prev", "step",  "lower", "upper"};
    Py_ssize_t n = sizing_view(&vs, args[0], 0, 1, 1, MAX_N, "q");
    if (n < 0) return NULL;
    for (int i = 1; i < 11; ++i)
        if (view(&vs, args[i], 8, n, i >= 9, names[i]) < 0) {
            release(&vs);
            return NULL;
        }
    const double *q = f64(&vs, 0), *q_min = f64(&vs, 1), *q_max = f64(&vs, 2);
    const double *aT = f64(&vs, 3), *aT2 = f64(&vs, 4), *two_a = f64(&vs, 5);
    const double *qdot_max = f64(&vs, 6), *qdot_prev = f64(&vs, 7), *step = f64(&vs, 8);
    double *lower = f64(&vs, 9), *upper = f64(&vs, 10);
    int empty = 0;
    for (Py_ssize_t i = 0; i < n; ++i) {
        double lo, hi;
        braking_bounds(q, q_min, q_max, aT, aT2, two_a, i, &lo, &hi);
        lo = np_max(np_max(lo, -qdot_max[i]), qdot_prev[i] - step[i]);
        hi = np_min(np_min(hi, qdot_max[i]), qdot_prev[i] + step[i]);
        lower[i] = lo;
        upper[i] = hi;
        if (lo > hi) empty = 1;
    }
    release(&vs);
    return PyBool_FromLong(!empty);
}

/* intersect(lowers, uppers, lower, upper) -> bool: the element-wise largest of the tuple
 * `lowers` and smallest of `uppers` (in order, as np.maximum / np.minimum chained), and
 * whether the box is non-empty (no lower > upper). */
static PyObject *py_intersect(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4 || !PyTuple_Check(args[0]) || !PyTuple_Check(args[1]) ||
        PyTuple_GET_SIZE(args[0]) != PyTuple_GET_SIZE(args[1]) ||
        PyTuple_GET_SIZE(args[0]) < 1 || PyTuple_GET_SIZE(args[0]) > 10) {
        PyErr_SetString(PyExc_TypeError,
                        "intersect(lowers, uppers, lower, upper): two tuples of 1 to 10 arrays");
        return NULL;
    }
    Views vs = {.got = 0};
    Py_ssize_t k = PyTuple_GET_SIZE(args[0]);
    Py_ssize_t n = sizing_view(&vs, args[2], 1, 1, 1, MAX_N, "lower");
    if (n < 0) return NULL;
    if (view(&vs, args[3], 8, n, 1, "upper") < 0) goto fail;
    for (Py_ssize_t j = 0; j < k; ++j)
        if (view(&vs, PyTuple_GET_ITEM(args[0], j), 8, n, 0, "lowers") < 0 ||
            view(&vs, PyTuple_GET_ITEM(args[1], j), 8, n, 0, "uppers") < 0)
            goto fail;
    double *lower = f64(&vs, 0), *upper = f64(&vs, 1);
    int empty = 0;
    for (Py_ssize_t i = 0; i < n; ++i) {
        double lo = f64(&vs, 2)[i], hi = f64(&vs, 3)[i];
        for (Py_ssize_t j = 1; j < k; ++j) {
            lo = np_max(lo, f64(&vs, 2 + 2 * (int)j)[i]);
            hi = np_min(hi, f64(&vs, 3 + 2 * (int)j)[i]);
        }
        lower[i] = lo;
        upper[i] = hi;
        if (lo > hi) empty = 1;
    }
    release(&vs);
    return PyBool_FromLong(!empty);
fail:
    release(&vs);
    return NULL;
}

static int as_double(PyObject *obj, double *out) {
    *out = PyFloat_AsDouble(obj);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

/* The residual of Tracking.residual: A (6 x n + 1), b (6) from J (6 x n), the setpoints and
 * the two rotation errors; jdq (Jdot qdot, 6) may be NULL; accel = {track_accel,
 * track_alpha}. */
static void residual_core(const double *J, Py_ssize_t n, double T, double v_lin,
                          const double *pa, const double *dpos, const double *omega,
                          const double *pn, const double *p, const double *ra,
                          const double *rn, const double *jdq, double kappa0,
                          const double accel[2], double half_ramp, double *A, double *b) {
    const Py_ssize_t m = n + 1;
    double Td[6], e_now[6];
    for (int r = 0; r < 6; ++r)
        for (Py_ssize_t j = 0; j < n; ++j) A[r * m + j] = J[r * n + j] * -T;
    for (int r = 0; r < 3; ++r) {
        Td[r] = dpos[r] * T;
        Td[r + 3] = omega[r] * T;
        b[r] = pa[r] - p[r];
        b[r + 3] = ra[r];
        e_now[r] = pn[r] - p[r];
        e_now[r + 3] = rn[r];
    }
    for (int r = 0; r < 6; ++r) {
        A[r * m + n] = Td[r];
        b[r] -= Td[r] * v_lin;
    }
    if (jdq != NULL) {
        const double half_T2 = 0.5 * T * T;
        for (int r = 0; r < 6; ++r) b[r] -= half_T2 * jdq[r];
    }
    for (int part = 0; part < 2; ++part) {
        const double *e = e_now + 3 * part;
        double kappa = kappa0;
        double size = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        if (size > 0.0) {
            double a = accel[part];
            double v = a * (sqrt(half_ramp * half_ramp + 2.0 * size / a) - half_ramp);
            double cap = T * v / size;
            if (cap < kappa) kappa = cap;
        }
        double keep = 1.0 - kappa;
        for (int r = 0; r < 3; ++r) b[3 * part + r] -= keep * e[r];
    }
}

/* P = A^T diag(w) A, c = A^T diag(w) b for A (6 x m). */
static void gram_core(const double *A, const double *w, const double *b, Py_ssize_t m,
                      double *P, double *c) {
    double WA[6 * MAX_M];
    for (int k = 0; k < 6; ++k)
        for (Py_ssize_t j = 0; j < m; ++j) WA[k * m + j] = w[k] * A[k * m + j];
    for (Py_ssize_t i = 0; i < m; ++i) {
        for (Py_ssize_t j = 0; j < m; ++j) {
            double s = 0.0;
            for (int k = 0; k < 6; ++k) s += A[k * m + i] * WA[k * m + j];
            P[i * m + j] = s;
        }
        double s = 0.0;
        for (int k = 0; k < 6; ++k) s += WA[k * m + i] * b[k];
        c[i] = s;
    }
}

/* The residual's 15 inputs (args[0 .. 15)) as views appended to vs, and its scalars:
 * n (J's columns), or -1 with the error set and vs released. On success vs holds J, the 7
 * vectors, then jdot_qdot if not None (*has_jdq). */
static Py_ssize_t residual_inputs(Views *vs, PyObject *const *args, double *T, double *v_lin,
                                  double *kappa0, double accel[2], double *half_ramp,
                                  int *has_jdq) {
    if (as_double(args[1], T) < 0 || as_double(args[2], v_lin) < 0 ||
        as_double(args[11], kappa0) < 0 || as_double(args[12], &accel[0]) < 0 ||
        as_double(args[13], &accel[1]) < 0 || as_double(args[14], half_ramp) < 0)
        return -1;
    Py_ssize_t n = sizing_view(vs, args[0], 0, 6, 1, MAX_N, "J");
    if (n < 0) return -1;
    static const char *names[7] = {"ahead_position", "ahead_dpos", "ahead_omega",
                                   "now_position",   "tool_position", "rot_ahead", "rot_now"};
    for (int i = 0; i < 7; ++i)
        if (view(vs, args[3 + i], 8, 3, 0, names[i]) < 0) goto fail;
    *has_jdq = args[10] != Py_None;
    if (*has_jdq && view(vs, args[10], 8, 6, 0, "jdot_qdot") < 0) goto fail;
    return n;
fail:
    release(vs);
    return -1;
}

/* tracking_residual(J, T, v_lin, ahead_position, ahead_dpos, ahead_omega, now_position,
 *                   tool_position, rot_ahead, rot_now, jdot_qdot, kappa, track_accel,
 *                   track_alpha, half_ramp, A, b):
 * the linearised one-cycle-ahead pose error A x + b of Tracking.residual, given the two
 * rotation errors (the log3s, 3 each) it takes from pinocchio; jdot_qdot may be None. */
static PyObject *py_tracking_residual(PyObject *self, PyObject *const *args,
                                      Py_ssize_t nargs) {
    (void)self;
    if (nargs != 17) {
        PyErr_SetString(PyExc_TypeError, "tracking_residual takes 17 arguments");
        return NULL;
    }
    double T, v_lin, kappa0, accel[2], half_ramp;
    int has_jdq;
    Views vs = {.got = 0};
    Py_ssize_t n = residual_inputs(&vs, args, &T, &v_lin, &kappa0, accel, &half_ramp, &has_jdq);
    if (n < 0) return NULL;
    int a_at = vs.got;
    if (view(&vs, args[15], 8, 6 * (n + 1), 1, "A") < 0 ||
        view(&vs, args[16], 8, 6, 1, "b") < 0) {
        release(&vs);
        return NULL;
    }
    residual_core(f64(&vs, 0), n, T, v_lin, f64(&vs, 1), f64(&vs, 2), f64(&vs, 3), f64(&vs, 4),
                  f64(&vs, 5), f64(&vs, 6), f64(&vs, 7), has_jdq ? f64(&vs, 8) : NULL, kappa0,
                  accel, half_ramp, f64(&vs, a_at), f64(&vs, a_at + 1));
    release(&vs);
    Py_RETURN_NONE;
}

/* weighted_gram(A, w, b, P, c): P = A^T diag(w) A, c = A^T diag(w) b for A (6 x m). */
static PyObject *py_weighted_gram(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "weighted_gram(A, w, b, P, c)");
        return NULL;
    }
    Views vs = {.got = 0};
    Py_ssize_t m = sizing_view(&vs, args[0], 0, 6, 1, MAX_M, "A");
    if (m < 0) return NULL;
    if (view(&vs, args[1], 8, 6, 0, "w") < 0 || view(&vs, args[2], 8, 6, 0, "b") < 0 ||
        view(&vs, args[3], 8, m * m, 1, "P") < 0 || view(&vs, args[4], 8, m, 1, "c") < 0) {
        release(&vs);
        return NULL;
    }
    gram_core(f64(&vs, 0), f64(&vs, 1), f64(&vs, 2), m, f64(&vs, 3), f64(&vs, 4));
    release(&vs);
    Py_RETURN_NONE;
}

/* qp_objective(<the 15 inputs of tracking_residual>, w, R, u, d, qdot_prev, A, b, P, c):
 * the QP's objective of the default terms in one call, the same bits as summing their
 * objectives in numpy (QPScaler's generic sum): the tracking's residual (A, b) and gram
 * (P, c), then + the speed ratio's (R at v, -R u) and + the damping's (d on the joints'
 * diagonal, qdot_prev * -d), each sum element-wise with the zeros of the terms' arrays. */
static PyObject *py_qp_objective(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 24) {
        PyErr_SetString(PyExc_TypeError, "qp_objective takes 24 arguments");
        return NULL;
    }
    double T, v_lin, kappa0, accel[2], half_ramp, R, u, d;
    if (as_double(args[16], &R) < 0 || as_double(args[17], &u) < 0 ||
        as_double(args[18], &d) < 0)
        return NULL;
    int has_jdq;
    Views vs = {.got = 0};
    Py_ssize_t n = residual_inputs(&vs, args, &T, &v_lin, &kappa0, accel, &half_ramp, &has_jdq);
    if (n < 0) return NULL;
    const Py_ssize_t m = n + 1;
    int w_at = vs.got;
    if (view(&vs, args[15], 8, 6, 0, "w") < 0 || view(&vs, args[19], 8, n, 0, "qdot_prev") < 0 ||
        view(&vs, args[20], 8, 6 * m, 1, "A") < 0 || view(&vs, args[21], 8, 6, 1, "b") < 0 ||
        view(&vs, args[22], 8, m * m, 1, "P") < 0 || view(&vs, args[23], 8, m, 1, "c") < 0) {
        release(&vs);
        return NULL;
    }
    const double *w = f64(&vs, w_at), *qdot_prev = f64(&vs, w_at + 1);
    double *A = f64(&vs, w_at + 2), *b = f64(&vs, w_at + 3);
    double *P = f64(&vs, w_at + 4), *c = f64(&vs, w_at + 5);
    residual_core(f64(&vs, 0), n, T, v_lin, f64(&vs, 1), f64(&vs, 2), f64(&vs, 3), f64(&vs, 4),
                  f64(&vs, 5), f64(&vs, 6), f64(&vs, 7), has_jdq ? f64(&vs, 8) : NULL, kappa0,
                  accel, half_ramp, A, b);
    gram_core(A, w, b, m, P, c);
    /* (gram + speed ratio) + damping, element by element as numpy adds the three arrays:
     * the speed ratio's P is R at (v, v), its c -R u at v, zeros elsewhere; the damping's P
     * is d times diag(1, .., 1, 0), its c qdot_prev * -d on the joints and 0 at v */
    const double minus_d = -d, ratio_c = -R * u;
    for (Py_ssize_t i = 0; i < m; ++i) {
        for (Py_ssize_t j = 0; j < m; ++j) {
            double ratio = (i == n && j == n) ? R : 0.0;
            double damping = d * ((i == j && i < n) ? 1.0 : 0.0);
            P[i * m + j] = (P[i * m + j] + ratio) + damping;
        }
        double ratio = i == n ? ratio_c : 0.0;
        double damping = i < n ? qdot_prev[i] * minus_d : 0.0;
        c[i] = (c[i] + ratio) + damping;
    }
    release(&vs);
    Py_RETURN_NONE;
}


/* The gamma_ddot range [lo, hi] of SpeedEnvelope.path_accel_range from rows dq0, dq0 + n
 * (and ddq0's) interpolated at tau, the acceleration limits A (n): lo > hi where none. */
static void accel_range(const double *A, const double *dq0, const double *ddq0, Py_ssize_t n,
                        double tau, double v0, double flat, double *lo_out, double *hi_out) {
    const double *dq1 = dq0 + n, *ddq1 = ddq0 + n;
    double v2 = v0 * v0, lo = -INFINITY, hi = INFINITY;
    for (Py_ssize_t j = 0; j < n; ++j) {
        double a = dq0[j] + tau * (dq1[j] - dq0[j]);
        double b = (ddq0[j] + tau * (ddq1[j] - ddq0[j])) * v2;
        if (fabs(a) > flat) {
            double r1 = (-A[j] - b) / a, r2 = (A[j] - b) / a;
            if (r1 > r2) {
                double t = r1;
                r1 = r2;
                r2 = t;
            }
            if (r1 > lo) lo = r1; /* Python's max(lo, r1) */
            if (r2 < hi) hi = r2; /* min(hi, r2) */
        } else if (fabs(b) > A[j]) {
            lo = INFINITY;
            hi = -INFINITY;
            break;
        }
    }
    *lo_out = lo;
    *hi_out = hi;
}

/* path_accel_range(dq, ddq, qddot_max, i, tau, v0, flat) -> (lo, hi): the gamma_ddot range
 * of SpeedEnvelope.path_accel_range, rows i and i + 1 of dq and ddq (N x n) interpolated at
 * tau; the same scalar operations, so the same bits. */
static PyObject *py_path_accel_range(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "path_accel_range(dq, ddq, qddot_max, i, tau, v0, flat)");
        return NULL;
    }
    double tau, v0, flat;
    Py_ssize_t i = PyLong_AsSsize_t(args[3]);
    if ((i == -1 && PyErr_Occurred()) || as_double(args[4], &tau) < 0 ||
        as_double(args[5], &v0) < 0 || as_double(args[6], &flat) < 0)
        return NULL;
    Views vs = {.got = 0};
    Py_ssize_t n = sizing_view(&vs, args[2], 0, 1, 1, MAX_N, "qddot_max");
    if (n < 0) return NULL;
    if (get_buffer(args[0], &vs.v[1], PyBUF_C_CONTIGUOUS) < 0) goto fail;
    vs.got = 2;
    Py_ssize_t rows = vs.v[1].len / (8 * n);
    if (vs.v[1].itemsize != 8 || vs.v[1].len != 8 * n * rows || i < 0 || i + 1 >= rows) {
        PyErr_SetString(PyExc_ValueError, "dq: expected N x n float64 rows, 0 <= i < N - 1");
        goto fail;
    }
    if (view(&vs, args[1], 8, rows * n, 0, "ddq") < 0) goto fail;
    double lo, hi;
    accel_range(f64(&vs, 0), f64(&vs, 1) + i * n, f64(&vs, 2) + i * n, n, tau, v0, flat, &lo,
                &hi);
    release(&vs);
    return Py_BuildValue("(dd)", lo, hi);
fail:
    release(&vs);
    return NULL;
}

/* smallest_singular_value(J) -> float: of a float64 rows x cols matrix (rows, cols <= 16),
 * by one-sided Jacobi (Hestenes) on the columns of J or of J^T, whichever has the fewer:
 * the min(rows, cols) singular values are the final column norms. Relative accuracy as
 * LAPACK's (the reference, drfctl.linalg), not its bits; NaN in J gives NaN. */
static PyObject *py_smallest_singular_value(PyObject *self, PyObject *const *args,
                                            Py_ssize_t nargs) {
    (void)self;
    if (nargs != 1) {
        PyErr_SetString(PyExc_TypeError, "smallest_singular_value(J)");
        return NULL;
    }
    Py_buffer b;
    if (get_buffer(args[0], &b, PyBUF_C_CONTIGUOUS | PyBUF_ND) < 0) return NULL;
    if (b.itemsize != 8 || b.ndim != 2 || b.shape[0] < 1 || b.shape[1] < 1 ||
        b.shape[0] > MAX_M || b.shape[1] > MAX_M) {
        PyErr_Format(PyExc_ValueError, "J: expected a 2-D float64 array of at most %d x %d",
                     MAX_M, MAX_M);
        PyBuffer_Release(&b);
        return NULL;
    }
    const Py_ssize_t rows = b.shape[0], cols = b.shape[1];
    const double *J = (const double *)b.buf;
    /* W: k columns of length l (column c at W + c * l) */
    const int use_t = cols > rows;
    const int k = (int)(use_t ? rows : cols), l = (int)(use_t ? cols : rows);
    double W[MAX_M * MAX_M];
    for (int c = 0; c < k; ++c)
        for (int i = 0; i < l; ++i) {
            double v = use_t ? J[c * cols + i] : J[i * cols + c];
            if (isnan(v)) {
                PyBuffer_Release(&b);
                return PyFloat_FromDouble(NAN);
            }
            W[c * l + i] = v;
        }
    PyBuffer_Release(&b);
    const double eps = 1e-15;
    for (int sweep = 0; sweep < 60; ++sweep) {
        int rotated = 0;
        for (int p = 0; p < k - 1; ++p)
            for (int q = p + 1; q < k; ++q) {
                double *wp = W + p * l, *wq = W + q * l;
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (int i = 0; i < l; ++i) {
                    alpha += wp[i] * wp[i];
                    beta += wq[i] * wq[i];
                    gamma += wp[i] * wq[i];
                }
                if (gamma == 0.0 || fabs(gamma) <= eps * sqrt(alpha * beta)) continue;
                rotated = 1;
                double zeta = (beta - alpha) / (2.0 * gamma);
                double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double cs = 1.0 / sqrt(1.0 + t * t), sn = cs * t;
                for (int i = 0; i < l; ++i) {
                    double a = wp[i], c2 = wq[i];
                    wp[i] = cs * a - sn * c2;
                    wq[i] = sn * a + cs * c2;
                }
            }
        if (!rotated) break;
    }
    double smallest = INFINITY;
    for (int c = 0; c < k; ++c) {
        double s = 0.0;
        for (int i = 0; i < l; ++i) s += W[c * l + i] * W[c * l + i];
        s = sqrt(s);
        if (s < smallest) smallest = s;
    }
    return PyFloat_FromDouble(smallest);
}

/* numpy's pairwise summation of n contiguous doubles (its DOUBLE_pairwise_sum: 8
 * accumulators in blocks of up to 128 values, halves split at a multiple of 8 above). */
static double pairwise(const double *a, Py_ssize_t n) {
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; ++i) res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        for (int j = 0; j < 8; ++j) r[j] = a[j];
        Py_ssize_t i = 8;
        for (; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; ++j) r[j] += a[i + j];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i) res += a[i];
        return res;
    }
    Py_ssize_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise(a, n2) + pairwise(a + n2, n - n2);
}

/* window_sum(a) -> float: a.sum() of a contiguous float64 vector, the same bits as numpy's
 * (its add.reduce: the identity 0.0 plus the pairwise sum), for the DRF fly-wheel (7). */
static PyObject *py_window_sum(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 1) {
        PyErr_SetString(PyExc_TypeError, "window_sum(a)");
        return NULL;
    }
    Py_buffer b;
    if (get_buffer(args[0], &b, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    if (b.itemsize != 8 || b.format == NULL || strcmp(b.format, "d") != 0) {
        PyErr_SetString(PyExc_ValueError, "a: expected float64 values");
        PyBuffer_Release(&b);
        return NULL;
    }
    double total = 0.0 + pairwise((const double *)b.buf, b.len / 8);
    PyBuffer_Release(&b);
    return PyFloat_FromDouble(total);
}

/* drf_input(pid, window, gain, t, gamma, gamma_dot_ref) -> (u, u_f, e_gamma): the input DRF
 * gives its scaler (6)-(7), DelayRecovery.step's arithmetic before the scaler's step:
 * e_gamma = t - gamma, the fly-wheel u_f = gain * window.sum() (numpy's bits, as
 * window_sum), the PID on e_gamma and u = gamma_dot_ref + C + u_f. pid: float64 [K, Ki,
 * Kd, T, integral, e_prev, started], its last three updated in place as PID.__call__
 * updates its own. */
static PyObject *py_drf_input(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError,
                        "drf_input(pid, window, gain, t, gamma, gamma_dot_ref)");
        return NULL;
    }
    double gain, t, gamma, ref;
    if (as_double(args[2], &gain) < 0 || as_double(args[3], &t) < 0 ||
        as_double(args[4], &gamma) < 0 || as_double(args[5], &ref) < 0)
        return NULL;
    Views vs = {.got = 0};
    Py_ssize_t ff = sizing_view(&vs, args[1], 0, 1, 1, -1, "window");
    if (ff < 0) return NULL;
    if (view(&vs, args[0], 8, 7, 1, "pid") < 0) {
        release(&vs);
        return NULL;
    }
    const double *window = f64(&vs, 0);
    double *pid = f64(&vs, 1);
    const double K = pid[0], Ki = pid[1], Kd = pid[2], T = pid[3];
    const double e = t - gamma;
    const double u_f = gain * (0.0 + pairwise(window, ff));
    pid[4] += e * T;
    const double de = pid[6] != 0.0 ? (e - pid[5]) / T : 0.0;
    pid[5] = e;
    pid[6] = 1.0;
    const double C = K * e + Ki * pid[4] + Kd * de;
    const double u = ref + C + u_f;
    release(&vs);
    return Py_BuildValue("(ddd)", u, u_f, e);
}

/* integrate(q, qdot, qdot_prev, T, q_next, qddot): the closed loop's model of one cycle
 * (drfctl.simulate.integrate): q_next = q + qdot T and qddot = (qdot - qdot_prev) / T,
 * element by element as numpy's two expressions (the same bits). */
static PyObject *py_integrate(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "integrate(q, qdot, qdot_prev, T, q_next, qddot)");
        return NULL;
    }
    double T;
    if (as_double(args[3], &T) < 0) return NULL;
    Views vs = {.got = 0};
    Py_ssize_t n = sizing_view(&vs, args[0], 0, 1, 1, -1, "q");
    if (n < 0) return NULL;
    if (view(&vs, args[1], 8, n, 0, "qdot") < 0 || view(&vs, args[2], 8, n, 0, "qdot_prev") < 0 ||
        view(&vs, args[4], 8, n, 1, "q_next") < 0 || view(&vs, args[5], 8, n, 1, "qddot") < 0) {
        release(&vs);
        return NULL;
    }
    const double *q = f64(&vs, 0), *qdot = f64(&vs, 1), *prev = f64(&vs, 2);
    double *q_next = f64(&vs, 3), *qddot = f64(&vs, 4);
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double step = qdot[i] * T; /* stored, as numpy's temporary: no fused add */
        q_next[i] = q[i] + step;
        qddot[i] = (qdot[i] - prev[i]) / T;
    }
    release(&vs);
    Py_RETURN_NONE;
}

/* flywheel_wind(window, at, gamma_dot, u, override, step_cap, on_cap): DelayRecovery.step's
 * arithmetic after the scaler's step, FlyWheel.push of what it winds on: known = min(u,
 * step_cap) if on_cap else min(u, gamma_dot_cap(override)) (Python's min and the override's
 * cap: the override below 1, else inf), then window[head] = (min(gamma_dot, known) if
 * on_cap else gamma_dot) - known and head = (head + 1) % Ff, where at: float64 [head]. */
static PyObject *py_flywheel_wind(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "flywheel_wind(window, at, gamma_dot, u, override, step_cap, on_cap)");
        return NULL;
    }
    double gamma_dot, u, override, step_cap;
    if (as_double(args[2], &gamma_dot) < 0 || as_double(args[3], &u) < 0 ||
        as_double(args[4], &override) < 0 || as_double(args[5], &step_cap) < 0)
        return NULL;
    int on_cap = PyObject_IsTrue(args[6]);
    if (on_cap < 0) return NULL;
    Views vs = {.got = 0};
    Py_ssize_t ff = sizing_view(&vs, args[0], 1, 1, 1, -1, "window");
    if (ff < 0) return NULL;
    if (view(&vs, args[1], 8, 1, 1, "at") < 0) {
        release(&vs);
        return NULL;
    }
    double *window = f64(&vs, 0), *at = f64(&vs, 1);
    const double head = at[0];
    if (!(head >= 0.0 && head < (double)ff && head == floor(head))) {
        release(&vs);
        PyErr_SetString(PyExc_ValueError, "at: expected a head within the window");
        return NULL;
    }
    const double cap = on_cap ? step_cap : (override < 1.0 ? override : INFINITY);
    const double known = cap < u ? cap : u; /* min(u, cap) */
    const double wound = on_cap && known < gamma_dot ? known : gamma_dot;
    const Py_ssize_t i = (Py_ssize_t)head;
    window[i] = wound - known;
    at[0] = (double)((i + 1) % ff);
    release(&vs);
    Py_RETURN_NONE;
}

/* Python's bisect.bisect_right on n sorted doubles. */
static Py_ssize_t bisect_right(const double *a, Py_ssize_t n, double x) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) / 2;
        if (x < a[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    return lo;
}

/* SpeedEnvelope.cap_at: caps linear between grid points, held at the ends (its _index's
 * clamps as Python's min/max take them). */
static double cap_at(const double *grid, const double *caps, Py_ssize_t n, double x) {
    Py_ssize_t i = bisect_right(grid, n, x) - 1;
    if (0 > i) i = 0;
    if (n - 2 < i) i = n - 2;
    double tau = (x - grid[i]) / (grid[i + 1] - grid[i]);
    tau = (0.0 > tau) ? 0.0 : tau;
    tau = (1.0 < tau) ? 1.0 : tau;
    return caps[i] + tau * (caps[i + 1] - caps[i]);
}

/* SpeedEnvelope.min_cap: the smallest cap over [g0, g1]. */
static double cap_min(const double *grid, const double *caps, Py_ssize_t n, double g0,
                      double g1) {
    Py_ssize_t i0 = bisect_right(grid, n, g0), i1 = bisect_right(grid, n, g1);
    double c0 = cap_at(grid, caps, n, g0), c1 = cap_at(grid, caps, n, g1);
    double result = (c1 < c0) ? c1 : c0; /* min(c0, c1) */
    if (i1 > i0) {
        double m = caps[i0];
        for (Py_ssize_t k = i0 + 1; k < i1; ++k)
            if (caps[k] < m) m = caps[k];
        result = (m < result) ? m : result; /* min(ends, m) */
    }
    return result;
}

/* min_cap(grid, caps, g0, g1) -> float: SpeedEnvelope.min_cap, the smallest cap over
 * [g0, g1], with the same scalar operations and comparisons (the same bits). */
static PyObject *py_min_cap(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "min_cap(grid, caps, g0, g1)");
        return NULL;
    }
    double g0, g1;
    if (as_double(args[2], &g0) < 0 || as_double(args[3], &g1) < 0) return NULL;
    Views vs = {.got = 0};
    Py_ssize_t n = sizing_view(&vs, args[0], 0, 1, 2, -1, "grid");
    if (n < 0) return NULL;
    if (view(&vs, args[1], 8, n, 0, "caps") < 0) {
        release(&vs);
        return NULL;
    }
    double result = cap_min(f64(&vs, 0), f64(&vs, 1), n, g0, g1);
    release(&vs);
    return PyFloat_FromDouble(result);
}

/* Python's float ** 2: libm's pow, as CPython calls it (pow(x, 2) and x * x differ in the
 * last bit for about 1 in 1000 values); the exponent is opaque so that the compiler does
 * not turn the call into x * x. */
static volatile double two = 2.0;
static inline double py_square(double x) { return pow(x, two); }

/* Python's min(max(x, 0.0), 1.0) on floats (max keeps x unless 0.0 > x; min keeps it
 * unless 1.0 < x: NaN stays NaN, -0.0 stays -0.0). */
static inline double unit_clamp(double x) {
    x = (0.0 > x) ? 0.0 : x;
    return (1.0 < x) ? 1.0 : x;
}

/* Python's min(max(i, lo), hi) on ints. */
static inline Py_ssize_t index_clamp(Py_ssize_t i, Py_ssize_t lo, Py_ssize_t hi) {
    i = (lo > i) ? lo : i;
    return (hi < i) ? hi : i;
}

/* The layout of a planner for planner_motion (drfctl.plan_kernel.flatten writes it):
 *   [0] M moves, [1 .. M+1] the timing law's move start times (the last t_end),
 *   [M+2 .. 2M+1] each move's block offset; a block:
 *   [0..4] trapezoid t_acc, t_total, v_peak, accel, length; [5] curve kind (0 line, 1 arc);
 *   [6..15] arc: radius, center, u, w; line: p0, direction; [16] the move's first piece's
 *   number among all moves'; [17] K orientation knots; [18 .. 18+K) their arc lengths;
 *   then per piece (K - 1): turns (0 or 1), log (3), angular rate per arc length (3). */
enum { BLOCK_HEAD = 18, PIECE = 7 };

static int plan_block(const double *d, Py_ssize_t len, Py_ssize_t m, Py_ssize_t M,
                      Py_ssize_t *off, Py_ssize_t *K) {
    double o = d[M + 2 + m];
    if (!(o >= 0.0 && o + BLOCK_HEAD <= (double)len)) return -1;
    *off = (Py_ssize_t)o;
    double k = d[*off + 17];
    if (!(k >= 2.0 && *off + BLOCK_HEAD + k + PIECE * (k - 1.0) <= (double)len)) return -1;
    *K = (Py_ssize_t)k;
    return 0;
}

/* planner_motion(plan, g, position, arg[, dpos, ddpos, omega, domega]) -> piece:
 * Planner.setpoint (8 arguments) or Planner.pose (4) at g [s], already clamped to
 * [0, t_end], with the scalar operations of TimingLaw.at, Trapezoid.at, Arc._scalars /
 * Arc.motion or Line.evaluate / motion_of, and OrientationSpline.motion (the same bits).
 * Returns the number of the orientation piece g is on; where it turns, arg is its
 * tau * log, for the rotation R_piece exp3(arg) the caller takes from pinocchio. */
static PyObject *py_planner_motion(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4 && nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "planner_motion(plan, g, position, arg[, dpos, ddpos, omega, domega])");
        return NULL;
    }
    double g;
    if (as_double(args[1], &g) < 0) return NULL;
    Views vs = {.got = 0};
    Py_ssize_t len = sizing_view(&vs, args[0], 0, 1, 1, -1, "plan");
    if (len < 0) return NULL;
    static const char *names[8] = {"plan", "g", "position", "arg", "dpos", "ddpos", "omega",
                                   "domega"};
    for (Py_ssize_t a = 2; a < nargs; ++a)
        if (view(&vs, args[a], 8, 3, 1, names[a]) < 0) {
            release(&vs);
            return NULL;
        }
    const double *d = f64(&vs, 0);
    Py_ssize_t M, off, K;
    if (!(d[0] >= 1.0 && 2.0 * d[0] + 2.0 <= (double)len)) goto bad;
    M = (Py_ssize_t)d[0];
    /* TimingLaw.at */
    const double *starts = d + 1;
    Py_ssize_t m = index_clamp(bisect_right(starts, M + 1, g) - 1, 0, M - 1);
    if (plan_block(d, len, m, M, &off, &K) < 0) goto bad;
    const double *b = d + off;
    double ta = b[0], tt = b[1], v = b[2], acc = b[3], length = b[4];
    double tau = g - starts[m], ell, ed, edd;
    if (tau <= 0.0) {
        ell = 0.0, ed = 0.0, edd = 0.0;
    } else if (tau >= tt) {
        ell = length, ed = 0.0, edd = 0.0;
    } else if (tau < ta) {
        ell = 0.5 * acc * py_square(tau), ed = acc * tau, edd = acc;
    } else if (tau <= tt - ta) {
        ell = 0.5 * acc * py_square(ta) + v * (tau - ta), ed = v, edd = 0.0;
    } else {
        double r = tt - tau;
        ell = length - 0.5 * acc * py_square(r), ed = acc * r, edd = -acc;
    }
    double *pos = f64(&vs, 1), *arg = f64(&vs, 2);
    int full = nargs == 8;
    double t[3], k[3];
    const double *c = b + 6;
    if (b[5] == 1.0) { /* Arc._scalars */
        double r = c[0], phi = ell / r, cs = cos(phi), sn = sin(phi), ns = -sn;
        for (int j = 0; j < 3; ++j) {
            double rj = cs * c[4 + j] + sn * c[7 + j];
            pos[j] = c[1 + j] + r * rj;
            t[j] = ns * c[4 + j] + cs * c[7 + j];
            k[j] = -rj / r;
        }
        if (full) {
            double ed2 = py_square(ed), *dpos = f64(&vs, 3), *ddpos = f64(&vs, 4);
            for (int j = 0; j < 3; ++j) {
                dpos[j] = t[j] * ed;
                ddpos[j] = k[j] * ed2 + t[j] * edd;
            }
        }
    } else { /* Line.evaluate, motion_of: curvature zero */
        for (int j = 0; j < 3; ++j) pos[j] = c[j] + ell * c[3 + j];
        if (full) {
            double ed2 = py_square(ed), *dpos = f64(&vs, 3), *ddpos = f64(&vs, 4);
            for (int j = 0; j < 3; ++j) {
                dpos[j] = c[3 + j] * ed;
                ddpos[j] = 0.0 * ed2 + c[3 + j] * edd;
            }
        }
    }
    /* OrientationSpline._piece, _rotation's tau, motion's rates */
    const double *ells = b + BLOCK_HEAD;
    Py_ssize_t i = index_clamp(bisect_right(ells, K, ell) - 1, 0, K - 2);
    const double *piece = ells + K + PIECE * i;
    if (piece[0] != 0.0) {
        double s = unit_clamp((ell - ells[i]) / (ells[i + 1] - ells[i]));
        for (int j = 0; j < 3; ++j) arg[j] = s * piece[1 + j];
    }
    if (full) {
        double *omega = f64(&vs, 5), *domega = f64(&vs, 6);
        for (int j = 0; j < 3; ++j) {
            omega[j] = piece[4 + j] * ed;
            domega[j] = piece[4 + j] * edd;
        }
    }
    double first = b[16];
    release(&vs);
    return PyLong_FromSsize_t((Py_ssize_t)first + i);
bad:
    release(&vs);
    PyErr_SetString(PyExc_ValueError, "plan: not a flattened planner");
    return NULL;
}

/* hermite_motion(grid, positions, tangents, logs, g, position, arg[, dpos, ddpos]) -> i:
 * RecordedStream._setpoint (9 arguments) or ._pose (7) at g [s], already clamped to
 * [0, t_end]: the cubic Hermite spline through the N samples (grid N, positions and
 * tangents N x 3) with the scalar operations of _interval, _hermite and _position (the
 * same bits). Returns the sample interval i; arg is its s * log (logs (N - 1) x 3), for the
 * rotation R_i exp3(arg) the caller takes from pinocchio. */
static PyObject *py_hermite_motion(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7 && nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "hermite_motion(grid, positions, tangents, logs, g, "
                                         "position, arg[, dpos, ddpos])");
        return NULL;
    }
    double g;
    if (as_double(args[4], &g) < 0) return NULL;
    Views vs = {.got = 0};
    Py_ssize_t n = sizing_view(&vs, args[0], 0, 1, 2, -1, "grid");
    if (n < 0) return NULL;
    static const char *names[9] = {"grid", "positions", "tangents", "logs", "g",
                                   "position", "arg", "dpos", "ddpos"};
    for (Py_ssize_t a = 1; a < nargs; ++a) {
        if (a == 4) continue;
        Py_ssize_t count = a == 1 || a == 2 ? 3 * n : (a == 3 ? 3 * (n - 1) : 3);
        if (view(&vs, args[a], 8, count, a >= 5, names[a]) < 0) {
            release(&vs);
            return NULL;
        }
    }
    const double *grid = f64(&vs, 0);
    Py_ssize_t i = index_clamp(bisect_right(grid, n, g) - 1, 0, n - 2);
    double g0 = grid[i], h = grid[i + 1] - g0;
    double s = unit_clamp((g - g0) / h);
    const double *p0 = f64(&vs, 1) + 3 * i, *p1 = p0 + 3;
    const double *m0 = f64(&vs, 2) + 3 * i, *m1 = m0 + 3;
    const double *log = f64(&vs, 3) + 3 * i;
    double *pos = f64(&vs, 4), *arg = f64(&vs, 5);
    double s2 = s * s, s3 = s * s * s;
    double a0 = 2 * s3 - 3 * s2 + 1, a1 = (s3 - 2 * s2 + s) * h, a2 = -2 * s3 + 3 * s2,
           a3 = (s3 - s2) * h;
    for (int j = 0; j < 3; ++j) {
        pos[j] = a0 * p0[j] + a1 * m0[j] + a2 * p1[j] + a3 * m1[j];
        arg[j] = s * log[j];
    }
    if (nargs == 9) {
        double b0 = 6 * s2 - 6 * s, b1 = (3 * s2 - 4 * s + 1) * h, b2 = -6 * s2 + 6 * s,
               b3 = (3 * s2 - 2 * s) * h;
        double c0 = 12 * s - 6, c1 = (6 * s - 4) * h, c2 = -12 * s + 6, c3 = (6 * s - 2) * h;
        double h2 = py_square(h), *dpos = f64(&vs, 6), *ddpos = f64(&vs, 7);
        for (int j = 0; j < 3; ++j) {
            dpos[j] = (b0 * p0[j] + b1 * m0[j] + b2 * p1[j] + b3 * m1[j]) / h;
            ddpos[j] = (c0 * p0[j] + c1 * m0[j] + c2 * p1[j] + c3 * m1[j]) / h2;
        }
    }
    release(&vs);
    return PyLong_FromSsize_t(i);
}

/* envelope_bounds(grid, caps, dq, ddq, qddot_max, g, v0, T, gamma_dot_max, flat)
 *   -> (lift, cap):
 * EnvelopeCap.bounds at gamma g [s] and gamma_dot_prev v0 [-] on the envelope's grid (N),
 * caps (N), dq and ddq (N x n) and qddot_max (n): its _index, path_accel_range, the
 * reach of one cycle and min_cap, with the same scalar operations and Python's min / max
 * (the same bits). */
static PyObject *py_envelope_bounds(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "envelope_bounds(grid, caps, dq, ddq, qddot_max, g, "
                                         "v0, T, gamma_dot_max, flat)");
        return NULL;
    }
    double g, v0, T, gdm, flat;
    if (as_double(args[5], &g) < 0 || as_double(args[6], &v0) < 0 ||
        as_double(args[7], &T) < 0 || as_double(args[8], &gdm) < 0 ||
        as_double(args[9], &flat) < 0)
        return NULL;
    Views vs = {.got = 0};
    Py_ssize_t N = sizing_view(&vs, args[0], 0, 1, 2, -1, "grid");
    if (N < 0) return NULL;
    Py_ssize_t n = sizing_view(&vs, args[4], 0, 1, 1, MAX_N, "qddot_max");
    if (n < 0) return NULL;
    if (view(&vs, args[1], 8, N, 0, "caps") < 0 || view(&vs, args[2], 8, N * n, 0, "dq") < 0 ||
        view(&vs, args[3], 8, N * n, 0, "ddq") < 0) {
        release(&vs);
        return NULL;
    }
    const double *grid = f64(&vs, 0), *A = f64(&vs, 1), *caps = f64(&vs, 2);
    /* SpeedEnvelope._index */
    Py_ssize_t i = index_clamp(bisect_right(grid, N, g) - 1, 0, N - 2);
    double tau = unit_clamp((g - grid[i]) / (grid[i + 1] - grid[i]));
    double lo, hi, upper_reach, lift;
    accel_range(A, f64(&vs, 3) + i * n, f64(&vs, 4) + i * n, n, tau, v0, flat, &lo, &hi);
    if (lo <= hi) {
        upper_reach = v0 + T * hi;
        lift = v0 + T * lo;
        lift = (0.0 > lift) ? 0.0 : lift; /* max(lift, 0.0) */
    } else {
        upper_reach = INFINITY;
        lift = -INFINITY;
    }
    double span = T * ((gdm < upper_reach) ? gdm : upper_reach); /* min(reach, gdm) */
    span = (0.0 > span) ? 0.0 : span;                             /* max(span, 0.0) */
    double cap = cap_min(grid, caps, N, g, g + span);
    cap = (upper_reach < cap) ? upper_reach : cap; /* min(min_cap, reach) */
    release(&vs);
    return Py_BuildValue("(dd)", (cap < lift) ? cap : lift, cap); /* min(lift, cap), cap */
}


/* The squared distance [m^2] of p to the segment a -> a + seg (len2 = seg . seg) as
 * drfctl.nearest.SegmentTree._leaf_distances computes it: tau = (rel . seg) / len2 summed
 * (r0 s0 + r2 s2) + r1 s1 (drfctl.nearest.dot3), clipped into [0, 1] (0 for a point,
 * len2 = 0), then (e0^2 + e1^2) + e2^2. */
static inline double leaf_d2(const double *p, const double *a, const double *seg,
                             double len2) {
    double r0 = p[0] - a[0], r1 = p[1] - a[1], r2 = p[2] - a[2];
    double tau = 0.0;
    if (len2 > 0.0) {
        double dot = (r0 * seg[0] + r2 * seg[2]) + r1 * seg[1];
        tau = dot / len2;
    }
    tau = (tau < 0.0) ? 0.0 : ((tau > 1.0) ? 1.0 : tau); /* np.clip (not NaN here) */
    double e0 = r0 - tau * seg[0], e1 = r1 - tau * seg[1], e2 = r2 - tau * seg[2];
    return (e0 * e0 + e1 * e1) + e2 * e2;
}

#define MAX_LEVELS 40
#define BRANCH 8

/* nearest_segments(a, seg, len2, centers, radii, sizes, points, out): for each of the
 * points (N, 3), the index of its nearest segment (written to out as a float64), the one
 * drfctl.nearest.SegmentTree._nearest finds: the smallest squared distance by leaf_d2,
 * ties to the lower index. The hierarchy is the tree's levels, leaves first, their centers
 * (K, 3) and radii (K,) concatenated and their sizes (L,) given (sizes[0] = M segments,
 * each next ceil(size / 8), the last 1). Depth first from the top, each point seeded with
 * the previous point's segment (a trace's points are near each other), a node skipped
 * when its sphere's nearest possible distance |p - c| - r is beyond the best distance
 * found (with the numpy version's margin for round-off): exact, in O(log M) a point for a
 * coherent query. Points must be finite (the caller checks). */
static PyObject *py_nearest_segments(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError,
                        "nearest_segments(a, seg, len2, centers, radii, sizes, points, out)");
        return NULL;
    }
    Views vs = {.got = 0};
    Py_ssize_t m = sizing_view(&vs, args[2], 0, 1, 1, -1, "len2");
    if (m < 0) return NULL;
    if (view(&vs, args[0], 8, 3 * m, 0, "a") < 0 || view(&vs, args[1], 8, 3 * m, 0, "seg") < 0)
        goto fail;
    Py_ssize_t k = sizing_view(&vs, args[4], 0, 1, 1, -1, "radii");
    if (k < 0) return NULL;
    if (view(&vs, args[3], 8, 3 * k, 0, "centers") < 0) goto fail;
    Py_ssize_t levels = sizing_view(&vs, args[5], 0, 1, 1, MAX_LEVELS, "sizes");
    if (levels < 0) return NULL;
    Py_ssize_t n = sizing_view(&vs, args[6], 0, 3, 0, -1, "points");
    if (n < 0) return NULL;
    if (view(&vs, args[7], 8, n, 1, "out") < 0) goto fail;
    const double *len2 = f64(&vs, 0), *a = f64(&vs, 1), *seg = f64(&vs, 2); /* as taken */
    const double *radii = f64(&vs, 3), *centers = f64(&vs, 4), *sizes_f = f64(&vs, 5);
    const double *points = f64(&vs, 6);
    double *out = f64(&vs, 7);
    Py_ssize_t size[MAX_LEVELS], offset[MAX_LEVELS], total = 0;
    for (Py_ssize_t l = 0; l < levels; ++l) {
        Py_ssize_t want = l == 0 ? m : (size[l - 1] + BRANCH - 1) / BRANCH;
        if (!(sizes_f[l] == (double)want)) { /* compared as doubles: no cast of a wild value */
            PyErr_Format(PyExc_ValueError, "sizes: level %zd must have %zd nodes", l, want);
            goto fail;
        }
        size[l] = want;
        offset[l] = total;
        total += size[l];
    }
    if (size[levels - 1] != 1 || total != k) {
        PyErr_SetString(PyExc_ValueError,
                        "sizes: the levels must end in one node and hold every sphere");
        goto fail;
    }
    /* (level, node) pairs still to visit: at most 7 siblings left a level, plus one */
    Py_ssize_t stack_level[BRANCH * MAX_LEVELS + 1], stack_node[BRANCH * MAX_LEVELS + 1];
    Py_ssize_t best = 0;
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double *p = points + 3 * i;
        double best_d2 = leaf_d2(p, a + 3 * best, seg + 3 * best, len2[best]);
        double reach = sqrt(best_d2) * (1.0 + 1e-9) + 1e-12;
        int top = 1;
        stack_level[0] = levels - 1;
        stack_node[0] = 0;
        while (top > 0) {
            --top;
            Py_ssize_t l = stack_level[top], j = stack_node[top];
            if (l == 0) {
                double d2 = leaf_d2(p, a + 3 * j, seg + 3 * j, len2[j]);
                if (d2 < best_d2 || (d2 == best_d2 && j < best)) {
                    best_d2 = d2;
                    best = j;
                    reach = sqrt(best_d2) * (1.0 + 1e-9) + 1e-12;
                }
                continue;
            }
            const double *c = centers + 3 * (offset[l] + j);
            double dx = p[0] - c[0], dy = p[1] - c[1], dz = p[2] - c[2];
            if (sqrt(dx * dx + dy * dy + dz * dz) - radii[offset[l] + j] > reach) continue;
            Py_ssize_t first = j * BRANCH, last = first + BRANCH;
            if (last > size[l - 1]) last = size[l - 1];
            for (Py_ssize_t child = last - 1; child >= first; --child) { /* lowest on top */
                stack_level[top] = l - 1;
                stack_node[top] = child;
                ++top;
            }
        }
        out[i] = (double)best;
    }
    release(&vs);
    Py_RETURN_NONE;
fail:
    release(&vs);
    return NULL;
}


/* pack_cycles(rows, n[, poses]) -> (bytes, statuses, pose_bytes, reported) or None: a
 * batch of the run log's cycles (rows of (CycleState, Command, pose)) as float64 values,
 * 15 + 4 n a cycle: k, t, gamma, gamma_dot_prev, override, the command's u, u_f, e_gamma,
 * gamma_ref, gamma_dot_ref, the step's gamma_dot, solve_time_us, sigma_min, gamma_dot_cap,
 * envelope_cap, then q, qdot_prev, qddot_prev and the step's qdot (n each); statuses: each
 * step's status. Without ``poses`` each row's pose is None, pose_bytes None and reported
 * False; with it each pose is a (position, rotation) tuple, packed into pose_bytes, 24 a
 * cycle: the position (3) and the rotation matrix's rows (3 x 3), then the tool's that the
 * step reported (its tool_position and tool_rotation; zeros where it reported none), and
 * reported is whether every step reported them. None where a value is not of the
 * exact type this layout restores (k an int below 2^53, each scalar a float, each vector a
 * C-contiguous float64 array of n, a position of 3, a rotation of 3 x 3), or a row is not
 * so shaped: the caller then packs the batch the generic way, which keeps every type.
 * CycleState, Command and ScalerStep are tuples (NamedTuples); drfctl.mcapio.packing
 * checks their fields' order against the indices used here. */
#define PACK_SCALARS 15
static PyObject *pack_names[5]; /* CycleState's k, t, gamma, gamma_dot_prev, override */
static PyObject *pack_vectors[3]; /* CycleState's q, qdot_prev, qddot_prev */

static int pack_float(PyObject *obj, double *out) {
    if (!PyFloat_CheckExact(obj)) return 0;
    *out = PyFloat_AS_DOUBLE(obj);
    return 1;
}

/* obj's n float64 values into out if it is a C-contiguous float64 array of shape (n,), or
 * (rows, n / rows) where rows > 0: 1 if so, else 0 */
static int pack_array(PyObject *obj, Py_ssize_t n, Py_ssize_t rows, double *out) {
    Py_buffer b;
    if (!numpy_view(obj, &b, 0) &&
        PyObject_GetBuffer(obj, &b, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyErr_Clear();
        return 0;
    }
    const char *f = b.format ? b.format : "B";
    if (*f == '<' || *f == '=' || *f == '@') ++f;
    int ok = b.itemsize == 8 && strcmp(f, "d") == 0 && b.len == 8 * n;
    if (rows > 0)
        ok = ok && b.ndim == 2 && b.shape[0] == rows && b.shape[1] == n / rows;
    else
        ok = ok && b.ndim == 1;
    if (ok) memcpy(out, b.buf, (size_t)(8 * n));
    PyBuffer_Release(&b);
    return ok;
}

static int pack_vector(PyObject *obj, Py_ssize_t n, double *out) {
    return pack_array(obj, n, 0, out);
}

/* One row into out (PACK_SCALARS + 4 n values); its status (a new reference) into
 * *status. 1 if packed, 0 if not of the layout's types, -1 on an error. */
static int pack_cycle(PyObject *state, PyObject *cmd, Py_ssize_t n, double *out,
                      PyObject **status) {
    if (!PyTuple_Check(cmd) || PyTuple_GET_SIZE(cmd) != 6) return 0;
    PyObject *step = PyTuple_GET_ITEM(cmd, 0);
    if (!PyTuple_Check(step) || PyTuple_GET_SIZE(step) != 9) return 0;
    /* a CycleState is a NamedTuple (k, t, q, qdot_prev, gamma, gamma_dot_prev, qddot_prev,
     * override; drfctl.mcapio.packing checks the order): its fields read by index, else by
     * name (another state object) */
    const int indexed = PyTuple_Check(state) && PyTuple_GET_SIZE(state) == 8;
    static const int scalar_at[5] = {0, 1, 4, 5, 7}, vector_at[3] = {2, 3, 6};
    for (int i = 0; i < 5; ++i) {
        PyObject *v;
        if (indexed) {
            v = PyTuple_GET_ITEM(state, scalar_at[i]);
            Py_INCREF(v);
        } else if ((v = PyObject_GetAttr(state, pack_names[i])) == NULL) {
            return -1;
        }
        int ok;
        if (i == 0) {
            ok = PyLong_CheckExact(v);
            if (ok) {
                long long k = PyLong_AsLongLong(v);
                if (k == -1 && PyErr_Occurred()) {
                    PyErr_Clear();
                    ok = 0;
                }
                ok = ok && k > -(1LL << 53) && k < (1LL << 53);
                out[0] = (double)k;
            }
        } else {
            ok = pack_float(v, &out[i]);
        }
        Py_DECREF(v);
        if (!ok) return 0;
    }
    for (int i = 1; i < 6; ++i)
        if (!pack_float(PyTuple_GET_ITEM(cmd, i), &out[4 + i])) return 0;
    if (!pack_float(PyTuple_GET_ITEM(step, 1), &out[10])) return 0;
    for (int i = 3; i < 7; ++i)
        if (!pack_float(PyTuple_GET_ITEM(step, i), &out[8 + i])) return 0;
    double *vec = out + PACK_SCALARS;
    for (int i = 0; i < 3; ++i) {
        PyObject *v;
        if (indexed) {
            v = PyTuple_GET_ITEM(state, vector_at[i]);
            Py_INCREF(v);
        } else if ((v = PyObject_GetAttr(state, pack_vectors[i])) == NULL) {
            return -1;
        }
        int ok = pack_vector(v, n, vec + i * n);
        Py_DECREF(v);
        if (!ok) return 0;
    }
    if (!pack_vector(PyTuple_GET_ITEM(step, 0), n, vec + 3 * n)) return 0;
    PyObject *s = PyTuple_GET_ITEM(step, 2);
    if (!PyUnicode_CheckExact(s)) return 0;
    Py_INCREF(s);
    *status = s;
    return 1;
}

/* A position (3) and a rotation (3 x 3) into out: 1 if so shaped, else 0 */
static int pack_pose(PyObject *position, PyObject *rotation, double *out) {
    return pack_array(position, 3, 0, out) && pack_array(rotation, 9, 3, out + 3);
}

/* One row into out, its status into *status and, where pose is not NULL, its desired pose
 * and the step's tool pose into pose (*reported cleared if the step reported none) */
static int pack_row(PyObject *row, Py_ssize_t n, double *out, PyObject **status,
                    double *pose, int *reported) {
    if (!PyTuple_CheckExact(row) || PyTuple_GET_SIZE(row) != 3) return 0;
    PyObject *p = PyTuple_GET_ITEM(row, 2), *cmd = PyTuple_GET_ITEM(row, 1);
    if (pose == NULL ? p != Py_None
                     : !PyTuple_Check(p) || PyTuple_GET_SIZE(p) != 2 ||
                           !pack_pose(PyTuple_GET_ITEM(p, 0), PyTuple_GET_ITEM(p, 1), pose))
        return 0;
    int got = pack_cycle(PyTuple_GET_ITEM(row, 0), cmd, n, out, status);
    if (got != 1 || pose == NULL) return got;
    /* pack_cycle checked the command and its step: tuples of 6 and 9 */
    PyObject *step = PyTuple_GET_ITEM(cmd, 0);
    PyObject *position = PyTuple_GET_ITEM(step, 7), *rotation = PyTuple_GET_ITEM(step, 8);
    if (position == Py_None || rotation == Py_None) {
        memset(pose + 12, 0, 12 * sizeof(double));
        *reported = 0;
        return 1;
    }
    if (pack_pose(position, rotation, pose + 12)) return 1;
    Py_CLEAR(*status);
    return 0;
}

static PyObject *py_pack_cycles(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs < 2 || nargs > 3 || !PyList_CheckExact(args[0])) {
        PyErr_SetString(PyExc_TypeError, "pack_cycles(rows: list, n: int, poses: bool = False)");
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[1]);
    if (n == -1 && PyErr_Occurred()) return NULL;
    if (n < 1 || n > MAX_N) {
        PyErr_Format(PyExc_ValueError, "n: expected 1 to %d joints", MAX_N);
        return NULL;
    }
    int with_poses = nargs == 3 ? PyObject_IsTrue(args[2]) : 0;
    if (with_poses < 0) return NULL;
    PyObject *rows = args[0];
    Py_ssize_t count = PyList_GET_SIZE(rows), width = PACK_SCALARS + 4 * n;
    PyObject *data = PyBytes_FromStringAndSize(NULL, count * width * 8);
    PyObject *statuses = PyList_New(count);
    PyObject *poses = with_poses ? PyBytes_FromStringAndSize(NULL, count * 24 * 8) : Py_None;
    if (!with_poses) Py_INCREF(poses);
    if (data == NULL || statuses == NULL || poses == NULL) goto fail;
    double *out = (double *)PyBytes_AS_STRING(data);
    double *pose_out = with_poses ? (double *)PyBytes_AS_STRING(poses) : NULL;
    int reported = with_poses;
    for (Py_ssize_t r = 0; r < count; ++r) {
        PyObject *status = NULL;
        int got = pack_row(PyList_GET_ITEM(rows, r), n, out + r * width, &status,
                           pose_out == NULL ? NULL : pose_out + r * 24, &reported);
        if (got < 0) goto fail;
        if (got == 0) {
            Py_DECREF(data);
            Py_DECREF(statuses);
            Py_DECREF(poses);
            Py_RETURN_NONE;
        }
        PyList_SET_ITEM(statuses, r, status);
    }
    PyObject *result = Py_BuildValue("(OOON)", data, statuses, poses, PyBool_FromLong(reported));
    Py_DECREF(data);
    Py_DECREF(statuses);
    Py_DECREF(poses);
    return result;
fail:
    Py_XDECREF(data);
    Py_XDECREF(statuses);
    Py_XDECREF(poses);
    return NULL;
}

/* send_cycles(writer, rows, n) -> bool: a streamed batch of the run log's cycles handed to
 * its writer process in one call, where nothing can come between taking the rows and
 * sending them (a Python signal handler runs only between bytecodes): the compiled form of
 * drfctl.mcapio.logprocess.ItemWriter.send of a packed batch, framed as
 * drfctl.mcapio.packing.frame_cycles frames it. ``rows`` (rows of (CycleState, Command,
 * None)) are packed as pack_cycles packs them, framed, appended to ``writer._backlog`` (a
 * deque of memoryviews) and ``rows`` emptied; then the backlog is written to ``writer.fd``
 * (non-blocking) as ItemWriter._pump(writer.limit) writes it: head first, until the pipe
 * is full, waiting for room only while more than ``writer.limit`` bytes are held;
 * ``writer.held`` [bytes] is kept. False (nothing done) where there are no rows, or a row
 * is not of the packed layout (or a status not encodable as UTF-8); OSError from the write
 * (BrokenPipeError: the reader is gone), the batch then in the backlog. */
#define FRAME_CYCLES (1ULL << 63) /* drfctl.mcapio.logprocess's flag on a frame's size */
static PyObject *str_fd, *str_backlog, *str_held, *str_limit, *str_append, *str_popleft;

static void put_be(char *p, unsigned long long v, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) {
        p[i] = (char)(v & 0xff);
        v >>= 8;
    }
}

/* rows (of n joints, the int object n) packed by pack_cycles and framed into *frame (a new
 * bytes): 1, or 0 if not of the layout (or a status not encodable as UTF-8), -1 on an error */
static int frame_rows(PyObject *rows, PyObject *n, PyObject **frame) {
    PyObject *pack_args[2] = {rows, n};
    PyObject *packed = py_pack_cycles(NULL, pack_args, 2);
    if (packed == NULL) return -1;
    if (packed == Py_None) {
        Py_DECREF(packed);
        return 0;
    }
    PyObject *data = PyTuple_GET_ITEM(packed, 0), *statuses = PyTuple_GET_ITEM(packed, 1);
    Py_ssize_t count = PyList_GET_SIZE(statuses), data_bytes = PyBytes_GET_SIZE(data);
    Py_ssize_t size = 16 + data_bytes;
    int got = 0;
    for (Py_ssize_t r = 0; r < count; ++r) {
        Py_ssize_t len;
        if (PyUnicode_AsUTF8AndSize(PyList_GET_ITEM(statuses, r), &len) == NULL) {
            PyErr_Clear();
            goto done;
        }
        size += 4 + len;
    }
    got = -1;
    *frame = PyBytes_FromStringAndSize(NULL, 8 + size);
    if (*frame == NULL) goto done;
    char *out = PyBytes_AS_STRING(*frame);
    put_be(out, (unsigned long long)size | FRAME_CYCLES, 8);
    put_be(out + 8, (unsigned long long)count, 8);
    put_be(out + 16, (unsigned long long)data_bytes, 8);
    memcpy(out + 24, PyBytes_AS_STRING(data), (size_t)data_bytes);
    out += 24 + data_bytes;
    for (Py_ssize_t r = 0; r < count; ++r) {
        Py_ssize_t len;
        const char *text = PyUnicode_AsUTF8AndSize(PyList_GET_ITEM(statuses, r), &len);
        put_be(out, (unsigned long long)len, 4);
        memcpy(out + 4, text, (size_t)len);
        out += 4 + len;
    }
    got = 1;
done:
    Py_DECREF(packed);
    return got;
}

/* ItemWriter._pump(most): 0, or -1 with an OSError set */
static int pump(int fd, PyObject *backlog, long long *held, long long most) {
    for (;;) {
        Py_ssize_t waiting = PySequence_Size(backlog);
        if (waiting < 0) return -1;
        if (waiting == 0) return 0;
        PyObject *head = PySequence_GetItem(backlog, 0);
        if (head == NULL) return -1;
        Py_buffer b;
        if (PyObject_GetBuffer(head, &b, PyBUF_SIMPLE) < 0) {
            Py_DECREF(head);
            return -1;
        }
        ssize_t written = write(fd, b.buf, (size_t)b.len);
        int error = errno;
        Py_ssize_t len = b.len;
        PyBuffer_Release(&b);
        if (written < 0) {
            Py_DECREF(head);
            if (error == EINTR) continue; /* its Python handler runs once this call returns */
            if (error != EAGAIN && error != EWOULDBLOCK) {
                errno = error;
                PyErr_SetFromErrno(PyExc_OSError);
                return -1;
            }
            if (*held <= most) return 0;
            struct pollfd room = {fd, POLLOUT, 0};
            Py_BEGIN_ALLOW_THREADS
            poll(&room, 1, -1);
            Py_END_ALLOW_THREADS
            continue;
        }
        *held -= written;
        PyObject *done;
        if (written == len) {
            done = PyObject_CallMethodNoArgs(backlog, str_popleft);
        } else {
            PyObject *rest = PySequence_GetSlice(head, written, len);
            done = rest == NULL || PySequence_SetItem(backlog, 0, rest) < 0 ? NULL : Py_None;
            Py_XINCREF(done);
            Py_XDECREF(rest);
        }
        Py_DECREF(head);
        if (done == NULL) return -1;
        Py_DECREF(done);
    }
}

static int get_long(PyObject *obj, PyObject *name, long long *out) {
    PyObject *v = PyObject_GetAttr(obj, name);
    if (v == NULL) return -1;
    *out = PyLong_AsLongLong(v);
    Py_DECREF(v);
    return *out == -1 && PyErr_Occurred() ? -1 : 0;
}

static PyObject *py_send_cycles(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 3 || !PyList_CheckExact(args[1])) {
        PyErr_SetString(PyExc_TypeError, "send_cycles(writer, rows: list, n: int)");
        return NULL;
    }
    Py_ssize_t n = PyLong_AsSsize_t(args[2]);
    if (n == -1 && PyErr_Occurred()) return NULL;
    if (n < 1 || n > MAX_N) {
        PyErr_Format(PyExc_ValueError, "n: expected 1 to %d joints", MAX_N);
        return NULL;
    }
    PyObject *writer = args[0], *rows = args[1];
    if (PyList_GET_SIZE(rows) == 0) Py_RETURN_FALSE; /* nothing to send */
    long long fd, held, limit;
    if (get_long(writer, str_fd, &fd) < 0 || get_long(writer, str_held, &held) < 0 ||
        get_long(writer, str_limit, &limit) < 0)
        return NULL;
    PyObject *backlog = PyObject_GetAttr(writer, str_backlog);
    if (backlog == NULL) return NULL;
    PyObject *frame = NULL, *view = NULL, *appended = NULL;
    int got = frame_rows(rows, args[2], &frame);
    if (got <= 0) {
        Py_DECREF(backlog);
        if (got < 0) return NULL;
        Py_RETURN_FALSE;
    }
    int rc = -1;
    Py_ssize_t size = PyBytes_GET_SIZE(frame);
    if ((view = PyMemoryView_FromObject(frame)) == NULL) goto done;
    if ((appended = PyObject_CallMethodOneArg(backlog, str_append, view)) == NULL) goto done;
    held += size;
    /* handed over: the batch is the writer's from here, whatever the pipe does */
    if (PyList_SetSlice(rows, 0, PyList_GET_SIZE(rows), NULL) < 0) goto done;
    rc = pump((int)fd, backlog, &held, limit);
    PyObject *held_obj = PyLong_FromLongLong(held);
    if (held_obj == NULL || PyObject_SetAttr(writer, str_held, held_obj) < 0) rc = -1;
    Py_XDECREF(held_obj);
done:
    Py_XDECREF(appended);
    Py_XDECREF(view);
    Py_XDECREF(frame);
    Py_DECREF(backlog);
    if (rc < 0) return NULL;
    Py_RETURN_TRUE;
}

/* keep_cycles(kept, rows, n, factory) -> bool: a batch of the run log's cycles kept for
 * after the loop in one call, where nothing can come between taking the rows and keeping
 * them: ``rows`` (of (CycleState, Command, (position, rotation))) packed as
 * pack_cycles(rows, n, True) packs them, ``factory(*packed)`` (PackedCycles) appended to
 * the list ``kept`` and ``rows`` emptied. The factory runs before anything is taken (its
 * Python code may raise, a KeyboardInterrupt among them: the rows are then untouched).
 * False (nothing done) where there are no rows, or a row is not of the packed layout. */
static PyObject *py_keep_cycles(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4 || !PyList_CheckExact(args[0]) || !PyList_CheckExact(args[1])) {
        PyErr_SetString(PyExc_TypeError, "keep_cycles(kept: list, rows: list, n: int, factory)");
        return NULL;
    }
    if (PyList_GET_SIZE(args[1]) == 0) Py_RETURN_FALSE; /* nothing to keep */
    PyObject *pack_args[3] = {args[1], args[2], Py_True};
    PyObject *packed = py_pack_cycles(NULL, pack_args, 3);
    if (packed == NULL) return NULL;
    if (packed == Py_None) {
        Py_DECREF(packed);
        Py_RETURN_FALSE;
    }
    PyObject *batch = PyObject_Call(args[3], packed, NULL);
    Py_DECREF(packed);
    if (batch == NULL) return NULL;
    int rc = PyList_Append(args[0], batch);
    Py_DECREF(batch);
    if (rc < 0) return NULL;
    /* kept: the rows are emptied before control returns to Python */
    if (PyList_SetSlice(args[1], 0, PyList_GET_SIZE(args[1]), NULL) < 0) return NULL;
    Py_RETURN_TRUE;
}

/* quaternions(R, out): the unit quaternions x, y, z, w (w >= 0) of N rotation matrices R
 * (N x 3 x 3, row-major) into out (N x 4), as drfctl.rotations.quaternions_xyzw computes
 * them with numpy, the same bits: per row the four diagonal sums in numpy's order, the first
 * largest (argmax: a NaN is the largest), s = sqrt(1 + it) * 2 and that branch's quotients,
 * then the sign that makes w >= 0 (a product by +-1, as numpy's). */
static PyObject *py_quaternions(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "quaternions(R, out)");
        return NULL;
    }
    Views vs = {.got = 0};
    Py_ssize_t values = sizing_view(&vs, args[1], 1, 1, 0, -1, "out");
    if (values < 0) return NULL;
    if (values % 4 != 0) {
        PyErr_SetString(PyExc_ValueError, "out: expected N x 4 float64 values");
        release(&vs);
        return NULL;
    }
    Py_ssize_t n = values / 4;
    if (view(&vs, args[0], 8, 9 * n, 0, "R") < 0) {
        release(&vs);
        return NULL;
    }
    double *q = f64(&vs, 0);
    const double *R = f64(&vs, 1);
    for (Py_ssize_t i = 0; i < n; ++i, R += 9, q += 4) {
        const double m00 = R[0], m11 = R[4], m22 = R[8];
        const double diag[4] = {m00 + m11 + m22, m00 - m11 - m22, -m00 + m11 - m22,
                                -m00 - m11 + m22};
        int k = 0;
        if (!isnan(diag[0]))
            for (int j = 1; j < 4; ++j) {
                if (isnan(diag[j])) {
                    k = j;
                    break;
                }
                if (diag[j] > diag[k]) k = j;
            }
        const double s = sqrt(1.0 + diag[k]) * 2.0;
        const double a = R[7] - R[5], b = R[2] - R[6], c = R[3] - R[1];
        const double d = R[1] + R[3], e = R[2] + R[6], f = R[5] + R[7];
        double x, y, z, w;
        switch (k) {
        case 0: x = a / s, y = b / s, z = c / s, w = 0.25 * s; break;
        case 1: x = 0.25 * s, y = d / s, z = e / s, w = a / s; break;
        case 2: x = d / s, y = 0.25 * s, z = f / s, w = b / s; break;
        default: x = e / s, y = f / s, z = 0.25 * s, w = c / s; break;
        }
        const double sign = w < 0.0 ? -1.0 : 1.0;
        q[0] = x * sign, q[1] = y * sign, q[2] = z * sign, q[3] = w * sign;
    }
    release(&vs);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"active_set", (PyCFunction)(void (*)(void))py_iterate, METH_FASTCALL,
     "active_set(P, c, lo, hi, at_lo, at_up, max_iter, x, lo_out, up_out) -> 0, 1 or 2"},
    {"braking_box", (PyCFunction)(void (*)(void))py_braking_box, METH_FASTCALL,
     "braking_box(q, q_min, q_max, aT, aT2, two_a, lower, upper)"},
    {"intersect", (PyCFunction)(void (*)(void))py_intersect, METH_FASTCALL,
     "intersect(lowers, uppers, lower, upper) -> non-empty"},
    {"flywheel_wind", (PyCFunction)(void (*)(void))py_flywheel_wind, METH_FASTCALL,
     "flywheel_wind(window, at, gamma_dot, u, override, step_cap, on_cap)"},
    {"drf_input", (PyCFunction)(void (*)(void))py_drf_input, METH_FASTCALL,
     "drf_input(pid, window, gain, t, gamma, gamma_dot_ref) -> (u, u_f, e_gamma)"},
    {"integrate", (PyCFunction)(void (*)(void))py_integrate, METH_FASTCALL,
     "integrate(q, qdot, qdot_prev, T, q_next, qddot)"},
    {"default_box", (PyCFunction)(void (*)(void))py_default_box, METH_FASTCALL,
     "default_box(q, q_min, q_max, aT, aT2, two_a, qdot_max, qdot_prev, step, lower, upper)"},
    {"qp_objective", (PyCFunction)(void (*)(void))py_qp_objective, METH_FASTCALL,
     "qp_objective(<tracking_residual's 15 inputs>, w, R, u, d, qdot_prev, A, b, P, c)"},
    {"tracking_residual", (PyCFunction)(void (*)(void))py_tracking_residual, METH_FASTCALL,
     "tracking_residual(J, T, v_lin, ahead_position, ahead_dpos, ahead_omega, now_position, "
     "tool_position, rot_ahead, rot_now, jdot_qdot, kappa, track_accel, track_alpha, "
     "half_ramp, A, b)"},
    {"weighted_gram", (PyCFunction)(void (*)(void))py_weighted_gram, METH_FASTCALL,
     "weighted_gram(A, w, b, P, c)"},
    {"smallest_singular_value", (PyCFunction)(void (*)(void))py_smallest_singular_value,
     METH_FASTCALL, "smallest_singular_value(J) -> float"},
    {"window_sum", (PyCFunction)(void (*)(void))py_window_sum, METH_FASTCALL,
     "window_sum(a) -> float (numpy's a.sum())"},
    {"min_cap", (PyCFunction)(void (*)(void))py_min_cap, METH_FASTCALL,
     "min_cap(grid, caps, g0, g1) -> float"},
    {"path_accel_range", (PyCFunction)(void (*)(void))py_path_accel_range, METH_FASTCALL,
     "path_accel_range(dq, ddq, qddot_max, i, tau, v0, flat) -> (lo, hi)"},
    {"planner_motion", (PyCFunction)(void (*)(void))py_planner_motion, METH_FASTCALL,
     "planner_motion(plan, g, position, arg[, dpos, ddpos, omega, domega]) -> piece"},
    {"hermite_motion", (PyCFunction)(void (*)(void))py_hermite_motion, METH_FASTCALL,
     "hermite_motion(grid, positions, tangents, logs, g, position, arg[, dpos, ddpos]) -> i"},
    {"envelope_bounds", (PyCFunction)(void (*)(void))py_envelope_bounds, METH_FASTCALL,
     "envelope_bounds(grid, caps, dq, ddq, qddot_max, g, v0, T, gamma_dot_max, flat) -> "
     "(lift, cap)"},
    {"nearest_segments", (PyCFunction)(void (*)(void))py_nearest_segments, METH_FASTCALL,
     "nearest_segments(a, seg, len2, centers, radii, sizes, points, out)"},
    {"pack_cycles", (PyCFunction)(void (*)(void))py_pack_cycles, METH_FASTCALL,
     "pack_cycles(rows, n[, poses]) -> (bytes, statuses, pose_bytes, reported) or None"},
    {"send_cycles", (PyCFunction)(void (*)(void))py_send_cycles, METH_FASTCALL,
     "send_cycles(writer, rows, n) -> bool"},
    {"keep_cycles", (PyCFunction)(void (*)(void))py_keep_cycles, METH_FASTCALL,
     "keep_cycles(kept, rows, n, factory) -> bool"},
    {"quaternions", (PyCFunction)(void (*)(void))py_quaternions, METH_FASTCALL,
     "quaternions(R, out)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "The per-cycle numerics of the scaling step, compiled (see drfctl/_kernels.c).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    import_array(); /* numpy's C API (ImportError where it cannot be had: numpy then serves) */
    const char *names[5] = {"k", "t", "gamma", "gamma_dot_prev", "override"};
    const char *vectors[3] = {"q", "qdot_prev", "qddot_prev"};
    for (int i = 0; i < 5; ++i)
        if ((pack_names[i] = PyUnicode_InternFromString(names[i])) == NULL) return NULL;
    for (int i = 0; i < 3; ++i)
        if ((pack_vectors[i] = PyUnicode_InternFromString(vectors[i])) == NULL) return NULL;
    PyObject **strs[6] = {&str_fd, &str_backlog, &str_held, &str_limit, &str_append, &str_popleft};
    const char *texts[6] = {"fd", "_backlog", "held", "limit", "append", "popleft"};
    for (int i = 0; i < 6; ++i)
        if ((*strs[i] = PyUnicode_InternFromString(texts[i])) == NULL) return NULL;
    return PyModule_Create(&module);
}
