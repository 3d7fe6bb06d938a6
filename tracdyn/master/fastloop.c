/* fastloop.c -- compiled stepping loop of the tracdyn co-simulation master.
 *
 * Portable C99: the standard headers and the FMI 2.0 headers. Built at first
 * use by fastloop.py (cc -O2 -shared -fPIC -std=c99 -I tracdyn/runtime/fmi2)
 * and loaded with ctypes. It calls the FMI 2.0 Co-Simulation functions of
 * FMUs that FMPy has already loaded and instantiated, through the raw
 * function pointers (FMPy's wrappers, which raise on a status worse than
 * fmi2Warning, are bypassed: this file reports the status instead).
 *
 * Data model
 *   signals[]    one double array shared by all slaves. Every connected
 *                output writes one slot, every input reads one slot; a slot
 *                that no output writes is an external input the caller fills
 *                (directly, or per step from an ext_values table).
 *   TdmSlave     one FMU instance: component, function pointers, real inputs
 *                (in_vr[], in_slot[]), real outputs (out_vr[], out_slot[]),
 *                recorded Real variables (rec_vr[]), and a pointer to the
 *                caller-owned fmi2FMUstate handle used by tdm_save_states.
 *   TdmSystem    the slaves, the signals, and work buffers. Every array is
 *                allocated and owned by the caller (Python/numpy); this file
 *                allocates nothing.
 *
 * Every function returns a TDM_* kind (TDM_OK = 0) and fills *problem with
 * the first problem found; it stops there.
 */
#include <stddef.h>
#include <stdint.h>
#include <float.h>

/* FMI 2.0 types and function types, from the standard's headers shipped in
 * tracdyn/runtime/fmi2 (the include path comes from tracdyn.toolchain). Only
 * the types: this file calls the functions of other libraries through
 * pointers and exports none of them. */
#include "fmi2FunctionTypes.h"

/* ------------------------------------------------------------------------- */
/* Interface (mirrored by the ctypes Structures in fastloop.py)              */

#define TDM_ABI_VERSION 2

/* algorithms */
#define TDM_JACOBI       0
#define TDM_GAUSS_SEIDEL 1

/* tdm_run flags */
#define TDM_REFRESH        1   /* read every output into signals before step 1 */
#define TDM_RECORD_INITIAL 2   /* append a row at the start time first          */

/* problem kinds (return values) */
#define TDM_OK          0
#define TDM_STATUS      1   /* an FMI call returned a status worse than fmi2Warning */
#define TDM_OUTPUT      2   /* an output value is not finite or exceeds max_abs     */
#define TDM_RECORD      3   /* a recorded value is not finite or exceeds max_abs    */
#define TDM_BUFFER_FULL 4   /* the record buffer has no room for the next row       */
#define TDM_UNSUPPORTED 5   /* a needed function pointer is NULL                    */
#define TDM_ARGUMENT    6   /* bad argument (h, decimation, no saved state, ...)    */

/* functions named in a problem */
#define TDM_FN_NONE                        0
#define TDM_FN_SET_REAL                    1
#define TDM_FN_GET_REAL                    2
#define TDM_FN_DO_STEP                     3
#define TDM_FN_SET_REAL_INPUT_DERIVATIVES  4
#define TDM_FN_GET_FMU_STATE               5
#define TDM_FN_SET_FMU_STATE               6

typedef struct TdmSlave {
    fmi2Component component;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2SetRealInputDerivativesTYPE *set_real_input_derivatives;  /* may be NULL */
    fmi2GetFMUstateTYPE *get_fmu_state;                            /* may be NULL */
    fmi2SetFMUstateTYPE *set_fmu_state;                            /* may be NULL */
    int64_t interpolate;          /* eval_step: nonzero = pass input derivatives */
    size_t n_in;
    const fmi2ValueReference *in_vr;
    const int64_t *in_slot;
    size_t n_out;
    const fmi2ValueReference *out_vr;
    const int64_t *out_slot;
    size_t n_rec;
    const fmi2ValueReference *rec_vr;
    fmi2FMUstate *state;          /* one caller-owned handle (NULL until saved) */
} TdmSlave;

typedef struct TdmSystem {
    size_t n_slaves;
    const TdmSlave *slaves;
    const int64_t *order;         /* Gauss-Seidel order: n_slaves slave indices */
    double *signals;
    size_t n_signals;
    double *scratch;              /* >= max over slaves of n_in and n_out        */
    const fmi2Integer *ones;      /* >= max n_in entries, all 1 (derivative order) */
    size_t rec_width;             /* 1 + sum of n_rec                            */
} TdmSystem;

typedef struct TdmProblem {
    int64_t kind;                 /* TDM_*                                       */
    int64_t slave;                /* slave index, -1 if none                     */
    int64_t function;             /* TDM_FN_*                                    */
    int64_t status;               /* fmi2Status returned (TDM_STATUS)            */
    int64_t entry;                /* index in out_vr / rec_vr, -1 if none        */
    int64_t step;                 /* global index k of the step concerned        */
    double time;                  /* time the call / value refers to             */
    double value;                 /* offending value (TDM_OUTPUT, TDM_RECORD)    */
} TdmProblem;

/* Arguments of tdm_run (one struct: cheaper to pass from ctypes than
 * sixteen arguments). rec_rows is in/out, steps_done out. */
typedef struct TdmRunArgs {
    int64_t algorithm;            /* TDM_JACOBI or TDM_GAUSS_SEIDEL              */
    double t0;
    double h;
    int64_t k0;                   /* first global step index                    */
    int64_t n_steps;
    int64_t n_ext;
    const int64_t *ext_slot;      /* n_ext slots                                 */
    const double *ext_values;     /* n_steps x n_ext, row-major                  */
    int64_t decimation;
    double *rec;                  /* rec_capacity x rec_width, row-major         */
    int64_t rec_capacity;
    int64_t rec_rows;             /* in: first free row; out: rows in use        */
    double max_abs;
    int64_t flags;                /* TDM_REFRESH | TDM_RECORD_INITIAL            */
    int64_t steps_done;           /* out                                         */
} TdmRunArgs;

/* Arguments of tdm_eval_step. */
typedef struct TdmEvalArgs {
    double t;
    double h;
    const double *u0;             /* sum n_in values                             */
    const double *u1;             /* sum n_in values                             */
    double *y;                    /* sum n_out values (out)                      */
    double max_abs;
    int64_t step;                 /* only labels a problem                       */
} TdmEvalArgs;

/* ------------------------------------------------------------------------- */

#if defined(_WIN32)
#define TDM_API __declspec(dllexport)
#else
#define TDM_API
#endif

TDM_API int64_t tdm_abi_version(void) { return TDM_ABI_VERSION; }
TDM_API int64_t tdm_sizeof_slave(void) { return (int64_t)sizeof(TdmSlave); }
TDM_API int64_t tdm_sizeof_system(void) { return (int64_t)sizeof(TdmSystem); }
TDM_API int64_t tdm_sizeof_problem(void) { return (int64_t)sizeof(TdmProblem); }
TDM_API int64_t tdm_sizeof_run_args(void) { return (int64_t)sizeof(TdmRunArgs); }
TDM_API int64_t tdm_sizeof_eval_args(void) { return (int64_t)sizeof(TdmEvalArgs); }

static int64_t set_problem(TdmProblem *p, int64_t kind, int64_t slave, int64_t function,
                           int64_t status, int64_t entry, int64_t step, double time,
                           double value)
{
    p->kind = kind;
    p->slave = slave;
    p->function = function;
    p->status = status;
    p->entry = entry;
    p->step = step;
    p->time = time;
    p->value = value;
    return kind;
}

static void clear_problem(TdmProblem *p)
{
    set_problem(p, TDM_OK, -1, TDM_FN_NONE, 0, -1, -1, 0.0, 0.0);
}

/* A status worse than fmi2Warning (fmi2Discard included) is a problem. */
#define BAD(status) ((int)(status) > (int)fmi2Warning)

/* Finite and |v| <= lim, in one test that is false for NaN. */
#define IN_BOUND(v, lim) ((v) <= (lim) && (v) >= -(lim))

/* Gather the inputs of slave s from the signals and set them. */
static int64_t set_inputs(const TdmSystem *sys, int64_t i, double t, int64_t k,
                          TdmProblem *p)
{
    const TdmSlave *s = &sys->slaves[i];
    size_t j, n = s->n_in;
    fmi2Status st;
    if (n == 0) return TDM_OK;
    for (j = 0; j < n; j++) sys->scratch[j] = sys->signals[s->in_slot[j]];
    st = s->set_real(s->component, s->in_vr, n, sys->scratch);
    if (BAD(st)) return set_problem(p, TDM_STATUS, i, TDM_FN_SET_REAL, st, -1, k, t, 0.0);
    return TDM_OK;
}

static int64_t do_step(const TdmSystem *sys, int64_t i, double t, double h, int64_t k,
                       TdmProblem *p)
{
    const TdmSlave *s = &sys->slaves[i];
    fmi2Status st = s->do_step(s->component, t, h, fmi2False);
    if (BAD(st)) return set_problem(p, TDM_STATUS, i, TDM_FN_DO_STEP, st, -1, k, t, 0.0);
    return TDM_OK;
}

/* Get the outputs of slave s, check them, scatter them to the signals.
 * t is the time the outputs refer to. */
static int64_t write_outputs(const TdmSystem *sys, int64_t i, double t, int64_t k,
                             double lim, TdmProblem *p)
{
    const TdmSlave *s = &sys->slaves[i];
    size_t j, n = s->n_out;
    double *buf = sys->scratch;
    fmi2Status st;
    if (n == 0) return TDM_OK;
    st = s->get_real(s->component, s->out_vr, n, buf);
    if (BAD(st)) return set_problem(p, TDM_STATUS, i, TDM_FN_GET_REAL, st, -1, k, t, 0.0);
    for (j = 0; j < n; j++) {
        double v = buf[j];
        sys->signals[s->out_slot[j]] = v;
        if (!IN_BOUND(v, lim))
            return set_problem(p, TDM_OUTPUT, i, TDM_FN_GET_REAL, st, (int64_t)j, k, t, v);
    }
    return TDM_OK;
}

/* Fill one record row: time, then every slave's recorded variables. */
static int64_t record_row(const TdmSystem *sys, double *row, double t, int64_t k,
                          double lim, TdmProblem *p)
{
    size_t i, j;
    double *dst = row + 1;
    row[0] = t;
    for (i = 0; i < sys->n_slaves; i++) {
        const TdmSlave *s = &sys->slaves[i];
        size_t n = s->n_rec;
        fmi2Status st;
        if (n == 0) continue;
        st = s->get_real(s->component, s->rec_vr, n, dst);
        if (BAD(st))
            return set_problem(p, TDM_STATUS, (int64_t)i, TDM_FN_GET_REAL, st, -1, k, t, 0.0);
        for (j = 0; j < n; j++)
            if (!IN_BOUND(dst[j], lim))
                return set_problem(p, TDM_RECORD, (int64_t)i, TDM_FN_GET_REAL, st,
                                   (int64_t)j, k, t, dst[j]);
        dst += n;
    }
    return TDM_OK;
}

/* ------------------------------------------------------------------------- */
/* tdm_run                                                                   */

/* Run steps k = k0 .. k0+n_steps-1 of size h; step k goes from
 * t0 + k*h to t0 + (k+1)*h (the time is computed from k, not accumulated).
 *
 *   algorithm   TDM_JACOBI: every slave sets its inputs from the signals at t,
 *               then every slave steps, then every slave writes its outputs
 *               (slave index order). TDM_GAUSS_SEIDEL: for each slave in
 *               sys->order: set inputs from the current signals, step, write
 *               outputs at once.
 *   n_ext, ext_slot[], ext_values[]   before the inputs of local step
 *               m = k - k0 are set, signals[ext_slot[j]] = ext_values[m*n_ext + j].
 *   decimation  a row is appended after step k when (k+1) % decimation == 0.
 *   rec, rec_capacity, rec_rows   row-major buffer of rec_capacity rows of
 *               sys->rec_width; rows are appended from row rec_rows on, and
 *               rec_rows is updated. A step that would need a row when the
 *               buffer is full is not done (TDM_BUFFER_FULL): the run can be
 *               resumed with k0 = k0 + steps_done.
 *   max_abs     bound on |value| of every written signal and recorded value
 *               (<= 0: only finiteness is checked).
 *   flags       TDM_REFRESH: read every slave's outputs into the signals
 *               (checked) before the first step. TDM_RECORD_INITIAL: append a
 *               row at t0 + k0*h before the first step.
 *   steps_done  number of steps completed without a problem. A step with a
 *               problem is not counted and appends no row.
 */
TDM_API int64_t tdm_run(const TdmSystem *sys, TdmRunArgs *a, TdmProblem *problem)
{
    const size_t ns = sys->n_slaves;
    const size_t width = sys->rec_width;
    const double lim = a->max_abs > 0.0 ? a->max_abs : DBL_MAX;
    const double t0 = a->t0, h = a->h;
    const int64_t k0 = a->k0, n_steps = a->n_steps, decimation = a->decimation;
    const int64_t capacity = a->rec_capacity;
    const size_t n_ext = a->n_ext > 0 ? (size_t)a->n_ext : 0;
    double *const rec = a->rec;
    int64_t rows = a->rec_rows;
    int64_t m, r;
    size_t i, j;

    clear_problem(problem);
    a->steps_done = 0;
    if (!(h > 0.0) || decimation < 1 || n_steps < 0 || rows < 0
        || (a->algorithm != TDM_JACOBI && a->algorithm != TDM_GAUSS_SEIDEL))
        return set_problem(problem, TDM_ARGUMENT, -1, TDM_FN_NONE, 0, -1, k0, t0, 0.0);

    if (a->flags & TDM_REFRESH) {
        double t = t0 + (double)k0 * h;
        for (i = 0; i < ns; i++)
            if ((r = write_outputs(sys, (int64_t)i, t, k0, lim, problem)) != TDM_OK)
                return r;
    }
    if (a->flags & TDM_RECORD_INITIAL) {
        double t = t0 + (double)k0 * h;
        if (rows >= capacity)
            return set_problem(problem, TDM_BUFFER_FULL, -1, TDM_FN_NONE, 0, -1, k0, t, 0.0);
        if ((r = record_row(sys, rec + (size_t)rows * width, t, k0, lim, problem)) != TDM_OK)
            return r;
        a->rec_rows = ++rows;
    }

    for (m = 0; m < n_steps; m++) {
        const int64_t k = k0 + m;
        const double t = t0 + (double)k * h;
        const double t1 = t0 + (double)(k + 1) * h;
        const int recording = ((k + 1) % decimation) == 0;

        if (recording && rows >= capacity)
            return set_problem(problem, TDM_BUFFER_FULL, -1, TDM_FN_NONE, 0, -1, k, t, 0.0);
        if (n_ext > 0) {
            const double *ev = a->ext_values + (size_t)m * n_ext;
            for (j = 0; j < n_ext; j++) sys->signals[a->ext_slot[j]] = ev[j];
        }
        if (a->algorithm == TDM_GAUSS_SEIDEL) {
            for (i = 0; i < ns; i++) {
                const int64_t s = sys->order[i];
                if ((r = set_inputs(sys, s, t, k, problem)) != TDM_OK) return r;
                if ((r = do_step(sys, s, t, h, k, problem)) != TDM_OK) return r;
                if ((r = write_outputs(sys, s, t1, k, lim, problem)) != TDM_OK) return r;
            }
        } else {
            for (i = 0; i < ns; i++)
                if ((r = set_inputs(sys, (int64_t)i, t, k, problem)) != TDM_OK) return r;
            for (i = 0; i < ns; i++)
                if ((r = do_step(sys, (int64_t)i, t, h, k, problem)) != TDM_OK) return r;
            for (i = 0; i < ns; i++)
                if ((r = write_outputs(sys, (int64_t)i, t1, k, lim, problem)) != TDM_OK)
                    return r;
        }
        if (recording) {
            if ((r = record_row(sys, rec + (size_t)rows * width, t1, k, lim, problem))
                != TDM_OK)
                return r;
            a->rec_rows = ++rows;
        }
        a->steps_done = m + 1;
    }
    return TDM_OK;
}

/* ------------------------------------------------------------------------- */
/* FMU states and candidate steps (implicit / iterative coupling)            */

/* Save every slave's FMU state into *slave.state (a NULL handle is created by
 * the FMU, a non-NULL one is overwritten). */
TDM_API int64_t tdm_save_states(const TdmSystem *sys, TdmProblem *problem)
{
    size_t i;
    clear_problem(problem);
    for (i = 0; i < sys->n_slaves; i++) {
        const TdmSlave *s = &sys->slaves[i];
        fmi2Status st;
        if (s->get_fmu_state == NULL || s->state == NULL)
            return set_problem(problem, TDM_UNSUPPORTED, (int64_t)i, TDM_FN_GET_FMU_STATE,
                               0, -1, -1, 0.0, 0.0);
        st = s->get_fmu_state(s->component, s->state);
        if (BAD(st))
            return set_problem(problem, TDM_STATUS, (int64_t)i, TDM_FN_GET_FMU_STATE, st,
                               -1, -1, 0.0, 0.0);
    }
    return TDM_OK;
}

static int64_t restore(const TdmSystem *sys, size_t i, int64_t step, double t,
                       TdmProblem *problem)
{
    const TdmSlave *s = &sys->slaves[i];
    fmi2Status st;
    if (s->set_fmu_state == NULL)
        return set_problem(problem, TDM_UNSUPPORTED, (int64_t)i, TDM_FN_SET_FMU_STATE, 0,
                           -1, step, t, 0.0);
    if (s->state == NULL || *s->state == NULL)   /* nothing saved yet */
        return set_problem(problem, TDM_ARGUMENT, (int64_t)i, TDM_FN_SET_FMU_STATE, 0,
                           -1, step, t, 0.0);
    st = s->set_fmu_state(s->component, *s->state);
    if (BAD(st))
        return set_problem(problem, TDM_STATUS, (int64_t)i, TDM_FN_SET_FMU_STATE, st, -1,
                           step, t, 0.0);
    return TDM_OK;
}

/* Restore every slave's saved FMU state. */
TDM_API int64_t tdm_restore_states(const TdmSystem *sys, TdmProblem *problem)
{
    size_t i;
    int64_t r;
    clear_problem(problem);
    for (i = 0; i < sys->n_slaves; i++)
        if ((r = restore(sys, i, -1, 0.0, problem)) != TDM_OK) return r;
    return TDM_OK;
}

/* One candidate step from t to t+h for every slave (slave index order):
 * restore the saved state; then, for a slave with interpolate != 0 and an
 * fmi2SetRealInputDerivatives: set inputs u0 and input derivatives
 * (u1-u0)/h of order 1; for any other slave: set inputs u1. Step, get the
 * outputs into y and check them (|v| <= max_abs, finite). u0, u1, y are
 * concatenated over slaves in slave order, inputs in in_vr order, outputs in
 * out_vr order. The signals are not touched. */
TDM_API int64_t tdm_eval_step(const TdmSystem *sys, const TdmEvalArgs *a,
                              TdmProblem *problem)
{
    const double t = a->t, h = a->h, t1 = a->t + a->h;
    const double lim = a->max_abs > 0.0 ? a->max_abs : DBL_MAX;
    const double *const u0 = a->u0, *const u1 = a->u1;
    double *const y = a->y;
    const int64_t step = a->step;
    size_t i, j, iu = 0, iy = 0;
    int64_t r;

    clear_problem(problem);
    if (!(h > 0.0))
        return set_problem(problem, TDM_ARGUMENT, -1, TDM_FN_NONE, 0, -1, step, t, 0.0);
    for (i = 0; i < sys->n_slaves; i++) {
        const TdmSlave *s = &sys->slaves[i];
        const size_t n_in = s->n_in, n_out = s->n_out;
        fmi2Status st;
        if ((r = restore(sys, i, step, t, problem)) != TDM_OK) return r;
        if (n_in > 0) {
            if (s->interpolate && s->set_real_input_derivatives != NULL) {
                st = s->set_real(s->component, s->in_vr, n_in, u0 + iu);
                if (BAD(st))
                    return set_problem(problem, TDM_STATUS, (int64_t)i, TDM_FN_SET_REAL,
                                       st, -1, step, t, 0.0);
                for (j = 0; j < n_in; j++)
                    sys->scratch[j] = (u1[iu + j] - u0[iu + j]) / h;
                st = s->set_real_input_derivatives(s->component, s->in_vr, n_in, sys->ones,
                                                   sys->scratch);
                if (BAD(st))
                    return set_problem(problem, TDM_STATUS, (int64_t)i,
                                       TDM_FN_SET_REAL_INPUT_DERIVATIVES, st, -1, step, t,
                                       0.0);
            } else {
                st = s->set_real(s->component, s->in_vr, n_in, u1 + iu);
                if (BAD(st))
                    return set_problem(problem, TDM_STATUS, (int64_t)i, TDM_FN_SET_REAL,
                                       st, -1, step, t, 0.0);
            }
        }
        st = s->do_step(s->component, t, h, fmi2False);
        if (BAD(st))
            return set_problem(problem, TDM_STATUS, (int64_t)i, TDM_FN_DO_STEP, st, -1,
                               step, t, 0.0);
        if (n_out > 0) {
            st = s->get_real(s->component, s->out_vr, n_out, y + iy);
            if (BAD(st))
                return set_problem(problem, TDM_STATUS, (int64_t)i, TDM_FN_GET_REAL, st, -1,
                                   step, t1, 0.0);
            for (j = 0; j < n_out; j++)
                if (!IN_BOUND(y[iy + j], lim))
                    return set_problem(problem, TDM_OUTPUT, (int64_t)i, TDM_FN_GET_REAL, st,
                                       (int64_t)j, step, t1, y[iy + j]);
        }
        iu += n_in;
        iy += n_out;
    }
    return TDM_OK;
}
