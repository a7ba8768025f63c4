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
 * queries (p, m, 4), train (p, 4, n) (transposed: one row per input), weights (p, n), out
 * C-contiguous float64 buffers; the GIL is released while they run.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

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
    Py_buffer queries, train, out;
    Py_ssize_t p, m, n;
    if (!PyArg_ParseTuple(args, "iy*y*w*nnn", &kind, &queries, &train, &out, &p, &m, &n))
        return NULL;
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
    Py_buffer queries, train, weights, out;
    Py_ssize_t p, m, n;
    if (!PyArg_ParseTuple(args, "iy*y*y*w*nnn", &kind, &queries, &train, &weights, &out, &p, &m, &n))
        return NULL;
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

static PyMethodDef methods[] = {
    {"correlations", correlations, METH_VARARGS,
     "correlations(kind, queries, train, out, p, m, n): kernel correlations into out (p, m, n)"},
    {"means", means, METH_VARARGS,
     "means(kind, queries, train, weights, out, p, m, n): weighted sums of the correlations into out (p, m)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "Fused kernel evaluation (see kernels.py).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
