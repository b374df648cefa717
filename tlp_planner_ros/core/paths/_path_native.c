/*
 * Compiled evaluation of paths.PowerForm (optional): q and its first three derivatives of
 * every axis at many points, from one piecewise polynomial in power form, and (motion) the
 * joint position, velocity, acceleration and jerk of a motion along it by the chain rule.
 *
 * numpy evaluates the 1 kHz samples of a long motion by blocks of matrix products (or by
 * scipy's PPoly); for the 40 000 samples of a 40 s motion along a 7-axis path that was
 * 13 ms of a 100 ms plan. Here each point finds its interval by bisection and evaluates all
 * 4 n columns of that interval by Horner's rule, the columns innermost (contiguous, so the
 * compiler vectorises them). The GIL is released while it runs. Without a C compiler the
 * module is not built and paths.PowerForm evaluates with numpy, to the same values up to
 * rounding.
 *
 * surface() is the z axis of paths.RasterPath: the partial derivatives of its height field
 * (a sum of separable sine waves) and the chain rule along the x-y curve, one pass per
 * point. In numpy those were ten products of temporaries per wave and twenty more for the
 * chain rule: a quarter of the time of a mould window's plan. blade() is paths.BladePath
 * (two phasors, the section normal, the tool angles) in one pass per point, for the same
 * reason (a third of a blade window's plan in numpy).
 */
#define PY_SSIZE_T_CLEAN
#define _GNU_SOURCE  /* sincos */
#include <Python.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* whether a buffer holds native float64 entries (numpy's format "d", or "d" with a native
   byte-order prefix): its item size alone would take int64 entries for doubles */
static int is_double(const Py_buffer *view) {
    const char *format = view->format;
    if (format == NULL || view->itemsize != (Py_ssize_t)sizeof(double)) return 0;
    if (*format == '@' || *format == '=') ++format;
    return format[0] == 'd' && format[1] == '\0';
}

/* the interval i with breaks[i] <= x < breaks[i + 1], clipped to 0 .. m - 1 */
static Py_ssize_t interval_of(const double *breaks, Py_ssize_t m, double x) {
    Py_ssize_t low = 0, high = m;  /* breaks[low] <= x < breaks[high], as far as known */
    if (!(x >= breaks[1])) return 0;
    if (x >= breaks[m - 1]) return m - 1;
    while (high - low > 1) {
        Py_ssize_t middle = low + (high - low) / 2;
        if (x >= breaks[middle]) low = middle; else high = middle;
    }
    return low;
}

/* Evaluate at every point: without time derivatives (sd == NULL) q and its first three
   derivatives into out (4, count, axes); with them q, q-dot, q-ddot, q-dddot of the motion
   s(t) by the chain rule of geometry.chain_rule, in the same order of operations. */
static void sweep(const double *breaks, Py_ssize_t m, const double *coefficients,
                  Py_ssize_t order, Py_ssize_t width, const double *s, const double *sd,
                  const double *sdd, const double *sddd, Py_ssize_t count, double *out,
                  double *value) {
    const Py_ssize_t axes = width / 4;
    double *q = out, *qd = out + count * axes, *qdd = qd + count * axes;
    double *qddd = qdd + count * axes;
    Py_ssize_t interval = 0;
    for (Py_ssize_t p = 0; p < count; ++p) {
        const double x = s[p];
        /* sorted points (the samples of a motion) mostly stay in the last one's interval */
        int inside = x >= breaks[interval] && (interval == m - 1 || x < breaks[interval + 1]);
        if (!inside) interval = interval_of(breaks, m, x);
        const double local = x - breaks[interval];
        const double *c = coefficients + (size_t)interval * order * width;
        for (Py_ssize_t j = 0; j < width; ++j) value[j] = c[j];
        for (Py_ssize_t k = 1; k < order; ++k) {
            const double *row = c + k * width;
            for (Py_ssize_t j = 0; j < width; ++j) value[j] = value[j] * local + row[j];
        }
        const double *g0 = value, *g1 = value + axes, *g2 = value + 2 * axes;
        const double *g3 = value + 3 * axes;
        const size_t at = (size_t)p * axes;
        if (sd == NULL) {
            memcpy(q + at, g0, sizeof(double) * axes);
            memcpy(qd + at, g1, sizeof(double) * axes);
            memcpy(qdd + at, g2, sizeof(double) * axes);
            memcpy(qddd + at, g3, sizeof(double) * axes);
            continue;
        }
        const double v = sd[p], a = sdd[p], j3 = sddd[p];
        const double v2 = v * v, v3 = v * v * v, cross = 3.0 * v * a;
        for (Py_ssize_t i = 0; i < axes; ++i) {
            q[at + i] = g0[i];
            qd[at + i] = g1[i] * v;
            qdd[at + i] = g2[i] * v2 + g1[i] * a;
            qddd[at + i] = g3[i] * v3 + g2[i] * cross + g1[i] * j3;
        }
    }
}

/* evaluate(breaks, coefficients, m, order, width, s, out) or
   motion(breaks, coefficients, m, order, width, s, sd, sdd, sddd, out) */
static PyObject *call(PyObject *args, int with_motion) {
    enum { MOST = 7 };
    const char *names[MOST] = {"breaks", "coefficients", "s", "sd", "sdd", "sddd", "out"};
    PyObject *objects[MOST] = {NULL};
    Py_ssize_t m, order, width;
    int parsed = with_motion
        ? PyArg_ParseTuple(args, "OOnnnOOOOO", &objects[0], &objects[1], &m, &order, &width,
                           &objects[2], &objects[3], &objects[4], &objects[5], &objects[6])
        : PyArg_ParseTuple(args, "OOnnnOO", &objects[0], &objects[1], &m, &order, &width,
                           &objects[2], &objects[6]);
    if (!parsed) return NULL;
    if (m < 1 || order < 1 || width < 4 || width % 4) {
        PyErr_SetString(PyExc_ValueError, "inconsistent polynomial sizes");
        return NULL;
    }
    Py_buffer views[MOST];
    int taken[MOST] = {0}, ok = 1;
    Py_ssize_t count = 0;
    for (int i = 0; i < MOST && ok; ++i) {
        if (objects[i] == NULL) continue;
        if (PyObject_GetBuffer(objects[i], &views[i],
                               PyBUF_C_CONTIGUOUS | PyBUF_FORMAT
                               | (i == 6 ? PyBUF_WRITABLE : 0)) < 0) {
            ok = 0;
            break;
        }
        taken[i] = 1;
        if (!is_double(&views[i])) {
            PyErr_Format(PyExc_ValueError, "%s: expected float64 entries", names[i]);
            ok = 0;
            break;
        }
        if (i == 2) count = views[i].len / (Py_ssize_t)sizeof(double);
        Py_ssize_t expected = i == 0 ? m + 1 : i == 1 ? m * order * width
                              : i == 6 ? 4 * count * (width / 4) : count;
        if (views[i].len != expected * (Py_ssize_t)sizeof(double)) {
            PyErr_Format(PyExc_ValueError, "%s: expected %zd entries, got %zd", names[i],
                         expected, views[i].len / (Py_ssize_t)sizeof(double));
            ok = 0;
        }
    }
    double *value = ok ? malloc(sizeof(double) * (size_t)width) : NULL;
    if (ok && !value) PyErr_NoMemory();
    if (value) {
        Py_BEGIN_ALLOW_THREADS
        sweep(views[0].buf, m, views[1].buf, order, width, views[2].buf,
              with_motion ? views[3].buf : NULL, with_motion ? views[4].buf : NULL,
              with_motion ? views[5].buf : NULL, count, views[6].buf, value);
        Py_END_ALLOW_THREADS
        free(value);
    }
    for (int i = 0; i < MOST; ++i)
        if (taken[i]) PyBuffer_Release(&views[i]);
    if (!value) return NULL;
    Py_RETURN_NONE;
}

static PyObject *evaluate(PyObject *self, PyObject *args) {
    (void)self;
    return call(args, 0);
}

static PyObject *motion(PyObject *self, PyObject *args) {
    (void)self;
    return call(args, 1);
}

/* q and its first three derivatives of the raster (out: (4, count, 3)) from those of its x-y
   curve (xy: (4, count, 2)) and the waves of the height field (waves: (count_waves, 5) rows
   amplitude, kx, ky, px, py): z by the partials and the chain rule of
   paths.RasterPath.evaluate */
static void surface_sweep(const double *waves, Py_ssize_t count_waves, const double *xy,
                          Py_ssize_t count, double *out) {
    /* a line of the raster keeps y: the y factors of the waves are kept from the point
       before while y is the same (for at most KEPT waves) */
    enum { KEPT = 16 };
    double kept_sin[KEPT], kept_cos[KEPT], kept_y = NAN;
    const int keep = count_waves <= KEPT;
    for (Py_ssize_t p = 0; p < count; ++p) {
        const double *c0 = xy + 2 * p, *c1 = c0 + 2 * count, *c2 = c1 + 2 * count;
        const double *c3 = c2 + 2 * count;
        const double x = c0[0], y = c0[1];
        const int same_y = keep && y == kept_y;
        double f = 0, fx = 0, fy = 0, fxx = 0, fxy = 0, fyy = 0;
        double fxxx = 0, fxxy = 0, fxyy = 0, fyyy = 0;
        for (Py_ssize_t k = 0; k < count_waves; ++k) {
            const double *w = waves + 5 * k;
            const double amplitude = w[0], kx = w[1], ky = w[2];
            double ax, cx, ay, cy;
            sincos(kx * x + w[3], &ax, &cx);
            if (same_y) {
                ay = kept_sin[k];
                cy = kept_cos[k];
            } else {
                sincos(ky * y + w[4], &ay, &cy);
                if (keep) { kept_sin[k] = ay; kept_cos[k] = cy; }
            }
            /* sin, cos, -sin, -cos times k^n */
            const double x0 = ax, x1 = kx * cx, x2 = -kx * kx * ax, x3 = -kx * kx * kx * cx;
            const double y0 = amplitude * ay, y1 = amplitude * ky * cy;
            const double y2 = -amplitude * ky * ky * ay, y3 = -amplitude * ky * ky * ky * cy;
            f += x0 * y0; fx += x1 * y0; fy += x0 * y1;
            fxx += x2 * y0; fxy += x1 * y1; fyy += x0 * y2;
            fxxx += x3 * y0; fxxy += x2 * y1; fxyy += x1 * y2; fyyy += x0 * y3;
        }
        kept_y = y;
        const double u1 = c1[0], v1 = c1[1], u2 = c2[0], v2 = c2[1], u3 = c3[0], v3 = c3[1];
        double *o0 = out + 3 * p, *o1 = o0 + 3 * count, *o2 = o1 + 3 * count;
        double *o3 = o2 + 3 * count;
        o0[0] = x; o0[1] = y; o1[0] = u1; o1[1] = v1;
        o2[0] = u2; o2[1] = v2; o3[0] = u3; o3[1] = v3;
        o0[2] = f;
        o1[2] = fx * u1 + fy * v1;
        o2[2] = fxx * u1 * u1 + 2.0 * fxy * u1 * v1 + fyy * v1 * v1 + fx * u2 + fy * v2;
        o3[2] = fxxx * u1 * u1 * u1 + 3.0 * fxxy * u1 * u1 * v1 + 3.0 * fxyy * u1 * v1 * v1
                + fyyy * v1 * v1 * v1
                + 3.0 * (fxx * u1 * u2 + fxy * (u2 * v1 + u1 * v2) + fyy * v1 * v2)
                + fx * u3 + fy * v3;
    }
}

/* Take the float64 buffers of the n objects, the last one writable: n on success, else the
   Python error is set and no buffer is held */
static int take_doubles(PyObject *const *objects, const char *const *names, int n,
                        Py_buffer *views) {
    for (int i = 0; i < n; ++i) {
        int fault = PyObject_GetBuffer(objects[i], &views[i], PyBUF_C_CONTIGUOUS | PyBUF_FORMAT
                                       | (i == n - 1 ? PyBUF_WRITABLE : 0));
        if (!fault && !is_double(&views[i])) {
            PyErr_Format(PyExc_ValueError, "%s: expected float64 entries", names[i]);
            PyBuffer_Release(&views[i]);
            fault = 1;
        }
        if (fault) {
            while (i-- > 0) PyBuffer_Release(&views[i]);
            return 0;
        }
    }
    return n;
}

static void release_all(Py_buffer *views, int n) {
    for (int i = 0; i < n; ++i) PyBuffer_Release(&views[i]);
}

/* entries of a float64 buffer */
static Py_ssize_t entries(const Py_buffer *view) {
    return view->len / (Py_ssize_t)sizeof(double);
}

/* surface(waves, xy, out): see surface_sweep */
static PyObject *surface(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *objects[3];
    const char *names[3] = {"waves", "xy", "out"};
    Py_buffer views[3];
    if (!PyArg_ParseTuple(args, "OOO", &objects[0], &objects[1], &objects[2])
            || !take_doubles(objects, names, 3, views))
        return NULL;
    const Py_ssize_t count_waves = entries(&views[0]) / 5, count = entries(&views[1]) / 8;
    if (entries(&views[0]) != 5 * count_waves || entries(&views[1]) != 8 * count
            || entries(&views[2]) != 12 * count) {
        PyErr_SetString(PyExc_ValueError, "surface: expected waves (W, 5), xy (4, K, 2) "
                        "and out (4, K, 3)");
        release_all(views, 3);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    surface_sweep(views[0].buf, count_waves, views[1].buf, count, views[2].buf);
    Py_END_ALLOW_THREADS
    release_all(views, 3);
    Py_RETURN_NONE;
}

/* q and its first three derivatives of paths.BladePath (out: (4, count, 5): x, y, z, A, C)
   at the parameters u, from its numbers (blade: a, b, twist, pitch, lean, tilt, turns):
   the same phasors, section normal and tool angles as its numpy evaluation */
static void blade_sweep(const double *blade, const double *u, Py_ssize_t count, double *out) {
    const double tau = 6.283185307179586;
    const double a = blade[0], b = blade[1], kappa = blade[2], pitch = blade[3];
    const double lean = blade[4], tilt = blade[5], turns = blade[6];
    const double amplitude[2] = {0.5 * (a + b), 0.5 * (a - b)};
    const double omega[2] = {kappa + tau, kappa - tau};
    const double ab = a * b, spread = a * a - b * b;
    for (Py_ssize_t p = 0; p < count; ++p) {
        const double s = u[p];
        double *o0 = out + 5 * p, *o1 = o0 + 5 * count, *o2 = o1 + 5 * count;
        double *o3 = o2 + 5 * count;
        /* x + i y = sum of A e^(i omega u); its k-th derivative has the factor (i omega)^k */
        double x[4] = {0, 0, 0, 0}, y[4] = {0, 0, 0, 0};
        for (int j = 0; j < 2; ++j) {
            double sine, cosine;
            sincos(omega[j] * s, &sine, &cosine);
            const double w = omega[j], r0 = amplitude[j], r1 = r0 * w, r2 = r1 * w;
            const double r3 = r2 * w;
            x[0] += r0 * cosine; y[0] += r0 * sine;
            x[1] -= r1 * sine; y[1] += r1 * cosine;
            x[2] -= r2 * cosine; y[2] -= r2 * sine;
            x[3] += r3 * sine; y[3] -= r3 * cosine;
        }
        const double phi = tau * s;
        double sine, cosine, sine2, cosine2;
        sincos(phi, &sine, &cosine);
        sincos(2.0 * phi, &sine2, &cosine2);
        /* the section normal's angle, unwrapped, and its phi-derivatives */
        double nu = atan2(a * sine, b * cosine);
        nu += tau * nearbyint((phi - nu) / tau);
        const double d = b * b * cosine * cosine + a * a * sine * sine;
        const double d1 = spread * sine2, d2 = 2.0 * spread * cosine2;
        const double n1 = ab / d, n2 = -ab * d1 / (d * d);
        const double n3 = -ab * (d2 / (d * d) - 2.0 * d1 * d1 / (d * d * d));
        o0[0] = x[0]; o0[1] = y[0]; o0[2] = pitch * s;
        o0[3] = tilt * sine + lean * s / turns; o0[4] = nu + kappa * s;
        o1[0] = x[1]; o1[1] = y[1]; o1[2] = pitch;
        o1[3] = tilt * tau * cosine + lean / turns; o1[4] = n1 * tau + kappa;
        o2[0] = x[2]; o2[1] = y[2]; o2[2] = 0.0;
        o2[3] = -tilt * tau * tau * sine; o2[4] = n2 * tau * tau;
        o3[0] = x[3]; o3[1] = y[3]; o3[2] = 0.0;
        o3[3] = -tilt * tau * tau * tau * cosine; o3[4] = n3 * tau * tau * tau;
    }
}

/* blade(numbers, u, out): see blade_sweep */
static PyObject *blade(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *objects[3];
    const char *names[3] = {"numbers", "u", "out"};
    Py_buffer views[3];
    if (!PyArg_ParseTuple(args, "OOO", &objects[0], &objects[1], &objects[2])
            || !take_doubles(objects, names, 3, views))
        return NULL;
    const Py_ssize_t count = entries(&views[1]);
    if (entries(&views[0]) != 7 || entries(&views[2]) != 20 * count) {
        PyErr_SetString(PyExc_ValueError, "blade: expected numbers (7,), u (K,) and "
                        "out (4, K, 5)");
        release_all(views, 3);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    blade_sweep(views[0].buf, views[1].buf, count, views[2].buf);
    Py_END_ALLOW_THREADS
    release_all(views, 3);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"evaluate", evaluate, METH_VARARGS,
     "evaluate(breaks, coefficients, m, order, width, s, out): see paths.PowerForm."},
    {"motion", motion, METH_VARARGS,
     "motion(breaks, coefficients, m, order, width, s, sd, sdd, sddd, out): see "
     "paths.PowerForm.motion."},
    {"surface", surface, METH_VARARGS,
     "surface(waves, xy, out): q, q', q'', q''' of a raster, see paths.RasterPath."},
    {"blade", blade, METH_VARARGS,
     "blade(numbers, u, out): q, q', q'', q''' of a blade pass, see paths.BladePath."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_path_native",
                                    "Compiled evaluation of piecewise polynomials in power form.",
                                    -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__path_native(void) { return PyModule_Create(&module); }
