/* Fused kernel evaluation for the surrogate's prediction path.
 *
 * For p stacked outputs, m queries and n training points in d dimensions, all in kernel units
 * (see kernels.py: the correlation is a function of the squared distance q alone):
 *   matern52 (kind 0): (1 + s + q / 3) exp(-s), s = sqrt(q);
 *   se       (kind 1): exp(-q).
 * Distances come from explicit differences (exact to rounding).  One pass over the
 * training points per query, vectorised over them (OpenMP SIMD; exp from glibc's
 * libmvec where available), then for a mean the dot product of that row, still in L1,
 * with the weights: numpy needs seven passes over an (m, n) array for this.
 *
 * correlations(kind, queries, train, out, p, m, n, d): out[k, i, j] = corr(queries[k, i], train[k, :, j])
 * means(kind, queries, train, weights, lengths, out, p, m, n, d): out[k, i] = sum_{j < lengths[k]}
 *   weights[k, j] corr(...) (an output's points beyond its length are a stack's padding: not summed)
 * one_query(...): everything one query's prediction needs, transforms included (see below).
 * queries (p, m, d), train (p, d, n) (transposed: one row per input), weights (p, n), out:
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

#define MAX_DIMENSIONS 16

static inline double from_squared_distance(int kind, double q)
{
    if (kind == 1)
        return exp(-q);
    double s = sqrt(q);
    return (1.0 + s + q * (1.0 / 3.0)) * exp(-s);
}

/* The thesis domain's four inputs, unrolled (the shipped model's query path). */
static inline double correlation4(int kind, const double *a, const double *b, Py_ssize_t stride, Py_ssize_t j)
{
    double t0 = a[0] - b[j], t1 = a[1] - b[stride + j], t2 = a[2] - b[2 * stride + j], t3 = a[3] - b[3 * stride + j];
    return from_squared_distance(kind, t0 * t0 + t1 * t1 + t2 * t2 + t3 * t3);
}

/* The correlations of a with the first n training points of b, whose rows (one per input) are
 * stride doubles apart (an output's points in a stack padded to its largest output). */
static void correlation_row(int kind, const double *a, const double *b, Py_ssize_t stride, Py_ssize_t n,
                            Py_ssize_t d, double *out)
{
    if (d == 4) {
        if (kind == 0) {
#pragma omp simd
            for (Py_ssize_t j = 0; j < n; j++)
                out[j] = correlation4(0, a, b, stride, j);
        } else {
#pragma omp simd
            for (Py_ssize_t j = 0; j < n; j++)
                out[j] = correlation4(1, a, b, stride, j);
        }
        return;
    }
    /* any d: the squared distances summed one input (one row of b) at a time, in input order */
    for (Py_ssize_t j = 0; j < n; j++)
        out[j] = 0.0;
    for (Py_ssize_t i = 0; i < d; i++) {
        const double *row = b + i * stride, ai = a[i];
#pragma omp simd
        for (Py_ssize_t j = 0; j < n; j++) {
            double t = ai - row[j];
            out[j] += t * t;
        }
    }
    if (kind == 0) {
#pragma omp simd
        for (Py_ssize_t j = 0; j < n; j++)
            out[j] = from_squared_distance(0, out[j]);
    } else {
#pragma omp simd
        for (Py_ssize_t j = 0; j < n; j++)
            out[j] = from_squared_distance(1, out[j]);
    }
}

/* sum_j w[j] corr(a, b_j) over the first n points (rows stride apart), the correlations left in c
 * (n doubles): the one sum both the batch means and one_query form, so that one query's mean is a
 * batch's, bit for bit. */
static double weighted_sum(int kind, const double *a, const double *b, const double *w, Py_ssize_t stride,
                           Py_ssize_t n, Py_ssize_t d, double *c)
{
    correlation_row(kind, a, b, stride, n, d, c);
    double sum = 0.0;
#pragma omp simd reduction(+ : sum)
    for (Py_ssize_t j = 0; j < n; j++)
        sum += w[j] * c[j];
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

/* 0 if kind names a kernel, else -1 with ValueError set. */
static int check_kind(int kind)
{
    if (kind != 0 && kind != 1) {
        PyErr_Format(PyExc_ValueError, "kind=%d is unknown: allowed 0 (matern52) or 1 (se)", kind);
        return -1;
    }
    return 0;
}

/* A row of n doubles (a query's correlations), or NULL with MemoryError set. */
static double *scratch(Py_ssize_t n)
{
    double *buffer = PyMem_RawMalloc(sizeof(double) * (n > 0 ? n : 1));
    if (!buffer)
        PyErr_NoMemory();
    return buffer;
}

/* 0 if every buffer has the size its shape needs, else -1 with ValueError set. */
static int check_dimensions(Py_ssize_t d)
{
    if (d < 1 || d > MAX_DIMENSIONS) {
        PyErr_SetString(PyExc_ValueError, "d must be 1 .. 16 inputs");
        return -1;
    }
    return 0;
}

static int check_sizes(int kind, Py_ssize_t p, Py_ssize_t m, Py_ssize_t n, Py_ssize_t d, const Py_buffer *queries,
                       const Py_buffer *train, const Py_buffer *weights, const Py_buffer *out, Py_ssize_t out_items)
{
    if (check_kind(kind) < 0 || check_dimensions(d) < 0)
        return -1;
    if (p < 0 || m < 0 || n < 0 || queries->len != (Py_ssize_t)sizeof(double) * p * m * d
        || train->len != (Py_ssize_t)sizeof(double) * p * d * n
        || (weights && weights->len != (Py_ssize_t)sizeof(double) * p * n)
        || out->len != (Py_ssize_t)sizeof(double) * out_items) {
        PyErr_SetString(PyExc_ValueError, "buffer sizes do not match the shapes (p, m, d), (p, d, n), (p, n)");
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
    Py_ssize_t p, m, n, d;
    if (!PyArg_ParseTuple(args, "iOOOnnnn", &kind, &objects[0], &objects[1], &objects[2], &p, &m, &n, &d)
        || get_buffers(objects, views, specs, 3) < 0)
        return NULL;
    int ok = check_sizes(kind, p, m, n, d, &views[0], &views[1], NULL, &views[2], p * m * n) == 0;
    if (ok) {
        const double *a = views[0].buf, *b = views[1].buf;
        double *c = views[2].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                correlation_row(kind, a + (k * m + i) * d, b + k * d * n, n, n, d, c + (k * m + i) * n);
        Py_END_ALLOW_THREADS
    }
    release_buffers(views, 3);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

/* 0 if lengths (p int64) are each 0 .. n, else -1 with ValueError set. */
static int check_lengths(const Py_buffer *lengths, Py_ssize_t p, Py_ssize_t n)
{
    const long *values = lengths->buf;
    int ok = lengths->len == (Py_ssize_t)sizeof(long) * p;
    for (Py_ssize_t k = 0; ok && k < p; k++)
        ok = values[k] >= 0 && values[k] <= n;
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "lengths must be p integers 0 .. n (each output's training points)");
        return -1;
    }
    return 0;
}

static PyObject *means(PyObject *self, PyObject *args)
{
    static const BufferSpec specs[5] = {
        {"queries", 0, 0}, {"train", 0, 0}, {"weights", 0, 0}, {"lengths", 0, 1}, {"out", 1, 0}};
    PyObject *objects[5];
    Py_buffer views[5];
    int kind;
    Py_ssize_t p, m, n, d;
    if (!PyArg_ParseTuple(args, "iOOOOOnnnn", &kind, &objects[0], &objects[1], &objects[2], &objects[3], &objects[4],
                          &p, &m, &n, &d)
        || get_buffers(objects, views, specs, 5) < 0)
        return NULL;
    int ok = check_sizes(kind, p, m, n, d, &views[0], &views[1], &views[2], &views[4], p * m) == 0
             && check_lengths(&views[3], p, n) == 0;
    double *c = ok ? scratch(n) : NULL; /* one row of correlations */
    ok = ok && c;
    if (ok) {
        const double *a = views[0].buf, *b = views[1].buf, *w = views[2].buf;
        const long *lengths = views[3].buf;
        double *y = views[4].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                y[k * m + i] = weighted_sum(kind, a + (k * m + i) * d, b + k * d * n, w + k * n, n, lengths[k], d, c);
        Py_END_ALLOW_THREADS
    }
    PyMem_RawFree(c);
    release_buffers(views, 5);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

/* Columns of one_query's per-output parameters (p, 2 d + TRANSFORM_COLUMNS), named in kernels.py:
 * d columns of kernel units per physical input unit, d offsets (a = x * scale - offset), then the
 * transform's, indexed from q + 2 d below. */
#define LOC 0           /* transform loc: u = mean + loc */
#define SCALE 1         /* transform scale: u_std = scale * standardised std */
#define PRIOR 2         /* amplitude^2 + noise^2 (standardised) */
#define PHYSICAL 3      /* physical noise variance, in units of the transform's spread */
#define KIND 4          /* transform: 0 logistic, 1 log, 2 identity */
#define GAIN 5          /* logistic: y = gain * clip(expit(u), low, high) + offset */
#define OFFSET 6
#define LOW 7
#define HIGH 8
#define NOISE_UNIT 9    /* spread / scale */
#define TRANSFORM_COLUMNS 10

static double logistic(const double *q, double u)
{
    double p = 1.0 / (1.0 + exp(-u));
    p = p < q[LOW] ? q[LOW] : (p > q[HIGH] ? q[HIGH] : p);
    return p;
}

/* g^-1(u): the physical value of the unbounded u. */
static double physical(const double *q, double u)
{
    if (q[KIND] == 1.0)
        return exp(u);
    if (q[KIND] == 2.0)
        return u;
    return q[GAIN] * logistic(q, u) + q[OFFSET];
}

/* d z / d (y / spread) at the median g^-1(u) (transforms.TransformStack.median_and_noise_gradient). */
static double noise_gradient(const double *q, double u)
{
    double slope;
    if (q[KIND] == 1.0)
        slope = exp(-u);
    else if (q[KIND] == 2.0)
        slope = 1.0;
    else {
        double p = logistic(q, u);
        slope = 1.0 / (q[GAIN] * p * (1.0 - p));
    }
    return slope * q[NOISE_UNIT];
}

/* |W^T c|^2 for W upper triangular of order `order` packed by columns.  Four columns at a time:
 * four independent sums share the loads of c, and the loop stays bound by reading W once. */
static double squared_norm(const double *column, const double *c, Py_ssize_t order)
{
    double squares = 0.0;
    Py_ssize_t j = 0;
    for (; j + 3 < order; j += 4) {
        const double *c0 = column, *c1 = c0 + j + 1, *c2 = c1 + j + 2, *c3 = c2 + j + 3;
        double v0 = 0.0, v1 = 0.0, v2 = 0.0, v3 = 0.0;
#pragma omp simd reduction(+ : v0, v1, v2, v3)
        for (Py_ssize_t i = 0; i <= j; i++) {
            v0 += c0[i] * c[i];
            v1 += c1[i] * c[i];
            v2 += c2[i] * c[i];
            v3 += c3[i] * c[i];
        }
        v1 += c1[j + 1] * c[j + 1];
        v2 += c2[j + 1] * c[j + 1] + c2[j + 2] * c[j + 2];
        v3 += c3[j + 1] * c[j + 1] + c3[j + 2] * c[j + 2] + c3[j + 3] * c[j + 3];
        squares += v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3;
        column = c3 + j + 4;
    }
    for (; j < order; j++) {
        double v = 0.0;
#pragma omp simd reduction(+ : v)
        for (Py_ssize_t i = 0; i <= j; i++)
            v += column[i] * c[i];
        squares += v * v;
        column += j + 1;
    }
    return squares;
}

/* one_query(kind, query, parameters, train, weights, lengths, packed, offsets, sizes, spreads, out, p, n, d):
 * the whole prediction of one physical query (d,) for p outputs, as Surrogate._latent and
 * TransformStack.half_width compute it for a batch: out (4 + 2 L, p) = unbounded mean, unbounded
 * std, median, 68.3 % half-width, then for each of the L levels of spreads (L, 2, p) (each output's
 * signed multipliers of its std, low then high) the physical bounds g^-1(u + low std),
 * g^-1(u + high std) (the central intervals of predict_intervals).
 * The std's triangle W_k (upper, order sizes[k]) is packed by columns (column j: its j + 1
 * upper entries) from packed[offsets[k]]. */
static PyObject *one_query(PyObject *self, PyObject *args)
{
    enum { QUERY, PARAMETERS, TRAIN, WEIGHTS, LENGTHS, PACKED, OFFSETS, SIZES, SPREADS, OUT, BUFFERS };
    static const BufferSpec specs[BUFFERS] = {
        {"query", 0, 0},  {"parameters", 0, 0}, {"train", 0, 0}, {"weights", 0, 0}, {"lengths", 0, 1},
        {"packed", 0, 0}, {"offsets", 0, 1},    {"sizes", 0, 1}, {"spreads", 0, 0}, {"out", 1, 0}};
    PyObject *objects[BUFFERS];
    Py_buffer views[BUFFERS];
    int kind;
    Py_ssize_t p, n, dimensions;
    if (!PyArg_ParseTuple(args, "iOOOOOOOOOOnnn", &kind, &objects[QUERY], &objects[PARAMETERS], &objects[TRAIN],
                          &objects[WEIGHTS], &objects[LENGTHS], &objects[PACKED], &objects[OFFSETS], &objects[SIZES],
                          &objects[SPREADS], &objects[OUT], &p, &n, &dimensions)
        || get_buffers(objects, views, specs, BUFFERS) < 0)
        return NULL;
    const long *offsets = views[OFFSETS].buf, *sizes = views[SIZES].buf, *lengths = views[LENGTHS].buf;
    const Py_ssize_t d = sizeof(double), columns = 2 * dimensions + TRANSFORM_COLUMNS;
    const Py_ssize_t levels = p > 0 ? views[SPREADS].len / (2 * p * d) : 0;
    int ok = 1;
    if (check_kind(kind) < 0 || check_dimensions(dimensions) < 0) {
        ok = 0;
    } else if (p < 0 || n < 0 || views[QUERY].len != d * dimensions || views[PARAMETERS].len != d * p * columns
               || views[TRAIN].len != d * p * dimensions * n || views[WEIGHTS].len != d * p * n
               || views[OFFSETS].len != (Py_ssize_t)sizeof(long) * p || views[SIZES].len != views[OFFSETS].len
               || views[SPREADS].len != d * 2 * levels * p || views[OUT].len != d * (4 + 2 * levels) * p) {
        PyErr_SetString(PyExc_ValueError, "buffer sizes do not match p outputs and n training points");
        ok = 0;
    } else if (check_lengths(&views[LENGTHS], p, n) < 0) {
        ok = 0;
    }
    for (Py_ssize_t k = 0; ok && k < p; k++)
        if (sizes[k] < 0 || sizes[k] > lengths[k] || offsets[k] < 0
            || (offsets[k] + sizes[k] * (sizes[k] + 1) / 2) * d > views[PACKED].len) {
            PyErr_SetString(PyExc_ValueError, "a triangle runs outside packed or exceeds its output's length");
            ok = 0;
        }
    double *c = ok ? scratch(n) : NULL; /* the correlations of one output */
    ok = ok && c;
    if (ok) {
        const double *x = views[QUERY].buf, *parameters = views[PARAMETERS].buf, *train = views[TRAIN].buf;
        const double *weights = views[WEIGHTS].buf, *packed = views[PACKED].buf, *spreads = views[SPREADS].buf;
        double *out = views[OUT].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++) {
            const double *scale = parameters + k * columns, *offset = scale + dimensions, *q = offset + dimensions;
            const double *b = train + k * dimensions * n, *w = weights + k * n;
            double a[MAX_DIMENSIONS];
            for (Py_ssize_t i = 0; i < dimensions; i++)
                a[i] = x[i] * scale[i] - offset[i];
            double mean = weighted_sum(kind, a, b, w, n, lengths[k], dimensions, c);
            double u = mean + q[LOC], variance = q[PRIOR] - squared_norm(packed + offsets[k], c, sizes[k]);
            double gradient = noise_gradient(q, u);
            variance = (variance > 0.0 ? variance : 0.0) + q[PHYSICAL] * gradient * gradient;
            double std = q[SCALE] * sqrt(variance);
            out[k] = u;
            out[p + k] = std;
            out[2 * p + k] = physical(q, u);
            out[3 * p + k] = q[KIND] == 2.0 ? std : 0.5 * (physical(q, u + std) - physical(q, u - std));
            for (Py_ssize_t l = 0; l < levels; l++) {
                out[(4 + 2 * l) * p + k] = physical(q, u + spreads[2 * l * p + k] * std);
                out[(5 + 2 * l) * p + k] = physical(q, u + spreads[(2 * l + 1) * p + k] * std);
            }
        }
        Py_END_ALLOW_THREADS
    }
    PyMem_RawFree(c);
    release_buffers(views, BUFFERS);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"correlations", correlations, METH_VARARGS,
     "correlations(kind, queries, train, out, p, m, n, d): kernel correlations into out (p, m, n)"},
    {"means", means, METH_VARARGS,
     "means(kind, queries, train, weights, lengths, out, p, m, n, d): weighted sums of each output's first "
     "lengths[k] correlations into out (p, m)"},
    {"one_query", one_query, METH_VARARGS,
     "one_query(kind, query, parameters, train, weights, lengths, packed, offsets, sizes, spreads, out, p, n, d): "
     "unbounded mean and std, median, half-width and the bounds at each quantile of spreads (4 + 2 L, p) "
     "of one query"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "Fused kernel evaluation (see kernels.py).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
