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
    int kind;
    PyObject *queries_obj, *train_obj, *out_obj;
    Py_buffer queries, train, out;
    Py_ssize_t p, m, n;
    if (!PyArg_ParseTuple(args, "iOOOnnn", &kind, &queries_obj, &train_obj, &out_obj, &p, &m, &n))
        return NULL;
    if (get_doubles(queries_obj, &queries, 0, "queries") < 0)
        return NULL;
    if (get_doubles(train_obj, &train, 0, "train") < 0) {
        PyBuffer_Release(&queries);
        return NULL;
    }
    if (get_doubles(out_obj, &out, 1, "out") < 0) {
        PyBuffer_Release(&queries);
        PyBuffer_Release(&train);
        return NULL;
    }
    int ok = check_sizes(kind, p, m, n, &queries, &train, NULL, &out, p * m * n) == 0;
    if (ok) {
        const double *a = queries.buf, *b = train.buf;
        double *c = out.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                correlation_row(kind, a + (k * m + i) * DIMENSIONS, b + k * DIMENSIONS * n, n, c + (k * m + i) * n);
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&queries);
    PyBuffer_Release(&train);
    PyBuffer_Release(&out);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

static PyObject *means(PyObject *self, PyObject *args)
{
    int kind;
    PyObject *queries_obj, *train_obj, *weights_obj, *out_obj;
    Py_buffer queries, train, weights, out;
    Py_ssize_t p, m, n;
    if (!PyArg_ParseTuple(args, "iOOOOnnn", &kind, &queries_obj, &train_obj, &weights_obj, &out_obj, &p, &m, &n))
        return NULL;
    if (get_doubles(queries_obj, &queries, 0, "queries") < 0)
        return NULL;
    if (get_doubles(train_obj, &train, 0, "train") < 0) {
        PyBuffer_Release(&queries);
        return NULL;
    }
    if (get_doubles(weights_obj, &weights, 0, "weights") < 0) {
        PyBuffer_Release(&queries);
        PyBuffer_Release(&train);
        return NULL;
    }
    if (get_doubles(out_obj, &out, 1, "out") < 0) {
        PyBuffer_Release(&queries);
        PyBuffer_Release(&train);
        PyBuffer_Release(&weights);
        return NULL;
    }
    int ok = check_sizes(kind, p, m, n, &queries, &train, &weights, &out, p * m) == 0;
    if (ok) {
        const double *a = queries.buf, *b = train.buf, *w = weights.buf;
        double *y = out.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                y[k * m + i] = mean_row(kind, a + (k * m + i) * DIMENSIONS, b + k * DIMENSIONS * n, w + k * n, n);
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&queries);
    PyBuffer_Release(&train);
    PyBuffer_Release(&weights);
    PyBuffer_Release(&out);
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
    PyObject *objects[6];
    Py_buffer views[6];
    Py_ssize_t p, n;
    static const char *names[6] = {"packed", "offsets", "sizes", "correlation", "prior", "out"};
    if (!PyArg_ParseTuple(args, "OOOOOOnn", &objects[0], &objects[1], &objects[2], &objects[3], &objects[4],
                          &objects[5], &p, &n))
        return NULL;
    int got = 0, ok = 1;
    for (; got < 6 && ok; got++) {
        int integer = got == 1 || got == 2;
        ok = (integer ? get_array(objects[got], &views[got], 0, names[got], "l", sizeof(long), "int64")
                      : get_doubles(objects[got], &views[got], got == 5, names[got])) == 0;
    }
    if (!ok)
        got--;  /* the failed one holds no buffer */
    const double *packed = ok ? views[0].buf : NULL;
    const long *offsets = ok ? views[1].buf : NULL, *sizes = ok ? views[2].buf : NULL;
    if (ok && (p < 0 || n < 0 || views[1].len != (Py_ssize_t)sizeof(long) * p || views[2].len != views[1].len
               || views[3].len != (Py_ssize_t)sizeof(double) * p * n
               || views[4].len != (Py_ssize_t)sizeof(double) * p || views[5].len != views[4].len)) {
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
    for (int i = 0; i < got; i++)
        PyBuffer_Release(&views[i]);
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
