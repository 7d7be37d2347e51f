/* The C interpreter of the master's step programs: many communication steps per call.
 *
 * railcart.cosim.engine.stretch builds, per recording mode (plain, recording), the program of one
 * step (railcart.cosim.engine.program.Program; railcart.cosim.engine.cstream passes its C ops as rc_op):
 * each op an FMI call through the FMU's own function pointer (components and arrays as
 * addresses; the status checked), a copy between arrays, a waiting condition, the row
 * written into the run's buffer or a doStep. Python's program.Interpreter runs the same
 * programs on the same grid. Between the programs the loop keeps run()'s time grid: t = k h,
 * the step (k+1) h - t (the stop time when within eps of it), the stop time, the first armed
 * time entry and the next time entry (a stop, checked at every step), rows at
 * k % every == 0. It returns to Python (reason in rc_stream.reason) before a step it
 * must not make (STOP), after the read of an exchange where a condition holds (HIT),
 * after a call that returned worse than fmi2Warning (FAIL: the op, its status, the
 * logger's count before it), when the row buffer is full (FULL, before the step
 * begins) or after max_steps steps (CHUNK: the progress bar, Ctrl-C). Python then does
 * what the general exchange does at that point, so messages, rows and logs are the same.
 *
 * Only IEEE + - * and comparisons on doubles, built with -ffp-contract=off: the same
 * numbers as Python's floats. No allocation, no global mutable state, no Python.
 *
 * Build: gcc -O2 -std=c99 -fPIC -shared -ffp-contract=off -fno-math-errno stream.c -lm
 * (railcart.cosim.engine.cstream, through railcart.physics.native).
 */

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define RC_API __attribute__((visibility("default")))

typedef int (*rc_io_fn)(void *component, const void *vr, size_t n, void *value);
typedef int (*rc_step_fn)(void *component, double t, double h, int no_prior_state);

#define FMI2_WARNING 1

/* the op and comparison codes, the reasons, rc_op and rc_stream: declared in railcart.cosim.engine.cstream */
#include "layout.h"

RC_API const char *rc_stream_layout(void) { return RC_STREAM_SIGNATURE; }

/* sizeof(rc_op), sizeof(rc_stream) */
RC_API void rc_stream_sizes(int64_t *out)
{
    out[0] = (int64_t)sizeof(rc_op);
    out[1] = (int64_t)sizeof(rc_stream);
}

/* the earliest time entry after t (Schedule.next_time: bisect_right(times, t + eps)) */
static double next_time(const rc_stream *s, double t)
{
    double after = t + s->eps;
    for (int64_t i = 0; i < s->n_times; i++)
        if (s->times[i] > after)
            return s->times[i];
    return INFINITY;
}

static int holds(int64_t cmp, double x, double value)
{
    switch (cmp) {
    case CMP_LE: return x <= value;
    case CMP_GE: return x >= value;
    case CMP_LT: return x < value;
    default: return x > value;
    }
}

static int64_t fail(rc_stream *s, int64_t op, int status, int64_t mark, int stepping)
{
    s->failed_op = op;
    s->status = status;
    s->log_mark = mark;
    s->stepping = stepping;
    return s->reason = FAIL;
}

/* Run from grid point s->k until a reason to return; the reason (also in s->reason). */
RC_API int64_t rc_stream_run(rc_stream *s)
{
    const double h = s->h, eps = s->eps, t_stop = s->t_end - s->eps, t_fire = s->due - s->eps;
    const int64_t every = s->every, n_cols = s->n_cols;
    double *state = s->state;
    int64_t k = s->k;
    s->steps = 0;
    s->recorded = 0;
    s->stepping = 0;
    for (;;) {
        s->k = k;
        const double t = (double)k * h;
        if (t >= t_stop || t >= t_fire)
            return s->reason = STOP;
        double t_next = (double)(k + 1) * h;
        if (t_next > s->t_end)
            t_next = s->t_end;
        if (s->nt <= t + eps)
            s->nt = next_time(s, t);
        if (s->nt < t_next - eps || fabs(t_next - (double)(k + 1) * h) > eps)
            return s->reason = STOP;
        if (s->steps >= s->max_steps)
            return s->reason = CHUNK;
        const double step = t_next - t;
        const int rec = k % every == 0;
        if (rec && s->rows >= s->capacity)
            return s->reason = FULL;
        s->rec = rec;
        const rc_op *prog = rec ? s->recording : s->plain;
        const int64_t n_ops = rec ? s->n_recording : s->n_plain;
        for (int64_t i = 0; i < n_ops; i++) {
            const rc_op *op = prog + i;
            switch (op->code) {
            case OP_CALL: {
                int64_t mark = *s->log_count;
                int status = ((rc_io_fn)op->fn)(op->comp, op->a, (size_t)op->arg, op->b);
                if (status > FMI2_WARNING)
                    return fail(s, i, status, mark, 0);
                break;
            }
            case OP_COPY:
                *(double *)op->a = *(const double *)op->b;
                break;
            case OP_COPY_INT:
                *(double *)op->a = (double)*(const int *)op->b;
                break;
            case OP_COND:
                if (holds(op->arg, op->a ? *(const double *)op->a : t, op->value))
                    return s->reason = HIT;
                break;
            case OP_ROW:
                state[0] = t;
                memcpy(s->data + s->rows * n_cols, state, (size_t)n_cols * sizeof(double));
                s->rows++;
                s->recorded++;
                break;
            case OP_STEP: {
                int64_t mark = *s->log_count;
                int status = ((rc_step_fn)op->fn)(op->comp, t, step, 1);
                if (status > FMI2_WARNING)
                    return fail(s, i, status, mark, 1);
                break;
            }
            default:
                break;
            }
        }
        s->steps++;
        k++;
    }
}
