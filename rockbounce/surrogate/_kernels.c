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
 * correlations(kind, queries, train, out, p, m, n, d[, lengths]): out[k, i, j] = corr(queries[k, i], train[k, :, j])
 *   (with lengths, int64 (p,): for j < lengths[k] alone, the rest of out left as it was)
 * means(kind, queries, train, weights, lengths, out, p, m, n, d): out[k, i] = sum_{j < lengths[k]}
 *   weights[k, j] corr(...) (an output's points beyond its length are a stack's padding: not summed)
 * one_query(...): everything one query's prediction needs, transforms included (see below).
 * rebound_plan, rebound_one, rebound_many: the rebound of one impact or n (see "The rebound").
 * prediction_plan, predict_one: api.query.predict of one impact (see "One prediction").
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

static int check_lengths(const Py_buffer *lengths, Py_ssize_t p, Py_ssize_t n);

static PyObject *correlations(PyObject *self, PyObject *args)
{
    static const BufferSpec specs[4] = {{"queries", 0, 0}, {"train", 0, 0}, {"out", 1, 0}, {"lengths", 0, 1}};
    PyObject *objects[4] = {NULL, NULL, NULL, NULL};
    Py_buffer views[4];
    int kind;
    Py_ssize_t p, m, n, d;
    if (!PyArg_ParseTuple(args, "iOOOnnnn|O", &kind, &objects[0], &objects[1], &objects[2], &p, &m, &n, &d,
                          &objects[3]))
        return NULL;
    const int buffers = objects[3] ? 4 : 3; /* lengths: each output's first lengths[k] points alone */
    if (get_buffers(objects, views, specs, buffers) < 0)
        return NULL;
    int ok = check_sizes(kind, p, m, n, d, &views[0], &views[1], NULL, &views[2], p * m * n) == 0
             && (buffers == 3 || check_lengths(&views[3], p, n) == 0);
    if (ok) {
        const double *a = views[0].buf, *b = views[1].buf;
        const long *lengths = buffers == 4 ? views[3].buf : NULL;
        double *c = views[2].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < p; k++)
            for (Py_ssize_t i = 0; i < m; i++)
                correlation_row(kind, a + (k * m + i) * d, b + k * d * n, n, lengths ? lengths[k] : n, d,
                                c + (k * m + i) * n);
        Py_END_ALLOW_THREADS
    }
    release_buffers(views, buffers);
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

/* The unbounded std at the unbounded mean u from the standardised variance before the physical
 * noise (never below 0), the noise added at the median (TransformStack.half_width's). */
static double latent_std(const double *q, double u, double variance)
{
    double gradient = noise_gradient(q, u);
    return q[SCALE] * sqrt((variance > 0.0 ? variance : 0.0) + q[PHYSICAL] * gradient * gradient);
}

/* The 68.3 % half-width on the physical scale about the unbounded mean u of the unbounded std
 * (TransformStack.half_width): the std itself for an identity transform. */
static double half_width(const double *q, double u, double std)
{
    return q[KIND] == 2.0 ? std : 0.5 * (physical(q, u + std) - physical(q, u - std));
}

/* |W^T c_m|^2 into out[m] for each of count vectors c_m (stride doubles apart), W upper triangular
 * of order `order` packed by columns.  Four columns at a time: four independent sums share the
 * loads of c_m, and those four columns stay in L1 while every c_m passes: W is read once for all
 * the vectors (one query's std is count = 1; a block of rebounds reads RTE's once for the block).
 * Always inlined: one query's call, count = 1, is then as fast as a loop written for it. */
static inline __attribute__((always_inline)) void squared_norms(const double *column, const double *cs,
                                                                Py_ssize_t stride, Py_ssize_t order, Py_ssize_t count,
                                                                double *out)
{
    for (Py_ssize_t m = 0; m < count; m++)
        out[m] = 0.0;
    Py_ssize_t j = 0;
    for (; j + 3 < order; j += 4) {
        const double *c0 = column, *c1 = c0 + j + 1, *c2 = c1 + j + 2, *c3 = c2 + j + 3;
        for (Py_ssize_t m = 0; m < count; m++) {
            const double *c = cs + m * stride;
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
            out[m] += v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3;
        }
        column = c3 + j + 4;
    }
    for (; j < order; j++) {
        for (Py_ssize_t m = 0; m < count; m++) {
            const double *c = cs + m * stride;
            double v = 0.0;
#pragma omp simd reduction(+ : v)
            for (Py_ssize_t i = 0; i <= j; i++)
                v += column[i] * c[i];
            out[m] += v * v;
        }
        column += j + 1;
    }
}

static double squared_norm(const double *column, const double *c, Py_ssize_t order)
{
    double squares;
    squared_norms(column, c, 0, order, 1, &squares);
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
            double u = mean + q[LOC];
            double std = latent_std(q, u, q[PRIOR] - squared_norm(packed + offsets[k], c, sizes[k]));
            out[k] = u;
            out[p + k] = std;
            out[2 * p + k] = physical(q, u);
            out[3 * p + k] = half_width(q, u, std);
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

/* ---- The rebound (rebound_plan, rebound_one, rebound_many) ------------------------------------
 *
 * api.query.rebound's whole computation, once, for one impact or n: the face frame, the model's
 * inputs, their place in the trained domain (clamped under "clamp"), the components' medians (or
 * one draw of each from its calibrated predictive), their consistent state (energy inside RTE's
 * central interval, consistency.py) and the outgoing state with its energy cap.
 * rebound_plan(arrays, integers, doubles) holds, in a capsule, a surrogate's compiled stack of the
 * outputs a rebound is made of (the normal GP, vt_out_ratio, the spin out, and RTE where learnt)
 * with their calibrations and what the query needs (kernels.ReboundPlan and Surrogate.rebound_plan
 * build it).  rebound_one(plan, v_in, omega_in, normal, radius, density, facing, clamp, rng): one
 * impact given as Python objects, without numpy's per-call cost (a trajectory code's call; rng:
 * None, or a generator drawn from as the batch of one is); (vx, vy, vz, wx, wy, wz, inside bits),
 * or None where the arguments are not one valid impact (the array path then answers, or raises
 * naming the field).  rebound_many(...): n impacts the array path has validated and broadcast. */

enum {
    P_PARAMETERS, P_TRAIN, P_WEIGHTS, P_LENGTHS, P_PACKED, P_OFFSETS, P_INPUT_CODES, P_LOG_INPUTS,
    P_DOMAIN_LOW, P_DOMAIN_HIGH, P_BAND_INPUTS, P_CENTRES, P_MAPPED, P_MAPS, PLAN_BUFFERS
};
/* the integers: kernel kind, p, n, d, bands B, knots K of a score map, the stack's rows of the
 * normal GP, vt_out_ratio, the spin out and RTE (-1: not learnt), whether the normal GP is
 * vn_out / |v_in| (Rn = it / max(sin(angle), rt_min_cos)) and whether the spin out is the spin
 * ratio (omega_out = it / (R / |v|)) */
#define MAX_REBOUND_ROWS 4 /* the components' GPs and RTE's */
#define MAX_PLAN_ROWS 16   /* a prediction's learnt outputs */
#define REBOUND_BLOCK 32   /* impacts whose outputs are summed one output at a time: its points stay in cache */
enum { I_KIND, I_P, I_N, I_D, I_BANDS, I_KNOTS, I_RN, I_TANGENTIAL, I_SPIN, I_RTE, I_NORMAL_RATIO, I_SPIN_RATIO,
       INTEGERS };
/* the doubles: RTE's standardised variance at its nested floor, the normal score of RTE's central
 * interval's top, the density's limits (low, high, each inclusive or not), |normal| - 1 tolerated,
 * |vt| / |v| below which the impact is normal, the floor of sin(angle) a derived Rn divides by */
enum { D_RTE_FLOOR, D_BOUND_SCORE, D_DENSITY_LOW, D_DENSITY_HIGH, D_DENSITY_LOW_INCLUSIVE, D_DENSITY_HIGH_INCLUSIVE,
       D_UNIT_TOLERANCE, D_NORMAL_TOLERANCE, D_RT_MIN_COS, DOUBLES };
/* the input codes: what each model input is, from the impact in the face frame */
enum { CODE_RADIUS, CODE_SPEED, CODE_ANGLE, CODE_OMEGA, CODE_SPIN_RATIO, CODE_FACING };
/* an output's band input: an input column, or one of these */
#define NO_BAND (-1)
#define BAND_NORMAL_SPEED (-2)
#define RADIANS_PER_DEGREE (M_PI / 180.0) /* Python's math.radians and math.degrees */
#define DEGREES_PER_RADIAN (180.0 / M_PI)
#define SPHERE_INERTIA 0.4 /* I / (m R^2) */

typedef struct {
    Py_buffer views[PLAN_BUFFERS];
    long integers[INTEGERS];
    double doubles[DOUBLES];
    Py_ssize_t columns, radius, velocity, angle, spin; /* the facing's values; the impact's input columns */
    double *scratch;                                    /* rebound_one's: REBOUND_BLOCK rows of n correlations */
} ReboundPlan;

static const char PLAN_NAME[] = "rockbounce.rebound_plan";

static Py_ssize_t items(const ReboundPlan *plan, int buffer)
{
    return plan->views[buffer].len / plan->views[buffer].itemsize;
}

#define PLAN_DOUBLES(plan, buffer) ((const double *)(plan)->views[buffer].buf)
#define PLAN_LONGS(plan, buffer) ((const long *)(plan)->views[buffer].buf)

/* 0 if the plan's buffers and integers agree, else -1 with ValueError set; a rebound's (rebound)
 * has its three components' rows and at most MAX_REBOUND_ROWS, a prediction's any rows (-1: none). */
static int check_plan(ReboundPlan *plan, int rebound)
{
    const long *g = plan->integers, p = g[I_P], n = g[I_N], d = g[I_D], bands = g[I_BANDS], knots = g[I_KNOTS];
    if (check_kind((int)g[I_KIND]) < 0 || check_dimensions(d) < 0)
        return -1;
    int ok = p > 0 && p <= (rebound ? MAX_REBOUND_ROWS : MAX_PLAN_ROWS) && n > 0 && bands > 0 && knots > 1
             && items(plan, P_PARAMETERS) == p * (2 * d + TRANSFORM_COLUMNS) && items(plan, P_TRAIN) == p * d * n && items(plan, P_WEIGHTS) == p * n && items(plan, P_LENGTHS) == p
             && items(plan, P_OFFSETS) == p && items(plan, P_INPUT_CODES) == d
             && items(plan, P_LOG_INPUTS) == d && items(plan, P_DOMAIN_LOW) == d && items(plan, P_DOMAIN_HIGH) == d
             && items(plan, P_BAND_INPUTS) == p && items(plan, P_CENTRES) == p * bands && items(plan, P_MAPPED) == p
             && items(plan, P_MAPS) == p * bands * 2 * knots;
    for (int row = I_RN; ok && row <= I_RTE; row++)
        ok = g[row] >= (rebound && row != I_RTE ? 0 : -1) && g[row] < p;
    const long *lengths = PLAN_LONGS(plan, P_LENGTHS), *offsets = PLAN_LONGS(plan, P_OFFSETS);
    const long *codes = PLAN_LONGS(plan, P_INPUT_CODES), *band_inputs = PLAN_LONGS(plan, P_BAND_INPUTS);
    for (long k = 0; ok && k < p; k++) /* each output's triangle is of its own order: a rebound reads it all */
        ok = lengths[k] >= 0 && lengths[k] <= n && offsets[k] >= 0
             && (offsets[k] + lengths[k] * (lengths[k] + 1) / 2) <= items(plan, P_PACKED)
             && band_inputs[k] >= BAND_NORMAL_SPEED && band_inputs[k] < d;
    plan->radius = plan->velocity = plan->angle = plan->spin = -1;
    plan->columns = 0;
    for (long i = 0; ok && i < d; i++) {
        ok = codes[i] >= CODE_RADIUS;
        if (codes[i] == CODE_RADIUS)
            plan->radius = i;
        else if (codes[i] == CODE_SPEED)
            plan->velocity = i;
        else if (codes[i] == CODE_ANGLE)
            plan->angle = i;
        else if (codes[i] == CODE_OMEGA || codes[i] == CODE_SPIN_RATIO)
            plan->spin = i;
        else if (codes[i] - CODE_FACING + 1 > plan->columns)
            plan->columns = codes[i] - CODE_FACING + 1;
    }
    if (!ok || plan->radius < 0 || plan->velocity < 0 || plan->angle < 0 || plan->spin < 0) {
        PyErr_SetString(PyExc_ValueError,
                        "rebound_plan: its arrays do not match p outputs, n points, d inputs (one each of "
                        "radius, speed, angle and a spin among them), B bands and K knots");
        return -1;
    }
    return 0;
}

/* Fills plan (zeroed) from the tuples arrays (PLAN_BUFFERS), integers (INTEGERS) and doubles
 * (DOUBLES) and gives it scratch for `rows` rows of correlations: 0, else -1 with an error set and
 * nothing left held. */
static int fill_plan(ReboundPlan *plan, PyObject *arrays, PyObject *integers, PyObject *doubles, int rebound,
                     Py_ssize_t rows)
{
    static const BufferSpec specs[PLAN_BUFFERS] = {
        {"parameters", 0, 0},  {"train", 0, 0},      {"weights", 0, 0},     {"lengths", 0, 1},
        {"packed", 0, 0},      {"offsets", 0, 1},    {"input_codes", 0, 1}, {"log_inputs", 0, 1},
        {"domain_low", 0, 0},  {"domain_high", 0, 0}, {"band_inputs", 0, 1}, {"centres", 0, 0},
        {"mapped", 0, 1},      {"maps", 0, 0}};
    if (PyTuple_GET_SIZE(arrays) != PLAN_BUFFERS || PyTuple_GET_SIZE(integers) != INTEGERS
        || PyTuple_GET_SIZE(doubles) != DOUBLES) {
        PyErr_Format(PyExc_ValueError, "a plan takes %d arrays, %d integers and %d doubles", PLAN_BUFFERS, INTEGERS,
                     DOUBLES);
        return -1;
    }
    for (int i = 0; i < INTEGERS; i++)
        plan->integers[i] = PyLong_AsLong(PyTuple_GET_ITEM(integers, i));
    for (int i = 0; i < DOUBLES; i++)
        plan->doubles[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(doubles, i));
    if (PyErr_Occurred() || get_buffers(&PyTuple_GET_ITEM(arrays, 0), plan->views, specs, PLAN_BUFFERS) < 0)
        return -1;
    if (check_plan(plan, rebound) < 0 || !(plan->scratch = scratch(rows * plan->integers[I_N]))) {
        release_buffers(plan->views, PLAN_BUFFERS);
        return -1;
    }
    return 0;
}

static void empty_plan(ReboundPlan *plan)
{
    release_buffers(plan->views, PLAN_BUFFERS);
    PyMem_RawFree(plan->scratch);
}

static void free_plan(PyObject *capsule)
{
    ReboundPlan *plan = PyCapsule_GetPointer(capsule, PLAN_NAME);
    if (!plan)
        return;
    empty_plan(plan);
    PyMem_RawFree(plan);
}

/* rebound_plan(arrays (PLAN_BUFFERS), integers (INTEGERS), doubles (DOUBLES)) -> a capsule. */
static PyObject *rebound_plan(PyObject *self, PyObject *args)
{
    PyObject *arrays, *integers, *doubles;
    if (!PyArg_ParseTuple(args, "O!O!O!", &PyTuple_Type, &arrays, &PyTuple_Type, &integers, &PyTuple_Type, &doubles))
        return NULL;
    ReboundPlan *plan = PyMem_RawCalloc(1, sizeof(ReboundPlan));
    if (!plan)
        return PyErr_NoMemory();
    if (fill_plan(plan, arrays, integers, doubles, 1, REBOUND_BLOCK) < 0) {
        PyMem_RawFree(plan);
        return NULL;
    }
    PyObject *capsule = PyCapsule_New(plan, PLAN_NAME, free_plan);
    if (!capsule) {
        empty_plan(plan);
        PyMem_RawFree(plan);
    }
    return capsule;
}

/* 1 with the value of a Python int or float (not a bool), else 0 (no error left set). */
static int real_scalar(PyObject *obj, double *value)
{
    if (PyBool_Check(obj) || !(PyFloat_Check(obj) || PyLong_Check(obj)))
        return 0;
    *value = PyFloat_AsDouble(obj);
    if (*value == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        return 0;
    }
    return 1;
}

/* 1 with the three finite components of a 3-vector (a list or tuple of 3 numbers, or a 1-D float64
 * array of 3), else 0 (no error left set): anything else is left to the array path. */
static int three_floats(PyObject *obj, double *out)
{
    if (PyList_Check(obj) || PyTuple_Check(obj)) {
        if (PySequence_Fast_GET_SIZE(obj) != 3)
            return 0;
        PyObject **item = PySequence_Fast_ITEMS(obj);
        for (int i = 0; i < 3; i++) {
            out[i] = PyFloat_AsDouble(item[i]);
            if (out[i] == -1.0 && PyErr_Occurred()) {
                PyErr_Clear();
                return 0;
            }
        }
    } else if (PyObject_CheckBuffer(obj)) {
        Py_buffer view;
        if (PyObject_GetBuffer(obj, &view, PyBUF_RECORDS_RO) < 0) {
            PyErr_Clear();
            return 0;
        }
        int ok = view.ndim == 1 && view.shape[0] == 3 && view.format && strcmp(view.format, "d") == 0;
        for (int i = 0; ok && i < 3; i++)
            memcpy(&out[i], (const char *)view.buf + i * view.strides[0], sizeof(double));
        PyBuffer_Release(&view);
        if (!ok)
            return 0;
    } else {
        return 0;
    }
    return isfinite(out[0]) && isfinite(out[1]) && isfinite(out[2]);
}

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* Output row k's transform parameters (TRANSFORM_COLUMNS). */
static const double *transform_of(const ReboundPlan *plan, long k)
{
    const long d = plan->integers[I_D];
    return PLAN_DOUBLES(plan, P_PARAMETERS) + k * (2 * d + TRANSFORM_COLUMNS) + 2 * d;
}

/* The unbounded mean u of output row k at the warped query xw (its correlations left in scratch). */
static double output_mean(const ReboundPlan *plan, long k, const double *xw, double *c)
{
    const long *g = plan->integers, d = g[I_D], n = g[I_N];
    const double *scale = PLAN_DOUBLES(plan, P_PARAMETERS) + k * (2 * d + TRANSFORM_COLUMNS), *offset = scale + d;
    double a[MAX_DIMENSIONS];
    for (long i = 0; i < d; i++)
        a[i] = xw[i] * scale[i] - offset[i];
    return weighted_sum((int)g[I_KIND], a, PLAN_DOUBLES(plan, P_TRAIN) + k * d * n,
                        PLAN_DOUBLES(plan, P_WEIGHTS) + k * n, n, PLAN_LONGS(plan, P_LENGTHS)[k], d, c)
           + transform_of(plan, k)[LOC];
}

/* The standardised variance of output row k before the physical noise (k's correlations in c: its
 * triangle read). */
static double output_variance(const ReboundPlan *plan, long k, const double *c)
{
    return transform_of(plan, k)[PRIOR]
           - squared_norm(PLAN_DOUBLES(plan, P_PACKED) + PLAN_LONGS(plan, P_OFFSETS)[k], c, PLAN_LONGS(plan, P_LENGTHS)[k]);
}

/* The unbounded std of output row k about its mean u (k's correlations in c: its triangle read). */
static double output_std(const ReboundPlan *plan, long k, double u, const double *c)
{
    return latent_std(transform_of(plan, k), u, output_variance(plan, k, c));
}

/* np.interp(z, knots, values) of a finite z */
static double interpolate(const double *knots, const double *values, long count, double z)
{
    if (z <= knots[0])
        return values[0];
    if (z >= knots[count - 1])
        return values[count - 1];
    long j = 0;
    while (knots[j + 1] <= z)
        j++;
    double slope = (values[j + 1] - values[j]) / (knots[j + 1] - knots[j]);
    return slope * (z - knots[j]) + values[j];
}

/* T_k(z): the normal score z through output row k's calibration at the queried inputs row, its
 * bands' maps blended linearly between their centres (calibration.band_weights); z itself for an
 * output without one. */
static double calibrated_score(const ReboundPlan *plan, long k, const double *row, double z)
{
    const long *g = plan->integers, bands = g[I_BANDS], knots = g[I_KNOTS];
    if (!PLAN_LONGS(plan, P_MAPPED)[k])
        return z;
    const double *centres = PLAN_DOUBLES(plan, P_CENTRES) + k * bands;
    const double *maps = PLAN_DOUBLES(plan, P_MAPS) + k * bands * 2 * knots; /* band b: knots, then values */
    long band_input = PLAN_LONGS(plan, P_BAND_INPUTS)[k], b = 0;
    double weight = 0.0;
    if (band_input != NO_BAND) {
        double value = band_input == BAND_NORMAL_SPEED
                           ? row[plan->velocity] * sin(row[plan->angle] * RADIANS_PER_DEGREE)
                           : row[band_input];
        if (value >= centres[bands - 1]) {
            b = bands - 1;
        } else if (value > centres[0]) {
            while (centres[b + 1] <= value)
                b++;
            weight = (value - centres[b]) / (centres[b + 1] - centres[b]);
        }
    }
    const double *map = maps + b * 2 * knots;
    double score = interpolate(map, map + knots, knots, z);
    if (weight == 0.0)
        return score;
    return (1.0 - weight) * score + weight * interpolate(map + 2 * knots, map + 3 * knots, knots, z);
}

/* RTE's central interval (low, high) at the query (its inputs row) from its unbounded mean u and
 * its standardised variance before the noise: its own, or (nested) the floor of it, an interval
 * inside its own (empty, (+inf, -inf), where the multipliers do not straddle 0). */
static void rte_bounds(const ReboundPlan *plan, const double *row, double u, double variance, int nested, double *low,
                       double *high)
{
    const long k = plan->integers[I_RTE];
    const double score = plan->doubles[D_BOUND_SCORE], *q = transform_of(plan, k);
    double multiplier_low = calibrated_score(plan, k, row, -score), multiplier_high = calibrated_score(plan, k, row, score);
    if (nested && !(multiplier_low <= 0.0 && multiplier_high >= 0.0)) {
        *low = INFINITY;
        *high = -INFINITY;
        return;
    }
    double std = latent_std(q, u, variance);
    *low = physical(q, u + multiplier_low * std);
    *high = physical(q, u + multiplier_high * std);
}

#define REBOUND_NOT_POSITIVE (-1) /* a log-scaled model input is not > 0 */
#define REBOUND_FAILED (-2)       /* rng's draw failed (a Python error is set) */

/* One impact between the stages of rebound_block. */
typedef struct {
    double vn, speed, t[3], axis[3], spin_about_axis, spin_scale, u[MAX_REBOUND_ROWS], component[3];
    double ratio, bottom, top; /* the components' energy ratio, the interval it is kept in */
    double row[MAX_DIMENSIONS], xw[MAX_DIMENSIONS];
} ImpactState;

/* Stage 1: the face frame of the valid impact v, w, normal (3 each), radius on the facing's values
 * (api.query.rebound's docstring: t along the tangential velocity, at normal incidence the
 * coordinate axis least aligned with the normal projected on the face), the model's inputs
 * (model_inputs, d) and where they lie in the trained domain, (clamp) the nearest similar impact
 * inside it (the spin relative to rolling kept where the model takes it in rad/s), warped.
 * Returns the inside bits (input k: bit k), or REBOUND_NOT_POSITIVE. */
static long face_frame(const ReboundPlan *plan, const double *v, const double *w, const double *normal, double radius,
                       const double *facing, int clamp, ImpactState *s, double *model_inputs)
{
    const long d = plan->integers[I_D];
    double tangential[3], *t = s->t;
    s->vn = dot3(v, normal);
    for (int i = 0; i < 3; i++)
        tangential[i] = v[i] - s->vn * normal[i];
    double vt = sqrt(dot3(tangential, tangential));
    s->speed = sqrt(dot3(v, v));
    if (vt > plan->doubles[D_NORMAL_TOLERANCE] * s->speed) {
        for (int i = 0; i < 3; i++)
            t[i] = tangential[i] / vt;
    } else {
        int least = 0;
        for (int i = 1; i < 3; i++)
            if (fabs(normal[i]) < fabs(normal[least]))
                least = i;
        double along = normal[least];
        for (int i = 0; i < 3; i++)
            t[i] = (i == least ? 1.0 : 0.0) - along * normal[i];
        double norm = sqrt(dot3(t, t));
        for (int i = 0; i < 3; i++)
            t[i] /= norm;
        vt = 0.0;
    }
    s->axis[0] = normal[1] * t[2] - normal[2] * t[1];
    s->axis[1] = normal[2] * t[0] - normal[0] * t[2];
    s->axis[2] = normal[0] * t[1] - normal[1] * t[0];
    s->spin_about_axis = dot3(w, s->axis);
    double angle = atan2(-s->vn, vt) * DEGREES_PER_RADIAN;

    const long *codes = PLAN_LONGS(plan, P_INPUT_CODES), *log_inputs = PLAN_LONGS(plan, P_LOG_INPUTS);
    const double *low = PLAN_DOUBLES(plan, P_DOMAIN_LOW), *high = PLAN_DOUBLES(plan, P_DOMAIN_HIGH);
    double *row = s->row;
    long inside = 0;
    for (long i = 0; i < d; i++) {
        switch (codes[i]) {
        case CODE_RADIUS: row[i] = radius; break;
        case CODE_SPEED: row[i] = s->speed; break;
        case CODE_ANGLE: row[i] = angle; break;
        case CODE_OMEGA: row[i] = s->spin_about_axis; break;
        case CODE_SPIN_RATIO: row[i] = s->spin_about_axis * radius / s->speed; break;
        default: row[i] = facing[codes[i] - CODE_FACING];
        }
        model_inputs[i] = row[i];
        if (row[i] >= low[i] && row[i] <= high[i])
            inside |= 1L << i;
    }
    s->spin_scale = 1.0;
    if (clamp && inside != (1L << d) - 1) {
        double rolling = row[plan->spin] * row[plan->radius] / row[plan->velocity];
        double moved = row[plan->velocity] / row[plan->radius];
        for (long i = 0; i < d; i++)
            row[i] = row[i] < low[i] ? low[i] : (row[i] > high[i] ? high[i] : row[i]);
        if (codes[plan->spin] == CODE_OMEGA) {
            double spin = rolling * row[plan->velocity] / row[plan->radius];
            row[plan->spin] = spin < low[plan->spin] ? low[plan->spin] : (spin > high[plan->spin] ? high[plan->spin] : spin);
        }
        s->spin_scale = moved / (row[plan->velocity] / row[plan->radius]);
    }
    for (long i = 0; i < d; i++) {
        if (log_inputs[i] && !(row[i] > 0.0))
            return REBOUND_NOT_POSITIVE;
        s->xw[i] = log_inputs[i] ? log(row[i]) : row[i];
    }
    return inside;
}

/* What a derived output divides its learnt output by (Surrogate._derived_divisor of one query), from
 * the model's inputs row: nothing, sin or cos of the angle (clipped to RT_MIN_COS), R / |v| [s], the
 * incident spin [rad/s] or it times R / |v| (NaN where it is 0). */
enum { DIV_NONE, DIV_SINE, DIV_COSINE, DIV_ROLLING, DIV_SPIN, DIV_ROLLING_SPIN };

static double divisor(const ReboundPlan *plan, long code, const double *row)
{
    const double rt_min_cos = plan->doubles[D_RT_MIN_COS];
    if (code == DIV_SINE || code == DIV_COSINE) {
        double value = code == DIV_SINE ? sin(row[plan->angle] * RADIANS_PER_DEGREE)
                                        : cos(row[plan->angle] * RADIANS_PER_DEGREE);
        return rt_min_cos > value ? rt_min_cos : value;
    }
    double rolling = row[plan->radius] / row[plan->velocity];
    if (code == DIV_ROLLING)
        return rolling;
    const long *codes = PLAN_LONGS(plan, P_INPUT_CODES);
    double spin = codes[plan->spin] == CODE_OMEGA ? row[plan->spin]
                                                  : row[plan->spin] * row[plan->velocity] / row[plan->radius];
    if (code == DIV_ROLLING_SPIN)
        spin *= rolling;
    return spin != 0.0 ? spin : NAN;
}

/* e_out / e_in of the components (consistency.py): Rn, vt_out / |v|, omega_out [rad/s] at the
 * impact's sin(angle), R / |v| [s] and incident spin [rad/s]. */
static double energy_ratio(double rn, double vt, double spin_out, double sine, double rolling, double spin_in)
{
    double s_in = spin_in * rolling, s_out = spin_out * rolling, normal_part = rn * sine;
    return (normal_part * normal_part + vt * vt + SPHERE_INERTIA * s_out * s_out) / (1.0 + SPHERE_INERTIA * s_in * s_in);
}

/* The consistent state of components whose energy ratio is `ratio`: the one factor that keeps it in
 * [bottom, top] (1 inside; a state without energy left as it is), its energy into *energy. */
static double bounded_factor(double ratio, double bottom, double top, double *energy)
{
    double kept = ratio;
    if (bottom > kept)
        kept = bottom;
    if (top < kept)
        kept = top;
    *energy = kept;
    return sqrt(kept / (ratio > 0.0 ? ratio : kept));
}

/* Stage 3: the components in physical units (Rn and omega_out divided from what their GPs learnt),
 * their energy ratio (consistency.py) and, where RTE is learnt, its nested interval (no triangle
 * read); returns whether that decides the consistent state (the ratio inside it, or no RTE). */
static int energy_state(const ReboundPlan *plan, ImpactState *s)
{
    const long *g = plan->integers, *codes = PLAN_LONGS(plan, P_INPUT_CODES);
    const double *row = s->row;
    if (g[I_NORMAL_RATIO])
        s->component[0] /= divisor(plan, DIV_SINE, row);
    double r = row[plan->radius], velocity = row[plan->velocity], rolling = r / velocity;
    if (g[I_SPIN_RATIO])
        s->component[2] /= rolling;
    double sine = sin(row[plan->angle] * RADIANS_PER_DEGREE);
    double spin_in = codes[plan->spin] == CODE_OMEGA ? row[plan->spin] : row[plan->spin] * velocity / r;
    s->ratio = energy_ratio(s->component[0], s->component[1], s->component[2], sine, rolling, spin_in);
    s->bottom = 0.0;
    s->top = 1.0;
    if (g[I_RTE] < 0)
        return 1;
    rte_bounds(plan, row, s->u[g[I_RTE]], plan->doubles[D_RTE_FLOOR], 1, &s->bottom, &s->top);
    return s->ratio > 0.0 && s->bottom <= s->ratio && s->ratio <= s->top;
}

/* Stage 4: the consistent state (the components' energy kept in [bottom, top]) and the outgoing
 * state out (6: v_out, omega_out), scaled down by one factor where it would carry more energy
 * than came in. */
static void outgoing_state(const ImpactState *s, const double *v, const double *w, const double *normal,
                           double radius, double density, double *out)
{
    double energy, factor = bounded_factor(s->ratio, s->bottom, s->top, &energy);
    double rn = s->component[0] * factor, ratio_out = s->component[1] * factor;
    double spin_out = s->component[2] * factor * s->spin_scale;
    double v_out[3], w_out[3];
    for (int i = 0; i < 3; i++) {
        v_out[i] = rn * -s->vn * normal[i] + ratio_out * s->speed * s->t[i];
        w_out[i] = spin_out * s->axis[i] + (w[i] - s->spin_about_axis * s->axis[i]);
    }
    double mass = density * 4.0 / 3.0 * M_PI * radius * radius * radius, inertia = SPHERE_INERTIA * mass * radius * radius;
    double kept = (0.5 * mass * dot3(v, v) + 0.5 * inertia * dot3(w, w))
                  / (0.5 * mass * dot3(v_out, v_out) + 0.5 * inertia * dot3(w_out, w_out));
    double cap = sqrt(kept < 1.0 ? kept : 1.0);
    for (int i = 0; i < 3; i++) {
        out[i] = v_out[i] * cap;
        out[3 + i] = w_out[i] * cap;
    }
}

/* The rebounds out (n, 6: v_out, omega_out) of n valid impacts v, w, normal (n, 3 each), radius,
 * density (n) on the facing (n, plan->columns), clamped where clamp, from the components' medians,
 * or one draw of each from the normal scores (3, n; NULL: medians) or (n = 1, under the GIL) from
 * rng.standard_normal(3) once the impact is known to be valid: a single call's draw, the batch of
 * one's; c: REBOUND_BLOCK x n_train doubles of scratch; model_inputs (n, d): each impact's model
 * inputs before any clamping; inside (n, or NULL): their bits inside the trained domain.  Impacts
 * go in blocks: the face frames, then each output's sums over the block, then the states (RTE's
 * triangle read once for those its nested interval does not decide).  Returns 0, or
 * REBOUND_NOT_POSITIVE, REBOUND_FAILED. */
static long rebound_block(const ReboundPlan *plan, Py_ssize_t n, const double *v, const double *w,
                          const double *normal, const double *radius, const double *density, const double *facing,
                          int clamp, const double *scores, PyObject *rng, double *c, double *out, double *model_inputs,
                          long *inside)
{
    const long *g = plan->integers, d = g[I_D], p = g[I_P];
    ImpactState states[REBOUND_BLOCK];
    double drawn[3];
    for (Py_ssize_t start = 0; start < n; start += REBOUND_BLOCK) {
        const Py_ssize_t count = n - start < REBOUND_BLOCK ? n - start : REBOUND_BLOCK;
        for (Py_ssize_t j = 0; j < count; j++) {
            Py_ssize_t i = start + j;
            long bits = face_frame(plan, v + 3 * i, w + 3 * i, normal + 3 * i, radius[i], facing + plan->columns * i,
                                   clamp, &states[j], model_inputs + d * i);
            if (bits < 0)
                return REBOUND_NOT_POSITIVE;
            if (inside)
                inside[i] = bits;
        }
        if (rng) {
            PyObject *values = PyObject_CallMethod(rng, "standard_normal", "(n)", (Py_ssize_t)3);
            if (!values)
                return REBOUND_FAILED;
            int ok = n == 1 && three_floats(values, drawn);
            Py_DECREF(values);
            if (!ok) {
                PyErr_SetString(PyExc_ValueError, "one impact's rng.standard_normal(3): 3 finite float64 scores");
                return REBOUND_FAILED;
            }
        }
        for (long k = 0; k < p; k++) {
            long which = -1; /* the component this row is, if one */
            for (int m = 0; m < 3; m++)
                if (g[I_RN + m] == k)
                    which = m;
            for (Py_ssize_t j = 0; j < count; j++) {
                ImpactState *s = &states[j];
                double u = s->u[k] = output_mean(plan, k, s->xw, c);
                if (which < 0)
                    continue;
                const double *z = rng ? &drawn[which] : (scores ? &scores[which * n + start + j] : NULL);
                s->component[which] = physical(transform_of(plan, k),
                                               z ? u + output_std(plan, k, u, c)
                                                           * calibrated_score(plan, k, s->row, *z)
                                                 : u);
            }
        }
        /* RTE's own interval where its nested one does not decide: its triangle read once for them all */
        Py_ssize_t undecided[REBOUND_BLOCK], open = 0;
        for (Py_ssize_t j = 0; j < count; j++)
            if (!energy_state(plan, &states[j]))
                undecided[open++] = j;
        if (open) {
            const long k = g[I_RTE], n_train = g[I_N];
            double norms[REBOUND_BLOCK];
            for (Py_ssize_t m = 0; m < open; m++)
                output_mean(plan, k, states[undecided[m]].xw, c + m * n_train);
            squared_norms(PLAN_DOUBLES(plan, P_PACKED) + PLAN_LONGS(plan, P_OFFSETS)[k], c, n_train,
                          PLAN_LONGS(plan, P_LENGTHS)[k], open, norms);
            for (Py_ssize_t m = 0; m < open; m++) {
                ImpactState *s = &states[undecided[m]];
                rte_bounds(plan, s->row, s->u[k], transform_of(plan, k)[PRIOR] - norms[m], 0, &s->bottom, &s->top);
            }
        }
        for (Py_ssize_t j = 0; j < count; j++) {
            Py_ssize_t i = start + j;
            outgoing_state(&states[j], v + 3 * i, w + 3 * i, normal + 3 * i, radius[i], density[i], out + 6 * i);
        }
    }
    return 0;
}

/* The facing's values (plan->columns) from a tuple of floats into out: 0, else -1 with ValueError set. */
static int read_facing(const ReboundPlan *plan, PyObject *facing, double *out)
{
    if (!PyTuple_Check(facing) || PyTuple_GET_SIZE(facing) != plan->columns) {
        PyErr_Format(PyExc_ValueError, "facing must be a tuple of %zd floats", plan->columns);
        return -1;
    }
    for (Py_ssize_t i = 0; i < plan->columns; i++) {
        PyObject *value = PyTuple_GET_ITEM(facing, i);
        if (!PyFloat_CheckExact(value)) {
            PyErr_SetString(PyExc_ValueError, "facing must be a tuple of floats");
            return -1;
        }
        out[i] = PyFloat_AS_DOUBLE(value);
    }
    return 0;
}

static PyObject *rebound_one(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "rebound_one(plan, v_in, omega_in, normal, radius, density, facing, clamp, "
                                         "rng) takes 9 arguments");
        return NULL;
    }
    ReboundPlan *plan = PyCapsule_GetPointer(args[0], PLAN_NAME);
    if (!plan)
        return NULL;
    double facing_values[MAX_DIMENSIONS];
    if (read_facing(plan, args[6], facing_values) < 0)
        return NULL;
    int clamp = PyObject_IsTrue(args[7]);
    if (clamp < 0)
        return NULL;
    const double *limits = plan->doubles;
    double v[3], w[3], normal[3], radius, density, out[6], model_inputs[MAX_DIMENSIONS];
    if (!three_floats(args[1], v) || !three_floats(args[2], w) || !three_floats(args[3], normal)
        || !real_scalar(args[4], &radius) || !real_scalar(args[5], &density) || !isfinite(radius) || !(radius > 0.0)
        || !(limits[D_DENSITY_LOW_INCLUSIVE] != 0.0 ? density >= limits[D_DENSITY_LOW] : density > limits[D_DENSITY_LOW])
        || !(limits[D_DENSITY_HIGH_INCLUSIVE] != 0.0 ? density <= limits[D_DENSITY_HIGH]
                                                      : density < limits[D_DENSITY_HIGH])
        || fabs(sqrt(dot3(normal, normal)) - 1.0) > limits[D_UNIT_TOLERANCE] || !(dot3(v, normal) < 0.0))
        Py_RETURN_NONE;
    long inside, status = rebound_block(plan, 1, v, w, normal, &radius, &density, facing_values, clamp, NULL,
                                        args[8] == Py_None ? NULL : args[8], plan->scratch, out, model_inputs, &inside);
    if (status == REBOUND_FAILED)
        return NULL;
    if (status == REBOUND_NOT_POSITIVE) /* the array path refuses it naming the input */
        Py_RETURN_NONE;
    return Py_BuildValue("(ddddddl)", out[0], out[1], out[2], out[3], out[4], out[5], inside);
}

/* rebound_many(plan, v_in, omega_in, normal (n, 3 each), radius, density (n), facing (n, columns),
 * clamp, scores (3, n) or (0,): medians, out (n, 6), model_inputs (n, d), n): the rebounds of n
 * impacts the caller has validated (a positive radius, a unit normal, v_in toward
 * the face), each as rebound_one's; ValueError where a log-scaled input is not positive. */
static PyObject *rebound_many(PyObject *self, PyObject *args)
{
    enum { VELOCITY, SPIN, NORMAL, RADIUS, DENSITY, FACING, SCORES, OUT, MODEL_INPUTS, BUFFERS };
    static const BufferSpec specs[BUFFERS] = {{"v_in", 0, 0},   {"omega_in", 0, 0}, {"normal", 0, 0},
                                              {"radius", 0, 0}, {"density", 0, 0},  {"facing", 0, 0},
                                              {"scores", 0, 0}, {"out", 1, 0},      {"model_inputs", 1, 0}};
    PyObject *capsule, *objects[BUFFERS];
    Py_buffer views[BUFFERS];
    int clamp;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "OOOOOOOpOOOn", &capsule, &objects[VELOCITY], &objects[SPIN], &objects[NORMAL],
                          &objects[RADIUS], &objects[DENSITY], &objects[FACING], &clamp, &objects[SCORES],
                          &objects[OUT], &objects[MODEL_INPUTS], &n))
        return NULL;
    ReboundPlan *plan = PyCapsule_GetPointer(capsule, PLAN_NAME);
    if (!plan || get_buffers(objects, views, specs, BUFFERS) < 0)
        return NULL;
    const Py_ssize_t item = sizeof(double), d = plan->integers[I_D], columns = plan->columns;
    const int drawn = views[SCORES].len > 0;
    int ok = n >= 0 && views[VELOCITY].len == item * 3 * n && views[SPIN].len == item * 3 * n
             && views[NORMAL].len == item * 3 * n && views[RADIUS].len == item * n && views[DENSITY].len == item * n
             && views[FACING].len == item * columns * n && (!drawn || views[SCORES].len == item * 3 * n)
             && views[OUT].len == item * 6 * n && views[MODEL_INPUTS].len == item * d * n;
    if (!ok)
        PyErr_SetString(PyExc_ValueError, "rebound_many: buffer sizes do not match n impacts");
    double *c = ok ? scratch(REBOUND_BLOCK * plan->integers[I_N]) : NULL; /* this call's: the GIL is released */
    ok = ok && c;
    long failed = 0;
    if (ok) {
        const double *v = views[VELOCITY].buf, *w = views[SPIN].buf, *normal = views[NORMAL].buf;
        const double *radius = views[RADIUS].buf, *density = views[DENSITY].buf, *facing = views[FACING].buf;
        const double *scores = views[SCORES].buf;
        double *out = views[OUT].buf, *model_inputs = views[MODEL_INPUTS].buf;
        Py_BEGIN_ALLOW_THREADS
        failed = rebound_block(plan, n, v, w, normal, radius, density, facing, clamp, drawn ? scores : NULL, NULL, c,
                               out, model_inputs, NULL) < 0;
        Py_END_ALLOW_THREADS
    }
    PyMem_RawFree(c);
    release_buffers(views, BUFFERS);
    if (ok && failed)
        PyErr_SetString(PyExc_ValueError, "rebound_many: a log-scaled model input is not > 0");
    if (!ok || failed)
        return NULL;
    Py_RETURN_NONE;
}

/* ---- One prediction (prediction_plan, predict_one) ---------------------------------------------
 *
 * api.query.predict's answer for one impact given as Python objects: the model's inputs (the spin
 * as omega R / |v| where the model takes it so, the facing's properties), whether they lie in the
 * trained domain, each asked learnt output's median, half-width and central interval (its
 * calibration's multipliers, blended between its bands' centres at the query), the outputs derived
 * from them (divided by sin or cos of the angle, R / |v|, the incident spin) and, where asked, the
 * consistent state (consistency.py: the components scaled by one factor into RTE's central
 * interval, RTE their energy; RTE's triangle read only where its nested interval does not decide).
 * prediction_plan(arrays, integers, doubles, fields, reads, extras): a rebound plan's arrays,
 * integers and doubles for the stack of the learnt outputs the answer needs (its component rows -1
 * where not consistent), fields (F, FIELD_COLUMNS) int64: what each returned value is, reads (p,)
 * int64: the rows whose triangles are read (their stds and intervals), extras (EXTRAS doubles).
 * predict_one(plan, radius, velocity, angle, omega, facing, strict): the F values and whether every
 * input lies in the trained domain, or None where the arguments are not one valid impact or, with
 * strict, one outside the domain (the array path then answers or raises naming the field). */

enum { F_ROW, F_QUANTITY, F_DIVISOR, F_FLAGS, FIELD_COLUMNS };
enum { Q_MEDIAN, Q_HALF_WIDTH, Q_LOW, Q_HIGH };
#define FIELD_RESCALED 1    /* scaled by the consistent state's factor */
#define FIELD_NORMAL_NAN 2  /* NaN above the normal incidence angle (Rt: vt_in ~ 0) */
#define FIELD_ENERGY 4      /* the consistent state's energy (RTE's median) */
/* the extras: the interval's normal score (0: none), whether the state is consistent, the angle
 * above which FIELD_NORMAL_NAN holds, the angle's physical limits (low, high, each inclusive or not) */
enum { X_SCORE, X_CONSISTENT, X_NORMAL_ANGLE, X_ANGLE_LOW, X_ANGLE_HIGH, X_ANGLE_LOW_INCLUSIVE,
       X_ANGLE_HIGH_INCLUSIVE, EXTRAS };

typedef struct {
    ReboundPlan base;
    Py_buffer fields, reads;
    Py_ssize_t count; /* F */
    double extras[EXTRAS];
} PredictionPlan;

static const char PREDICTION_PLAN_NAME[] = "rockbounce.prediction_plan";

static void free_prediction_plan(PyObject *capsule)
{
    PredictionPlan *plan = PyCapsule_GetPointer(capsule, PREDICTION_PLAN_NAME);
    if (!plan)
        return;
    empty_plan(&plan->base);
    PyBuffer_Release(&plan->fields);
    PyBuffer_Release(&plan->reads);
    PyMem_RawFree(plan);
}

static PyObject *prediction_plan(PyObject *self, PyObject *args)
{
    PyObject *arrays, *integers, *doubles, *fields, *reads, *extras;
    if (!PyArg_ParseTuple(args, "O!O!O!OOO!", &PyTuple_Type, &arrays, &PyTuple_Type, &integers, &PyTuple_Type,
                          &doubles, &fields, &reads, &PyTuple_Type, &extras))
        return NULL;
    if (PyTuple_GET_SIZE(extras) != EXTRAS) {
        PyErr_Format(PyExc_ValueError, "prediction_plan takes %d extras", EXTRAS);
        return NULL;
    }
    PredictionPlan *plan = PyMem_RawCalloc(1, sizeof(PredictionPlan));
    if (!plan)
        return PyErr_NoMemory();
    for (int i = 0; i < EXTRAS; i++)
        plan->extras[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(extras, i));
    if (PyErr_Occurred() || fill_plan(&plan->base, arrays, integers, doubles, 0, 1) < 0) {
        PyMem_RawFree(plan);
        return NULL;
    }
    if (get_array(fields, &plan->fields, 0, "fields", "l", sizeof(long), "int64") < 0) {
        empty_plan(&plan->base);
        PyMem_RawFree(plan);
        return NULL;
    }
    if (get_array(reads, &plan->reads, 0, "reads", "l", sizeof(long), "int64") < 0) {
        empty_plan(&plan->base);
        PyBuffer_Release(&plan->fields);
        PyMem_RawFree(plan);
        return NULL;
    }
    const long *g = plan->base.integers, p = g[I_P], *spec = plan->fields.buf;
    plan->count = plan->fields.len / (Py_ssize_t)(FIELD_COLUMNS * sizeof(long));
    int ok = plan->fields.len == plan->count * (Py_ssize_t)(FIELD_COLUMNS * sizeof(long))
             && plan->reads.len == p * (Py_ssize_t)sizeof(long)
             && (plan->extras[X_CONSISTENT] == 0.0 || (g[I_RN] >= 0 && g[I_TANGENTIAL] >= 0 && g[I_SPIN] >= 0));
    for (Py_ssize_t f = 0; ok && f < plan->count; f++, spec += FIELD_COLUMNS)
        ok = spec[F_ROW] >= 0 && spec[F_ROW] < p && spec[F_QUANTITY] >= Q_MEDIAN && spec[F_QUANTITY] <= Q_HIGH
             && spec[F_DIVISOR] >= DIV_NONE && spec[F_DIVISOR] <= DIV_ROLLING_SPIN
             && (spec[F_QUANTITY] == Q_MEDIAN || ((const long *)plan->reads.buf)[spec[F_ROW]])
             && (spec[F_QUANTITY] < Q_LOW || plan->extras[X_SCORE] > 0.0);
    PyObject *capsule = NULL;
    if (!ok)
        PyErr_SetString(PyExc_ValueError, "prediction_plan: its fields, reads and extras do not match the stack");
    else
        capsule = PyCapsule_New(plan, PREDICTION_PLAN_NAME, free_prediction_plan);
    if (!capsule) {
        empty_plan(&plan->base);
        PyBuffer_Release(&plan->fields);
        PyBuffer_Release(&plan->reads);
        PyMem_RawFree(plan);
    }
    return capsule;
}

static PyObject *predict_one(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError,
                        "predict_one(plan, radius, velocity, angle, omega, facing, strict) takes 7 arguments");
        return NULL;
    }
    PredictionPlan *prediction = PyCapsule_GetPointer(args[0], PREDICTION_PLAN_NAME);
    if (!prediction)
        return NULL;
    const ReboundPlan *plan = &prediction->base;
    const double *extras = prediction->extras;
    double impact[4], facing[MAX_DIMENSIONS];
    if (read_facing(plan, args[5], facing) < 0)
        return NULL;
    int strict = PyObject_IsTrue(args[6]);
    if (strict < 0)
        return NULL;
    for (int i = 0; i < 4; i++)
        if (!real_scalar(args[1 + i], &impact[i]))
            Py_RETURN_NONE;
    const double radius = impact[0], velocity = impact[1], angle = impact[2], omega = impact[3];
    if (!(isfinite(radius) && radius > 0.0 && isfinite(velocity) && velocity > 0.0 && isfinite(omega)
          && (extras[X_ANGLE_LOW_INCLUSIVE] != 0.0 ? angle >= extras[X_ANGLE_LOW] : angle > extras[X_ANGLE_LOW])
          && (extras[X_ANGLE_HIGH_INCLUSIVE] != 0.0 ? angle <= extras[X_ANGLE_HIGH] : angle < extras[X_ANGLE_HIGH])))
        Py_RETURN_NONE;

    const long *g = plan->integers, d = g[I_D], p = g[I_P];
    const long *codes = PLAN_LONGS(plan, P_INPUT_CODES), *log_inputs = PLAN_LONGS(plan, P_LOG_INPUTS);
    const double *low = PLAN_DOUBLES(plan, P_DOMAIN_LOW), *high = PLAN_DOUBLES(plan, P_DOMAIN_HIGH);
    double row[MAX_DIMENSIONS], xw[MAX_DIMENSIONS];
    int inside = 1;
    for (long i = 0; i < d; i++) {
        switch (codes[i]) {
        case CODE_RADIUS: row[i] = radius; break;
        case CODE_SPEED: row[i] = velocity; break;
        case CODE_ANGLE: row[i] = angle; break;
        case CODE_OMEGA: row[i] = omega; break;
        case CODE_SPIN_RATIO: row[i] = omega * radius / velocity; break;
        default: row[i] = facing[codes[i] - CODE_FACING];
        }
        inside = inside && row[i] >= low[i] && row[i] <= high[i];
        if (log_inputs[i] && !(row[i] > 0.0))
            Py_RETURN_NONE;
        xw[i] = log_inputs[i] ? log(row[i]) : row[i];
    }
    if (strict && !inside)
        Py_RETURN_NONE;

    /* every row's median; where read, its half-width and interval */
    const long *reads = prediction->reads.buf;
    const double score = extras[X_SCORE];
    double u[MAX_PLAN_ROWS], variance[MAX_PLAN_ROWS], values[MAX_PLAN_ROWS][4], *c = plan->scratch;
    for (long k = 0; k < p; k++) {
        const double *q = transform_of(plan, k);
        u[k] = output_mean(plan, k, xw, c);
        values[k][Q_MEDIAN] = physical(q, u[k]);
        values[k][Q_HALF_WIDTH] = values[k][Q_LOW] = values[k][Q_HIGH] = NAN;
        if (!reads[k])
            continue;
        variance[k] = output_variance(plan, k, c);
        double std = latent_std(q, u[k], variance[k]);
        values[k][Q_HALF_WIDTH] = half_width(q, u[k], std);
        if (score > 0.0) {
            values[k][Q_LOW] = physical(q, u[k] + calibrated_score(plan, k, row, -score) * std);
            values[k][Q_HIGH] = physical(q, u[k] + calibrated_score(plan, k, row, score) * std);
        }
    }

    /* the consistent state: the components' energy ratio kept in RTE's interval (0 to 1 without RTE) */
    double factor = 1.0, energy = NAN;
    if (extras[X_CONSISTENT] != 0.0) {
        double rn = values[g[I_RN]][Q_MEDIAN], vt = values[g[I_TANGENTIAL]][Q_MEDIAN];
        double spin = values[g[I_SPIN]][Q_MEDIAN];
        if (g[I_NORMAL_RATIO])
            rn /= divisor(plan, DIV_SINE, row);
        if (g[I_SPIN_RATIO])
            spin /= divisor(plan, DIV_ROLLING, row);
        double ratio = energy_ratio(rn, vt, spin, sin(angle * RADIANS_PER_DEGREE), radius / velocity, omega);
        double bottom = 0.0, top = 1.0;
        const long r = g[I_RTE];
        if (r >= 0) {
            int decided = 0;
            if (!reads[r]) { /* its nested interval first: no triangle read where that decides */
                rte_bounds(plan, row, u[r], plan->doubles[D_RTE_FLOOR], 1, &bottom, &top);
                decided = ratio > 0.0 && bottom <= ratio && ratio <= top;
                if (!decided) {
                    output_mean(plan, r, xw, c);
                    variance[r] = output_variance(plan, r, c);
                }
            }
            if (!decided)
                rte_bounds(plan, row, u[r], variance[r], 0, &bottom, &top);
        }
        factor = bounded_factor(ratio, bottom, top, &energy);
    }

    PyObject *result = PyTuple_New(prediction->count + 1);
    if (!result)
        return NULL;
    const long *spec = prediction->fields.buf;
    for (Py_ssize_t f = 0; f < prediction->count; f++, spec += FIELD_COLUMNS) {
        const double *own = values[spec[F_ROW]];
        double value = own[spec[F_QUANTITY]];
        if (spec[F_DIVISOR] != DIV_NONE) {
            double by = divisor(plan, spec[F_DIVISOR], row);
            if (spec[F_QUANTITY] == Q_MEDIAN) {
                value /= by;
            } else if (spec[F_QUANTITY] == Q_HALF_WIDTH) {
                value /= fabs(by);
            } else { /* a negative divisor swaps the bounds */
                double a = own[Q_LOW] / by, b = own[Q_HIGH] / by;
                value = spec[F_QUANTITY] == Q_LOW ? (b < a ? b : a) : (b > a ? b : a);
            }
        }
        if ((spec[F_FLAGS] & FIELD_NORMAL_NAN) && angle > extras[X_NORMAL_ANGLE])
            value = NAN;
        if (spec[F_FLAGS] & FIELD_ENERGY)
            value = energy;
        if (spec[F_FLAGS] & FIELD_RESCALED)
            value *= factor;
        PyObject *item = PyFloat_FromDouble(value);
        if (!item) {
            Py_DECREF(result);
            return NULL;
        }
        PyTuple_SET_ITEM(result, f, item);
    }
    PyTuple_SET_ITEM(result, prediction->count, PyBool_FromLong(inside));
    return result;
}

static PyMethodDef methods[] = {
    {"correlations", correlations, METH_VARARGS,
     "correlations(kind, queries, train, out, p, m, n, d[, lengths]): kernel correlations into out (p, m, n), "
     "with lengths each output's first lengths[k] points alone"},
    {"means", means, METH_VARARGS,
     "means(kind, queries, train, weights, lengths, out, p, m, n, d): weighted sums of each output's first "
     "lengths[k] correlations into out (p, m)"},
    {"one_query", one_query, METH_VARARGS,
     "one_query(kind, query, parameters, train, weights, lengths, packed, offsets, sizes, spreads, out, p, n, d): "
     "unbounded mean and std, median, half-width and the bounds at each quantile of spreads (4 + 2 L, p) "
     "of one query"},
    {"rebound_plan", rebound_plan, METH_VARARGS,
     "rebound_plan(arrays, integers, doubles): a capsule of what rebound_one reads (see kernels.ReboundPlan)"},
    {"rebound_one", (PyCFunction)(void (*)(void))rebound_one, METH_FASTCALL,
     "rebound_one(plan, v_in, omega_in, normal, radius, density, facing, clamp, rng): (vx, vy, vz, wx, wy, wz, "
     "inside bits) of one impact, or None where the arguments are not one valid impact"},
    {"rebound_many", rebound_many, METH_VARARGS,
     "rebound_many(plan, v_in, omega_in, normal, radius, density, facing, clamp, scores, out, model_inputs, n): "
     "the rebounds of n validated impacts into out (n, 6)"},
    {"prediction_plan", prediction_plan, METH_VARARGS,
     "prediction_plan(arrays, integers, doubles, fields, reads, extras): a capsule of what predict_one reads "
     "(see kernels.PredictionPlan)"},
    {"predict_one", (PyCFunction)(void (*)(void))predict_one, METH_FASTCALL,
     "predict_one(plan, radius, velocity, angle, omega, facing, strict): the plan's fields of one impact and "
     "whether it lies in the trained domain, or None where the arguments are not one valid impact"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "Fused kernel evaluation (see kernels.py).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
