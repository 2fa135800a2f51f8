/* What the three models share: the quarter car from the parameter values, a core error as text.
 * Included after fmu_config.h, whose value references it uses. */
#ifndef FMU_MODELS_H
#define FMU_MODELS_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fmu_framework.h"
#include "sp_core.h"

/* The vehicle.* parameters of values v as the core's quarter car. */
#define FMU_QUARTER_CAR(v)                                                                              \
    {(v)[VR_VEHICLE_SPRUNG_MASS].real, (v)[VR_VEHICLE_UNSPRUNG_MASS].real,                              \
     (v)[VR_VEHICLE_SUSPENSION_STIFFNESS].real, (v)[VR_VEHICLE_SUSPENSION_DAMPING].real,                \
     (v)[VR_VEHICLE_TIRE_STIFFNESS].real}

/* The core's one-line text of error appended to message. */
static inline void fmu_append_core_error(fmu_text *message, const sp_error *error)
{
    char buffer[256];
    sp_format_error(error, buffer, sizeof buffer);
    fmu_text_append(message, buffer);
}

/* --- the models' states: flat records of 8-byte fields, checked before they are restored ----- */

/* A generator (sp_generator) in a state record. */
typedef struct fmu_generator_state {
    uint64_t s[4];      /* xoshiro256** state, not all zero */
    double spare;       /* finite */
    int64_t has_spare;  /* 0 or 1 */
} fmu_generator_state;

static inline void fmu_save_generator(const sp_generator *g, fmu_generator_state *out)
{
    memcpy(out->s, g->s, sizeof out->s);
    out->spare = g->spare;
    out->has_spare = g->has_spare;
}

static inline void fmu_load_generator(sp_generator *g, const fmu_generator_state *in)
{
    memcpy(g->s, in->s, sizeof g->s);
    g->spare = in->spare;
    g->has_spare = (int)in->has_spare;
}

/* 0 if value is within minimum..maximum, else -1 with "<what>: <field> must be within a..b<why>, got v". */
static inline int fmu_check_range(fmu_text *message, const char *what, const char *field, int64_t value,
                                  int64_t minimum, int64_t maximum, const char *why)
{
    if (value >= minimum && value <= maximum) {
        return 0;
    }
    fmu_text_append(message, what);
    fmu_text_append(message, ": ");
    fmu_text_append(message, field);
    fmu_text_append(message, " must be within ");
    fmu_text_append_integer(message, (long)minimum);
    fmu_text_append(message, "..");
    fmu_text_append_integer(message, (long)maximum);
    fmu_text_append(message, why);
    fmu_text_append(message, ", got ");
    fmu_text_append_integer(message, (long)value);
    return -1;
}

/* 0 if g is a usable generator state (an all-zero xoshiro256** state never leaves zero, and the
 * normals would never be drawn), else -1 with the message. */
static inline int fmu_check_generator(fmu_text *message, const char *what, const char *field,
                                      const fmu_generator_state *g)
{
    if ((g->s[0] | g->s[1] | g->s[2] | g->s[3]) == 0) {
        fmu_text_append(message, what);
        fmu_text_append(message, ": ");
        fmu_text_append(message, field);
        fmu_text_append(message, " is all zero, not a generator state");
        return -1;
    }
    if (!isfinite(g->spare)) {
        fmu_text_append(message, what);
        fmu_text_append(message, ": ");
        fmu_text_append(message, field);
        fmu_text_append(message, "'s kept normal must be finite, got ");
        fmu_text_append_real(message, g->spare);
        return -1;
    }
    if (g->has_spare != 0 && g->has_spare != 1) {
        fmu_text_append(message, what);
        fmu_text_append(message, ": ");
        fmu_text_append(message, field);
        fmu_text_append(message, "'s has_spare must be 0 or 1, got ");
        fmu_text_append_integer(message, (long)g->has_spare);
        return -1;
    }
    return 0;
}

#endif
