/* Fused kernel evaluation for the surrogate's prediction path.
 *
 * For p stacked outputs, m queries and n training points in 4-D, all in kernel units
 * (see kernels.py: the correlation is a function of the squared distance q alone):
 *   matern52 (kind 0): (1 + s + q / 3) exp(-s), s = sqrt(q);
 *   se       (kind 1): exp(-q).
 * Distances come from explicit differences (exact to rounding).  One pass over the
 * training points per query, vectorised over them (OpenMP SIMD; exp from glibc's
 * libmvec where available): numpy needs seven passes over an (m, n) array for this.
 *
 * correlations(kind, queries, train, out, p, m, n): out[k, i, j] = corr(queries[k, i], train[k, :, j])
 * means(kind, queries, train, weights, out, p, m, n): out[k, i] = sum_j weights[k, j] corr(...)
 * variances(...): the predictive variance's triangular product for one query (see below).
 * queries (p, m, 4), train (p, 4, n) (transposed: one row per input), weights (p, n), out:
 * C-contiguous float64 buffers (anything else is refused); the GIL is released while they run.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#if defined(__x86_64__) && defined(__GLIBC__)
#pragma omp declare simd notinbranch
#endif
extern double exp(double);

#define DIMENSIONS 4

static inline double correlation(int kind, const double *a, const double *b, Py_ssize_t n, Py_ssize_t j)
{
    double t0 = a[0] - b[j], t1 = a[1] - b[n + j], t2 = a[2] - b[2 * n + j], t3 = a[3] - b[3 * n + j];
    double q = t0 * t0 + t1 * t1 + t2 * t2 + t3 * t3;
    if (kind == 1)
        return exp(-q);
    double s = sqrt(q);
    return (1.0 + s + q * (1.0 / 3.0)) * exp(-s);
}

static void correlation_row(int kind, const double *a, const double *b, Py_ssize_t n, double *out)
{
    if (kind == 0) {
#pragma omp simd
        for (Py_ssize_t j = 0; j < n; j++)
            out[j] = correlation(0, a, b, n, j);
    } else {
#pragma omp simd
        for (Py_ssize_t j = 0; j < n; j++)
            out[j] = correlation(1, a, b, n, j);
    }
}

static double mean_row(int kind, const double *a, const double *b, const double *w, Py_ssize_t n)
{
    double sum = 0.0;
    if (kind == 0) {
#pragma omp simd reduction(+ : sum)
        for (Py_ssize_t j = 0; j < n; j++)
            sum += w[j] * correlation(0, a, b, n, j);
    } else {
#pragma omp simd reduction(+ : sum)
        for (Py_ssize_t j = 0; j < n; j++)
            sum += w[j] * correlation(1, a, b, n, j);
    }
    return sum;
}

/* A C-contiguous buffer of obj in view whose items are of struct format `format` (0),
 * else -1 with ValueError set. */
static int get_array(PyObject *obj, Py_buffer *view, int writable, const char *name, const char *format,
                     Py_ssize_t itemsize, const char *type)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) < 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s %s array", name, writable ? " writable" : "", type);
        return -1;
    }
    if (view->itemsize != itemsize || !view->format || strcmp(view->format, format) != 0) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous %s array", name, type);
        return -1;
    }
    return 0;
}

static int get_doubles(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    return get_array(obj, view, writable, name, "d", sizeof(double), "float64");
}

typedef struct {
    const char *name;
    int writable;
    int integer; /* int64, else float64 */
} BufferSpec;

static void release_buffers(Py_buffer *views, int count)
{
    for (int i = 0; i < count; i++)
        PyBuffer_Release(&views[i]);
}

/* The buffers of objects as specs say (0), else -1 with ValueError set and nothing held. */
static int get_buffers(PyObject **objects, Py_buffer *views, const BufferSpec *specs, int count)
{
    for (int i = 0; i < count; i++) {
        int failed = specs[i].integer
                         ? get_array(objects[i], &views[i], 0, specs[i].name, "l", sizeof(long), "int64")
                         : get_doubles(objects[i], &views[i], specs[i].writable, specs[i].name);
        if (failed) {
            release_buffers(views, i);
            return -1;
        }
    }
    return 0;
}

/* 0 if every buffer has the size its shape needs, else -1 with ValueError set. */
static int check_sizes(int kind, Py_ssize_t p, Py_ssize_t m, Py_ssize_t n, const Py_buffer *queries,
                       const Py_buffer *train, const Py_buffer *weights, const Py_buffer *out, Py_ssize_t out_items)
{
    if (kind != 0 && kind != 1) {
        PyErr_Format(PyExc_ValueError, "kind=%d is unknown: allowed 0 (matern52) or 1 (se)", kind);
        return -1;
    }
    if (p < 0 || m < 0 || n < 0 || queries->len != (Py_ssize_t)sizeof(double) * p * m * DIMENSIONS
        || train->len != (Py_ssize_t)sizeof(double) * p * DIMENSIONS * n
        || (weights && weights->len != (Py_ssize_t)sizeof(double) * p * n)
        || out->len != (Py_ssize_t)sizeof(double) * out_items) {
        PyErr_SetString(PyExc_ValueError, "buffer sizes do not match the shapes (p, m, 4), (p, 4, n), (p, n)");
        return -1;
    }
    return 0;
}

static PyObject *correlations(PyObject *self, PyObject *args)
{
    static const BufferSpec specs[3] = {{"queries", 0, 0}, {"train", 0, 0}, {"out", 1, 0}};
    PyObject *objects[3];
    Py_buffer views[3];
    int kind;
    Py_ssize_t p, m, n;
    if (!PyArg_ParseTuple(args, "iOOOnnn", &kind, &objects[0], &objects[1], &objects[2], &p, &m, &n)
        || get_buffers(objects, views, specs, 3) < 0)
        return NULL;
    int ok = check_sizes(kind, p, m, n, &views[0], &views[1], NULL, &views[2], p * m * n) == 0;
    if (ok) {
        const double *a = views[0].buf, *b = views[1].buf;
        double *c = views[2].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                correlation_row(kind, a + (k * m + i) * DIMENSIONS, b + k * DIMENSIONS * n, n, c + (k * m + i) * n);
        Py_END_ALLOW_THREADS
    }
    release_buffers(views, 3);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

static PyObject *means(PyObject *self, PyObject *args)
{
    static const BufferSpec specs[4] = {{"queries", 0, 0}, {"train", 0, 0}, {"weights", 0, 0}, {"out", 1, 0}};
    PyObject *objects[4];
    Py_buffer views[4];
    int kind;
    Py_ssize_t p, m, n;
    if (!PyArg_ParseTuple(args, "iOOOOnnn", &kind, &objects[0], &objects[1], &objects[2], &objects[3], &p, &m, &n)
        || get_buffers(objects, views, specs, 4) < 0)
        return NULL;
    int ok = check_sizes(kind, p, m, n, &views[0], &views[1], &views[2], &views[3], p * m) == 0;
    if (ok) {
        const double *a = views[0].buf, *b = views[1].buf, *w = views[2].buf;
        double *y = views[3].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                y[k * m + i] = mean_row(kind, a + (k * m + i) * DIMENSIONS, b + k * DIMENSIONS * n, w + k * n, n);
        Py_END_ALLOW_THREADS
    }
    release_buffers(views, 4);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

/* variances(packed, offsets, sizes, correlation, prior, out, p, n):
 * out[k] = prior[k] - |W_k^T c_k|^2 for one query, W_k upper triangular of order sizes[k],
 * stored from packed[offsets[k]] by columns (column j: its j + 1 upper entries); c_k =
 * correlation[k, :sizes[k]] of a (p, n) array.  One call for all outputs. */
static PyObject *variances(PyObject *self, PyObject *args)
{
    static const BufferSpec specs[6] = {{"packed", 0, 0}, {"offsets", 0, 1}, {"sizes", 0, 1},
                                        {"correlation", 0, 0}, {"prior", 0, 0}, {"out", 1, 0}};
    PyObject *objects[6];
    Py_buffer views[6];
    Py_ssize_t p, n;
    if (!PyArg_ParseTuple(args, "OOOOOOnn", &objects[0], &objects[1], &objects[2], &objects[3], &objects[4],
                          &objects[5], &p, &n)
        || get_buffers(objects, views, specs, 6) < 0)
        return NULL;
    const double *packed = views[0].buf;
    const long *offsets = views[1].buf, *sizes = views[2].buf;
    int ok = 1;
    if (p < 0 || n < 0 || views[1].len != (Py_ssize_t)sizeof(long) * p || views[2].len != views[1].len
        || views[3].len != (Py_ssize_t)sizeof(double) * p * n || views[4].len != (Py_ssize_t)sizeof(double) * p
        || views[5].len != views[4].len) {
        PyErr_SetString(PyExc_ValueError, "buffer sizes do not match p outputs and n training points");
        ok = 0;
    }
    for (Py_ssize_t k = 0; ok && k < p; k++)
        if (sizes[k] < 0 || sizes[k] > n || offsets[k] < 0
            || (offsets[k] + sizes[k] * (sizes[k] + 1) / 2) * (Py_ssize_t)sizeof(double) > views[0].len) {
            PyErr_SetString(PyExc_ValueError, "a triangle runs outside packed or exceeds n");
            ok = 0;
        }
    if (ok) {
        const double *c = views[3].buf, *prior = views[4].buf;
        double *out = views[5].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++) {
            const double *column = packed + offsets[k], *ck = c + k * n;
            double squares = 0.0;
            for (Py_ssize_t j = 0; j < sizes[k]; j++) {
                double v = 0.0;
#pragma omp simd reduction(+ : v)
                for (Py_ssize_t i = 0; i <= j; i++)
                    v += column[i] * ck[i];
                squares += v * v;
                column += j + 1;
            }
            out[k] = prior[k] - squares;
        }
        Py_END_ALLOW_THREADS
    }
    release_buffers(views, 6);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"correlations", correlations, METH_VARARGS,
     "correlations(kind, queries, train, out, p, m, n): kernel correlations into out (p, m, n)"},
    {"means", means, METH_VARARGS,
     "means(kind, queries, train, weights, out, p, m, n): weighted sums of the correlations into out (p, m)"},
    {"variances", variances, METH_VARARGS,
     "variances(packed, offsets, sizes, correlation, prior, out, p, n): prior - |W^T c|^2 per output, one query"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "Fused kernel evaluation (see kernels.py).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
