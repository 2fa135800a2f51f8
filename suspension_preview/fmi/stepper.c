/* The master's step loop in C: the exchange, the row and every FMU's fmi2DoStep for a block of steps.
 *
 * The master (master.py) plans everything: which value references each fmi2GetReal reads into which
 * buffer, which values each fmi2SetReal copies into its buffer before it is called, the order of the
 * calls, the logged values and the order of the instances stepped. This file only makes those calls,
 * on the FMUs' own function pointers and components, into the master's buffers: step k (from
 * t_k = start_time + k h) is
 *
 *   the exchange (every call of the plan, in order; none at k = 0, whose exchange the master made in
 *   initialization mode), the row (the logged values, copied), then fmi2DoStep(t_k, h, fmi2True) of
 *   every instance in order,
 *
 * as the master's Python loop makes it. A status above fmi2Warning stops the block at that call: the
 * rows recorded before it are kept (a failing doStep's row is recorded, a failing exchange's is not),
 * and the call's index and status are returned. With marks, the clock (CLOCK_MONOTONIC, ns) is read
 * after the row and after each doStep, for the pacer's step latencies.
 */
#define _POSIX_C_SOURCE 200809L
#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef int (*get_real_function)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real_function)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_function)(void *, double, double, int);

/* One fmi2GetReal (set NULL) or fmi2SetReal (get NULL; sources: n pointers to the values it sets). */
struct sp_call {
    get_real_function get;
    set_real_function set;
    void *component;
    const unsigned int *vrs;
    size_t n;
    double *values;
    const double *const *sources;
};

struct sp_plan {
    size_t calls_count;
    const struct sp_call *calls;
    size_t instances_count;
    const do_step_function *do_steps; /* fmi2DoStep of each instance, in the order they are stepped */
    void *const *components;
    size_t logged_count;
    const double *const *logged; /* where each logged value is, in the row's column order */
};

/* Where a block stopped: rows recorded, the step under way and, after a failure, the failing call
 * (0 .. calls_count - 1: a call of the exchange; calls_count + i: instance i's doStep). */
struct sp_outcome {
    int64_t rows;
    int64_t step;
    int64_t call;
};

static int64_t clock_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000 + (int64_t)t.tv_nsec;
}

/* Steps first .. first + count - 1; rows[j * logged_count ..] gets step first + j's row; marks (or NULL)
 * gets 1 + instances_count clock readings per step. Returns 0, or the status (> 1) of the failing call. */
int sp_run(const struct sp_plan *plan, int64_t first, int64_t count, double start_time, double step_size,
           double *rows, int64_t *marks, struct sp_outcome *outcome)
{
    int64_t j;
    size_t i, m;
    for (j = 0; j < count; ++j) {
        const int64_t k = first + j;
        const double t = start_time + (double)k * step_size;
        double *row = rows + (size_t)j * plan->logged_count;
        outcome->step = k;
        outcome->rows = j;
        if (k > 0) {
            for (i = 0; i < plan->calls_count; ++i) {
                const struct sp_call *call = &plan->calls[i];
                int status;
                if (call->set != NULL) {
                    for (m = 0; m < call->n; ++m) {
                        call->values[m] = *call->sources[m];
                    }
                    status = call->set(call->component, call->vrs, call->n, call->values);
                } else {
                    status = call->get(call->component, call->vrs, call->n, call->values);
                }
                if (status > 1) {
                    outcome->call = (int64_t)i;
                    return status;
                }
            }
        }
        for (m = 0; m < plan->logged_count; ++m) {
            row[m] = *plan->logged[m];
        }
        outcome->rows = j + 1;
        if (marks != NULL) {
            *marks++ = clock_ns();
        }
        for (i = 0; i < plan->instances_count; ++i) {
            const int status = plan->do_steps[i](plan->components[i], t, step_size, 1);
            if (status > 1) {
                outcome->call = (int64_t)(plan->calls_count + i);
                return status;
            }
            if (marks != NULL) {
                *marks++ = clock_ns();
            }
        }
    }
    outcome->step = first + count;
    return 0;
}
