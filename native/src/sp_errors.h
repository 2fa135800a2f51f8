/* Status codes, the error record and the input checks of the native core (mirrors errors.py).
 *
 * Every function of the core that can fail returns an sp_status; SP_OK is 0. Functions that
 * validate inputs also fill an optional sp_error record (pass NULL to skip it) with the name of
 * the offending parameter and its value, so that a caller can print
 * "sprung_mass must be > 0, got -250" with sp_format_error().
 */
#ifndef SP_ERRORS_H
#define SP_ERRORS_H

#include <stddef.h>

/* Bound on a step count (delay l, preview Np): keeps every n x n size far from overflow and the
 * design tractable. */
#define SP_MAX_STEPS 2000

typedef enum sp_status {
    SP_OK = 0,
    SP_ERROR_NULL_ARGUMENT,        /* a required pointer was NULL */
    SP_ERROR_NOT_FINITE,           /* a parameter is NaN or infinite */
    SP_ERROR_NOT_POSITIVE,         /* a parameter must be > 0 */
    SP_ERROR_NEGATIVE,             /* a parameter must be >= 0 */
    SP_ERROR_SIZE,                 /* a count (steps, rows, channels, stream) is out of range */
    SP_ERROR_OFF_GRID,             /* a duration is not a whole number of samples */
    SP_ERROR_LOOKAHEAD,            /* no look-ahead sensor (lookahead = 0) needs preview_steps = 0 */
    SP_ERROR_OUT_OF_MEMORY,        /* the allocator returned NULL */
    SP_ERROR_SINGULAR,             /* an LU factorization met a zero pivot */
    SP_ERROR_NOT_POSITIVE_DEFINITE,/* a Cholesky factorization met a non-positive pivot */
    SP_ERROR_RICCATI_NOT_CONVERGED,/* the doubling iteration hit its cap or produced non-finite values */
    SP_ERROR_PROFILE_END,          /* a measured road profile is shorter than the run needs */
    SP_ERROR_PROFILE_INVALID,      /* a profile table holds a non-finite value or a distance that does not increase */
    SP_ERROR_INPUT_NOT_FINITE,     /* a step input (command, road rate) is NaN or infinite */
    SP_ERROR_DIVERGED,             /* a controller step would make the estimate or the command non-finite */
    SP_STATUS_COUNT
} sp_status;

/* Where an error came from: the parameter (or equation) and the value it had. */
typedef struct sp_error {
    sp_status status;
    const char *name;  /* static string, e.g. "sprung_mass" or "control DARE"; NULL if none */
    double value;      /* the offending value (for the Riccati equations: the last relative change) */
} sp_error;

/* A short English description of a status, never NULL (unknown codes give "unknown status"). */
const char *sp_status_message(sp_status status);

/* Write the error as one line into buffer (truncated to size bytes, NUL-terminated when size > 0):
 * "<name> <rule>, got <value>" for a parameter that breaks its rule, "<name>: <message>" otherwise
 * (the Riccati equations add their last relative change, a profile table its row), or the plain
 * message when there is no name. Returns what snprintf returns. */
int sp_format_error(const sp_error *error, char *buffer, size_t size);

/* Record an error in *error (if error is not NULL) and return status, for one-line returns. */
sp_status sp_fail(sp_error *error, sp_status status, const char *name, double value);

/* Checks of errors.py: finite; finite and > 0; finite and >= 0. Return SP_OK or the failure. */
sp_status sp_check_finite(const char *name, double value, sp_error *error);
sp_status sp_check_positive(const char *name, double value, sp_error *error);
sp_status sp_check_nonnegative(const char *name, double value, sp_error *error);

/* errors.steps_of: duration / sample_time as a whole number of samples, off the grid by at most
 * 1e-9 relative (to the ratio, or to one sample below one sample); sample_time must be > 0.
 * The count must not exceed max_steps (SP_ERROR_SIZE). */
sp_status sp_steps_of(const char *name, double duration, double sample_time, long max_steps,
                      long *steps, sp_error *error);

#endif
