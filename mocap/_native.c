/* mocap.bvh's compiled kernels: the MOTION rows of a BVH file as float64, and their Euler angles
 * as quaternions. Without this module mocap.bvh computes the same with numpy.
 *
 * parse_rows(data, start, out, n_channels) -> bool fills `out` (a writable buffer of
 * len(out) / 8 / n_channels rows of n_channels doubles) from data[start:] and returns True when
 * the text holds exactly that many rows, each of exactly n_channels finite numbers; on anything
 * else it returns False and mocap.bvh's exact per-line pass names the problem. Lines end at
 * '\n'; blanks are ' ', '\t', '\r', '\f', '\v'; a line of blanks only is skipped; a number is
 * [+-]?(digits[.digits*]|.digits)([eE][+-]?digits)?, the grammar of mocap.bvh._NUMBER.
 *
 * Values are correctly rounded, the same bits as Python's float() and np.loadtxt: a decimal of
 * at most 19 significant digits whose integer m <= 2^53 and power of ten |e| <= 22 is
 * m * 10^e or m / 10^-e, one IEEE operation on two exact doubles (Clinger's fast path); any
 * other number goes to PyOS_string_to_double, Python's own correctly rounded conversion (which,
 * unlike strtod, ignores the C locale).
 *
 * euler_quats(values, n_channels, cols, order, half, out) converts Euler angles in degrees to
 * quaternions in one pass (mocap.bvh._quat_from_halves, operation for operation, with the C
 * library's cos and sin, which numpy's float64 np.cos and np.sin call too: the same bits as the
 * numpy conversion, in under half its time).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

static const double POW10[23] = {
    1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};

static inline int is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

static inline int is_digit(char c) { return c >= '0' && c <= '9'; }

/* The number at *p (p < end): stores it in *value and moves *p past it. Returns 0 when the
 * token is no number of the grammar, is not followed by a blank, '\n' or the end, or is not
 * finite. */
static int parse_number(const char **p, const char *end, double *value) {
    const char *s = *p, *token = s;
    int negative = 0;
    if (*s == '+' || *s == '-') {
        negative = *s == '-';
        s++;
    }
    uint64_t m = 0;
    int digits = 0;          /* significant digits in m */
    Py_ssize_t mantissa = 0; /* digits seen before any exponent */
    Py_ssize_t exp10 = 0;    /* wide: a 2 GiB token of zeros cannot overflow it */
    int slow = 0;
    for (; s < end && is_digit(*s); s++, mantissa++) {
        int d = *s - '0';
        if (m == 0 && d == 0) continue;
        if (digits == 19) {
            slow = 1;
            continue;
        }
        m = m * 10 + (uint64_t)d;
        digits++;
    }
    if (s < end && *s == '.') {
        s++;
        for (; s < end && is_digit(*s); s++, mantissa++) {
            int d = *s - '0';
            if (digits == 19) {
                slow = 1;
                continue;
            }
            if (m == 0 && d == 0) {
                exp10--;
                continue;
            }
            m = m * 10 + (uint64_t)d;
            digits++;
            exp10--;
        }
    }
    if (mantissa == 0) return 0;
    if (s < end && (*s == 'e' || *s == 'E')) {
        s++;
        int exp_negative = 0;
        if (s < end && (*s == '+' || *s == '-')) {
            exp_negative = *s == '-';
            s++;
        }
        if (s >= end || !is_digit(*s)) return 0;
        Py_ssize_t e = 0;
        for (; s < end && is_digit(*s); s++) {
            if (e < 100000) e = e * 10 + (*s - '0');
        }
        if (e >= 100000) slow = 1;
        exp10 += exp_negative ? -e : e;
    }
    if (s < end && !is_blank(*s) && *s != '\n') return 0;
    *p = s;
    if (!slow && m <= ((uint64_t)1 << 53)) {
        if (m == 0) {
            *value = negative ? -0.0 : 0.0;
            return 1;
        }
        if (exp10 >= -22 && exp10 <= 22) {
            double v = exp10 >= 0 ? (double)m * POW10[exp10] : (double)m / POW10[-exp10];
            *value = negative ? -v : v;
            return 1;
        }
    }
    /* Python's conversion needs a NUL-terminated copy of the token. */
    size_t len = (size_t)(s - token);
    char local[128];
    char *text = len < sizeof local ? local : PyMem_Malloc(len + 1);
    if (text == NULL) return 0;
    memcpy(text, token, len);
    text[len] = '\0';
    char *stop = NULL;
    double v = PyOS_string_to_double(text, &stop, NULL);
    int ok = stop == text + len && !(v == -1.0 && PyErr_Occurred()) && isfinite(v);
    if (text != local) PyMem_Free(text);
    if (PyErr_Occurred()) PyErr_Clear();
    *value = v;
    return ok;
}

/* Fill out[0 : rows * n_channels] from [p, end); 1 when the text is exactly that many rows. */
static int parse_block(const char *p, const char *end, double *out, Py_ssize_t rows,
                       Py_ssize_t n_channels) {
    Py_ssize_t row = 0;
    while (p < end) {
        Py_ssize_t col = 0;
        double *dst = out + row * n_channels;
        for (;;) {
            while (p < end && is_blank(*p)) p++;
            if (p == end || *p == '\n') break;
            if (row == rows || col == n_channels) return 0;
            if (!parse_number(&p, end, dst + col)) return 0;
            col++;
        }
        if (col) {
            if (col != n_channels) return 0;
            row++;
        }
        if (p < end) p++; /* the '\n' */
    }
    return row == rows;
}

static PyObject *parse_rows(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer data, out;
    Py_ssize_t start, n_channels;
    if (!PyArg_ParseTuple(args, "y*nw*n", &data, &start, &out, &n_channels)) return NULL;
    int ok = 0;
    if (n_channels <= 0 || start < 0 || start > data.len ||
        out.len % ((Py_ssize_t)sizeof(double) * n_channels) != 0) {
        PyErr_SetString(PyExc_ValueError, "parse_rows: bad start, out size or n_channels");
    } else {
        Py_ssize_t rows = out.len / (Py_ssize_t)sizeof(double) / n_channels;
        const char *text = (const char *)data.buf;
        ok = parse_block(text + start, text + data.len, (double *)out.buf, rows, n_channels);
    }
    PyBuffer_Release(&data);
    PyBuffer_Release(&out);
    if (PyErr_Occurred()) return NULL;
    return PyBool_FromLong(ok);
}

/* Sign of e_i e_j = +-e_k for distinct axes (X=0, Y=1, Z=2): +1 for XY, YZ, ZX. */
static int cyclic(int i, int j) { return (j - i + 3) % 3 == 1 ? 1 : -1; }

/* One joint's quaternion from its three angles, mocap.bvh._quat_from_halves operation for
 * operation (each product and sum rounded on its own: the build turns off FMA contraction). */
static inline void euler_quat(double t0, double t1, double t2, double half, const int axis[3],
                              const int sign[3], double *q, Py_ssize_t step) {
    double h0 = t0 * half, h1 = t1 * half, h2 = t2 * half;
    double c0 = cos(h0), s0 = sin(h0), c1 = cos(h1), s1 = sin(h1), c2 = cos(h2), s2 = sin(h2);
    double w = c0 * c1, a = s0 * c1, b = c0 * s1, d = s0 * s1;
    double wc = w * c2, ds = d * s2, ac = a * c2, bs = b * s2, bc = b * c2, as = a * s2;
    double ws = w * s2, dc = d * c2;
    q[0] = sign[0] > 0 ? wc + ds : wc - ds;
    q[step * (1 + axis[0])] = sign[1] > 0 ? ac + bs : ac - bs;
    q[step * (1 + axis[1])] = sign[2] > 0 ? bc + as : bc - as;
    q[step * (1 + axis[2])] = sign[0] > 0 ? ws - dc : ws + dc;
}

/* euler_quats(values, n_channels, cols, order, half, out): out[f, g] = the quaternion of the
 * angles values[f, cols[3g : 3g + 3]] * half in `order` ("ZXY": R = R_Z R_X R_Y). */
static PyObject *euler_quats(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer vb, cb, ob;
    Py_ssize_t n_channels;
    const char *order;
    double half;
    PyObject *out_obj;
    if (!PyArg_ParseTuple(args, "y*ny*sdO", &vb, &n_channels, &cb, &order, &half, &out_obj))
        return NULL;
    int got_out = PyObject_GetBuffer(out_obj, &ob, PyBUF_RECORDS) == 0;
    const char *problem = NULL;
    int axis[3] = {-1, -1, -1};
    if (strlen(order) == 3) {
        for (int k = 0; k < 3; k++) {
            const char *at = strchr("XYZ", order[k]);
            axis[k] = at ? (int)(at - "XYZ") : -1;
        }
    }
    Py_ssize_t n_cols = cb.len / (Py_ssize_t)sizeof(int64_t), n_joints = n_cols / 3;
    Py_ssize_t n_frames = n_channels > 0 ? vb.len / (Py_ssize_t)sizeof(double) / n_channels : 0;
    if (!got_out) {
        /* PyObject_GetBuffer has set the error */
    } else if (axis[0] < 0 || axis[1] < 0 || axis[2] < 0 || axis[0] == axis[1] ||
               axis[1] == axis[2] || axis[0] == axis[2]) {
        problem = "euler_quats: order must be three distinct axes of XYZ";
    } else if (n_channels <= 0 || vb.len != n_frames * n_channels * (Py_ssize_t)sizeof(double) ||
               cb.len != n_cols * (Py_ssize_t)sizeof(int64_t) || n_cols % 3 != 0) {
        problem = "euler_quats: values must be float64 rows of n_channels, cols int64 triples";
    } else if (ob.ndim != 3 || ob.itemsize != sizeof(double) || ob.format == NULL ||
               strcmp(ob.format, "d") != 0 || ob.shape[0] != n_frames ||
               ob.shape[1] != n_joints || ob.shape[2] != 4 || ob.strides[0] % 8 ||
               ob.strides[1] % 8 || ob.strides[2] % 8) {
        problem = "euler_quats: out must be a float64 (frames, joints, 4) array";
    } else {
        const int64_t *cols = (const int64_t *)cb.buf;
        for (Py_ssize_t k = 0; k < n_cols; k++) {
            if (cols[k] < 0 || cols[k] >= n_channels) problem = "euler_quats: column out of range";
        }
    }
    if (got_out && problem == NULL) {
        int sign[3] = {-cyclic(axis[0], axis[1]), cyclic(axis[1], axis[2]),
                       cyclic(axis[0], axis[2])};
        const double *v = (const double *)vb.buf;
        const int64_t *cols = (const int64_t *)cb.buf;
        Py_ssize_t fs = ob.strides[0] / 8, js = ob.strides[1] / 8, ks = ob.strides[2] / 8;
        double *q = (double *)ob.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t f = 0; f < n_frames; f++) {
            const double *row = v + f * n_channels;
            for (Py_ssize_t g = 0; g < n_joints; g++) {
                euler_quat(row[cols[3 * g]], row[cols[3 * g + 1]], row[cols[3 * g + 2]], half,
                           axis, sign, q + f * fs + g * js, ks);
            }
        }
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&vb);
    PyBuffer_Release(&cb);
    if (got_out) PyBuffer_Release(&ob);
    if (problem) PyErr_SetString(PyExc_ValueError, problem);
    if (problem || !got_out) return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"parse_rows", parse_rows, METH_VARARGS,
     "parse_rows(data, start, out, n_channels) -> bool: the MOTION rows of data[start:] into "
     "the float64 buffer out, True when they are exactly its rows of n_channels finite "
     "numbers."},
    {"euler_quats", euler_quats, METH_VARARGS,
     "euler_quats(values, n_channels, cols, order, half, out): out[f, g] = the quaternion of "
     "the Euler angles values[f, cols[3g:3g+3]] * half in order (e.g. 'ZXY')."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native", "mocap.bvh's compiled kernels.", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&module); }
