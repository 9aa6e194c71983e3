/*
 * Compiled training step of SB3's VecNormalize (vec_normalize.WalkerVecNormalize).
 *
 * One call does what VecNormalize.step_wait does to a step's arrays when it is training
 * and normalises observations and rewards: RunningMeanStd.update of the observation
 * statistics, normalize_obs, the discounted returns and RunningMeanStd.update of their
 * statistics, normalize_reward and the reset of the finished envs' returns.  Every
 * expression keeps the operation order of SB3's Python (and of the NumPy reductions it
 * calls), so the results are SB3's bit for bit (tests/test_vec_normalize.py runs both side
 * by side):
 *
 * - np.mean / np.var over axis 0 of the (n, d) observations add the rows in order, from 0.0
 *   (NumPy's identity); over the (n,) returns, NumPy's pairwise summation (pairwise_sum);
 * - the statistics' moments combine as RunningMeanStd.update_from_moments writes them;
 * - np.clip is minimum(maximum(x, low), high), NaN passing through;
 * - float32 rewards are widened to double before any arithmetic (NumPy >= 2's promotion of
 *   a float32 array with a float64 scalar; the Python side uses this only on NumPy >= 2).
 *
 * Built without fused multiply-add (pyproject.toml), which would change the roundings.
 * The caller allocates every output; nothing is written unless every argument checks out.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define PW_BLOCKSIZE 128 /* NumPy's pairwise summation block */

/* NumPy's pairwise_sum of n doubles a[0], a[stride], ... (loops_utils.h.src). */
static double pairwise_sum(const double *a, Py_ssize_t n, Py_ssize_t stride) {
    if (n < 8) {
        double res = -0.0;
        for (Py_ssize_t i = 0; i < n; i++) res += a[i * stride];
        return res;
    }
    if (n <= PW_BLOCKSIZE) {
        double r[8];
        Py_ssize_t i;
        for (int k = 0; k < 8; k++) r[k] = a[k * stride];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int k = 0; k < 8; k++) r[k] += a[(i + k) * stride];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i * stride];
        return res;
    }
    Py_ssize_t n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2, stride) + pairwise_sum(a + n2 * stride, n - n2, stride);
}

/* np.clip(x, -clip, clip) for one double. */
static double clip(double x, double limit) {
    double low = -limit;
    x = isnan(x) ? x : (x > low ? x : low);
    return isnan(x) ? x : (x < limit ? x : limit);
}

/* RunningMeanStd.update_from_moments for one coordinate; count is the old count. */
static void combine(double *mean, double *var, double count, double batch_mean,
                    double batch_var, double batch_count) {
    double delta = batch_mean - *mean;
    double tot_count = count + batch_count;
    double new_mean = *mean + delta * batch_count / tot_count;
    double m_a = *var * count;
    double m_b = batch_var * batch_count;
    double m_2 = m_a + m_b + delta * delta * count * batch_count / (count + batch_count);
    *mean = new_mean;
    *var = m_2 / (count + batch_count);
}

typedef struct {
    Py_buffer view;
    int held;
} buffer;

static void release(buffer *b, int count) {
    for (int i = 0; i < count; i++)
        if (b[i].held) PyBuffer_Release(&b[i].view);
}

/* Gets a C-contiguous buffer of `ndim` dimensions whose format is one of the characters of
 * `format` ("d", "f", "?"; native byte order); `writable` for outputs.  Sets a Python error
 * and returns 0 if it is not. */
static int get(PyObject *object, buffer *b, const char *name, const char *format, int ndim,
               int writable) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(object, &b->view, flags) != 0) return 0;
    b->held = 1;
    const char *f = b->view.format;
    if (f[0] == '=' || f[0] == '@') f++;
    int ok = b->view.ndim == ndim && f[0] != '\0' && f[1] == '\0' && strchr(format, f[0]);
    if (!ok) {
        PyErr_Format(PyExc_TypeError,
                     "%s must be a %d-dimensional C-contiguous array of format %s, got "
                     "format %s with %d dimension(s)",
                     name, ndim, format, b->view.format, b->view.ndim);
        return 0;
    }
    return 1;
}

enum {
    A_OBS, A_REWARDS, A_DONES, A_RETURNS, A_OBS_MEAN, A_OBS_VAR, /* inputs */
    A_OUT_OBS, A_OUT_REWARDS, A_OUT_RETURNS, A_OUT_OBS_MEAN, A_OUT_OBS_VAR, /* outputs */
    A_BUFFERS,
    /* doubles */
    A_OBS_COUNT = A_BUFFERS, A_RET_MEAN, A_RET_VAR, A_RET_COUNT, A_GAMMA, A_EPSILON,
    A_CLIP_OBS, A_CLIP_REWARD,
    A_COUNT
};

static const char *const ARGUMENT_NAMES[A_COUNT] = {
    "obs", "rewards", "dones", "returns", "obs_mean", "obs_var",
    "out_obs", "out_rewards", "out_returns", "out_obs_mean", "out_obs_var",
    "obs_count", "ret_mean", "ret_var", "ret_count", "gamma", "epsilon", "clip_obs",
    "clip_reward"};

PyDoc_STRVAR(step_doc,
             "step(obs, rewards, dones, returns, obs_mean, obs_var, out_obs, out_rewards,\n"
             "     out_returns, out_obs_mean, out_obs_var, obs_count, ret_mean, ret_var,\n"
             "     ret_count, gamma, epsilon, clip_obs, clip_reward)\n"
             "--\n\n"
             "VecNormalize.step_wait's arithmetic on one step (see the module's file).\n"
             "obs (n, d) float64, rewards (n,) float32 or float64, dones (n,) bool, returns\n"
             "(n,) and obs_mean, obs_var (d,) float64 are read; out_obs (n, d) float32,\n"
             "out_rewards (n,) float32, out_returns (n,), out_obs_mean, out_obs_var (d,)\n"
             "float64 are written.  Returns (obs_count, ret_mean, ret_var, ret_count).");

static PyObject *step(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    (void)module;
    if (nargs != A_COUNT) {
        PyErr_Format(PyExc_TypeError, "step takes %d arguments, got %zd", A_COUNT, nargs);
        return NULL;
    }
    static const char *const formats[A_BUFFERS] = {"d", "fd", "?", "d", "d", "d",
                                                   "f", "f", "d", "d", "d"};
    static const int ndims[A_BUFFERS] = {2, 1, 1, 1, 1, 1, 2, 1, 1, 1, 1};
    buffer b[A_BUFFERS];
    memset(b, 0, sizeof b);
    double scalar[A_COUNT - A_BUFFERS];
    for (int i = 0; i < A_BUFFERS; i++) {
        if (!get(args[i], &b[i], ARGUMENT_NAMES[i], formats[i], ndims[i], i >= A_OUT_OBS)) {
            release(b, A_BUFFERS);
            return NULL;
        }
    }
    for (int i = A_BUFFERS; i < A_COUNT; i++) {
        scalar[i - A_BUFFERS] = PyFloat_AsDouble(args[i]);
        if (scalar[i - A_BUFFERS] == -1.0 && PyErr_Occurred()) {
            release(b, A_BUFFERS);
            return NULL;
        }
    }
    Py_ssize_t n = b[A_OBS].view.shape[0], d = b[A_OBS].view.shape[1];
    int shapes_ok = n > 0 && b[A_OUT_OBS].view.shape[0] == n && b[A_OUT_OBS].view.shape[1] == d;
    for (int i = A_REWARDS; i <= A_RETURNS; i++) shapes_ok &= b[i].view.shape[0] == n;
    for (int i = A_OUT_REWARDS; i <= A_OUT_RETURNS; i++) shapes_ok &= b[i].view.shape[0] == n;
    shapes_ok &= b[A_OBS_MEAN].view.shape[0] == d && b[A_OBS_VAR].view.shape[0] == d;
    shapes_ok &= b[A_OUT_OBS_MEAN].view.shape[0] == d && b[A_OUT_OBS_VAR].view.shape[0] == d;
    if (!shapes_ok) {
        PyErr_Format(PyExc_ValueError,
                     "step: shapes disagree with obs (%zd, %zd): the per-env arrays need %zd "
                     "rows (at least one), the statistics %zd values",
                     n, d, n, d);
        release(b, A_BUFFERS);
        return NULL;
    }
    const double *obs = b[A_OBS].view.buf, *returns = b[A_RETURNS].view.buf;
    const char *dones = b[A_DONES].view.buf;
    float *out_obs = b[A_OUT_OBS].view.buf, *out_rewards = b[A_OUT_REWARDS].view.buf;
    double *out_returns = b[A_OUT_RETURNS].view.buf;
    double *mean = b[A_OUT_OBS_MEAN].view.buf, *var = b[A_OUT_OBS_VAR].view.buf;
    int float_rewards = b[A_REWARDS].view.itemsize == sizeof(float);
    double obs_count = scalar[A_OBS_COUNT - A_BUFFERS];
    double ret_mean = scalar[A_RET_MEAN - A_BUFFERS], ret_var = scalar[A_RET_VAR - A_BUFFERS];
    double ret_count = scalar[A_RET_COUNT - A_BUFFERS], gamma = scalar[A_GAMMA - A_BUFFERS];
    double epsilon = scalar[A_EPSILON - A_BUFFERS];
    double clip_obs = scalar[A_CLIP_OBS - A_BUFFERS];
    double clip_reward = scalar[A_CLIP_REWARD - A_BUFFERS];
    double rows = (double)n;

    double on_stack[256]; /* squared deviations of the pairwise sums */
    double *squared = n <= 256 ? on_stack : PyMem_Malloc((size_t)n * sizeof(double));
    if (squared == NULL) {
        release(b, A_BUFFERS);
        return PyErr_NoMemory();
    }

    /* obs_rms.update(obs), then normalize_obs(obs) with the updated statistics.  NumPy sums
     * a column of an (n, 1) array pairwise (it drops the length-1 axis), of (n, d > 1) row
     * by row. */
    memmove(mean, b[A_OBS_MEAN].view.buf, (size_t)d * sizeof(double));
    memmove(var, b[A_OBS_VAR].view.buf, (size_t)d * sizeof(double));
    for (Py_ssize_t j = 0; j < d; j++) {
        double sum = 0.0, squares = 0.0;
        if (d == 1) {
            sum += pairwise_sum(obs, n, 1);
        } else {
            for (Py_ssize_t i = 0; i < n; i++) sum += obs[i * d + j];
        }
        double batch_mean = sum / rows;
        for (Py_ssize_t i = 0; i < n; i++) {
            double x = obs[i * d + j] - batch_mean;
            squared[i] = x * x;
        }
        if (d == 1) {
            squares += pairwise_sum(squared, n, 1);
        } else {
            for (Py_ssize_t i = 0; i < n; i++) squares += squared[i];
        }
        combine(&mean[j], &var[j], obs_count, batch_mean, squares / rows, rows);
    }
    obs_count = rows + obs_count;
    for (Py_ssize_t j = 0; j < d; j++) {
        double std = sqrt(var[j] + epsilon);
        for (Py_ssize_t i = 0; i < n; i++)
            out_obs[i * d + j] = (float)clip((obs[i * d + j] - mean[j]) / std, clip_obs);
    }

    /* _update_reward(rewards): returns = returns * gamma + rewards; ret_rms.update(returns). */
    for (Py_ssize_t i = 0; i < n; i++) {
        double reward = float_rewards ? (double)((const float *)b[A_REWARDS].view.buf)[i]
                                      : ((const double *)b[A_REWARDS].view.buf)[i];
        out_returns[i] = returns[i] * gamma + reward;
    }
    double batch_mean = (0.0 + pairwise_sum(out_returns, n, 1)) / rows;
    for (Py_ssize_t i = 0; i < n; i++) {
        double x = out_returns[i] - batch_mean;
        squared[i] = x * x;
    }
    double batch_var = (0.0 + pairwise_sum(squared, n, 1)) / rows;
    if (squared != on_stack) PyMem_Free(squared);
    combine(&ret_mean, &ret_var, ret_count, batch_mean, batch_var, rows);
    ret_count = rows + ret_count;

    /* normalize_reward(rewards) with the updated statistics; returns[dones] = 0. */
    double ret_std = sqrt(ret_var + epsilon);
    for (Py_ssize_t i = 0; i < n; i++) {
        double reward = float_rewards ? (double)((const float *)b[A_REWARDS].view.buf)[i]
                                      : ((const double *)b[A_REWARDS].view.buf)[i];
        out_rewards[i] = (float)clip(reward / ret_std, clip_reward);
        if (dones[i]) out_returns[i] = 0.0;
    }
    release(b, A_BUFFERS);
    return Py_BuildValue("(dddd)", obs_count, ret_mean, ret_var, ret_count);
}

static PyMethodDef methods[] = {
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL, step_doc},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef vec_normalize_module = {
    PyModuleDef_HEAD_INIT, "_vec_normalize",
    "Compiled VecNormalize training step; used through "
    "tendon_walker_env.runs.vec_normalize.",
    -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__vec_normalize(void) { return PyModule_Create(&vec_normalize_module); }
