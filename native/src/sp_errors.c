#include "sp_errors.h"

#include <math.h>
#include <stdio.h>

static const char *const MESSAGES[SP_STATUS_COUNT] = {
    "ok",
    "a required argument is NULL",
    "must be finite",
    "must be > 0",
    "must be >= 0",
    "is out of range",
    "must be a whole number of samples",
    "must be 0 for a controller without a look-ahead sensor (lookahead = 0)",
    "out of memory",
    "matrix is singular",
    "matrix is not positive definite",
    "Riccati doubling did not converge (no stabilizing solution, or the closed loop is marginal)",
    "road profile ends before the run does",
    "road profile table is invalid (a non-finite value, or distance not increasing)",
    "step input must be finite",
    "the state estimate would no longer be finite",
};

const char *sp_status_message(sp_status status)
{
    if ((int)status < 0 || status >= SP_STATUS_COUNT) {
        return "unknown status";
    }
    return MESSAGES[status];
}

int sp_format_error(const sp_error *error, char *buffer, size_t size)
{
    if (error == NULL) {
        return snprintf(buffer, size, "%s", "no error record");
    }
    if (error->name == NULL) {
        return snprintf(buffer, size, "%s", sp_status_message(error->status));
    }
    switch (error->status) {
    case SP_ERROR_NOT_FINITE:
    case SP_ERROR_NOT_POSITIVE:
    case SP_ERROR_NEGATIVE:
    case SP_ERROR_SIZE:
    case SP_ERROR_OFF_GRID:
    case SP_ERROR_LOOKAHEAD:
        /* A parameter against its rule: "sprung_mass must be > 0, got -250". */
        return snprintf(buffer, size, "%s %s, got %.17g", error->name, sp_status_message(error->status),
                        error->value);
    case SP_ERROR_RICCATI_NOT_CONVERGED:
        return snprintf(buffer, size, "%s: %s; last relative change %.3g", error->name,
                        sp_status_message(error->status), error->value);
    case SP_ERROR_PROFILE_INVALID:
        /* The name says what is wrong, the value is the row (counted from 1). */
        return snprintf(buffer, size, "%s %.0f", error->name, error->value);
    default:
        return snprintf(buffer, size, "%s: %s", error->name, sp_status_message(error->status));
    }
}

sp_status sp_fail(sp_error *error, sp_status status, const char *name, double value)
{
    if (error != NULL) {
        error->status = status;
        error->name = name;
        error->value = value;
    }
    return status;
}

sp_status sp_check_finite(const char *name, double value, sp_error *error)
{
    return isfinite(value) ? SP_OK : sp_fail(error, SP_ERROR_NOT_FINITE, name, value);
}

sp_status sp_check_positive(const char *name, double value, sp_error *error)
{
    if (!isfinite(value)) {
        return sp_fail(error, SP_ERROR_NOT_FINITE, name, value);
    }
    return value > 0.0 ? SP_OK : sp_fail(error, SP_ERROR_NOT_POSITIVE, name, value);
}

sp_status sp_check_nonnegative(const char *name, double value, sp_error *error)
{
    if (!isfinite(value)) {
        return sp_fail(error, SP_ERROR_NOT_FINITE, name, value);
    }
    return value >= 0.0 ? SP_OK : sp_fail(error, SP_ERROR_NEGATIVE, name, value);
}

sp_status sp_steps_of(const char *name, double duration, double sample_time, long max_steps,
                      long *steps, sp_error *error)
{
    sp_status status = sp_check_nonnegative(name, duration, error);
    double ratio, rounded;
    if (status != SP_OK) {
        return status;
    }
    status = sp_check_positive("sample_time", sample_time, error);
    if (status != SP_OK) {
        return status;
    }
    ratio = duration / sample_time;
    if (!(ratio <= (double)max_steps + 0.5)) {
        return sp_fail(error, SP_ERROR_SIZE, name, duration);
    }
    /* Python's round() rounds half to even; a tie sits 0.5 off the grid and fails below anyway. */
    rounded = floor(ratio + 0.5);
    if (fabs(ratio - rounded) > 1e-9 * fmax(1.0, ratio)) {
        return sp_fail(error, SP_ERROR_OFF_GRID, name, duration);
    }
    *steps = (long)rounded;
    return SP_OK;
}
