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

/* A generator (sp_generator) in a state record: its stream and position (the key's seed is a
 * parameter of the blob; the cached block is recomputed). */
typedef struct fmu_generator_state {
    uint64_t stream;  /* the stream number, as the model's */
    uint64_t index;   /* the next sample, the one after the saved step's */
} fmu_generator_state;

static inline void fmu_save_generator(const sp_generator *g, fmu_generator_state *out)
{
    out->stream = g->key[1];
    out->index = g->index;
}

static inline void fmu_load_generator(sp_generator *g, const fmu_generator_state *in)
{
    sp_generator_seek(g, in->index);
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

/* value in decimal (any 64-bit value: long has 32 bits on win64). */
static inline void fmu_append_u64(fmu_text *message, uint64_t value)
{
    char digits[21];
    int i = 20;
    digits[i] = '\0';
    do {
        digits[--i] = (char)('0' + (int)(value % 10u));
        value /= 10u;
    } while (value != 0);
    fmu_text_append(message, digits + i);
}

/* 0 if g is the state of stream at sample index (the position the saved step count implies), else
 * -1 with "<what>: <field>'s stream must be s, got v" or "...'s index must be i (the sample after the
 * saved step's), got v". */
static inline int fmu_check_generator(fmu_text *message, const char *what, const char *field,
                                      const fmu_generator_state *g, uint64_t stream, uint64_t index)
{
    if (g->stream == stream && g->index == index) {
        return 0;
    }
    fmu_text_append(message, what);
    fmu_text_append(message, ": ");
    fmu_text_append(message, field);
    if (g->stream != stream) {
        fmu_text_append(message, "'s stream must be ");
        fmu_text_append_integer(message, (long)stream);
        fmu_text_append(message, ", got ");
        fmu_append_u64(message, g->stream);
        return -1;
    }
    fmu_text_append(message, "'s index must be ");
    fmu_text_append_integer(message, (long)index);
    fmu_text_append(message, " (the sample after the saved step's), got ");
    fmu_append_u64(message, g->index);
    return -1;
}

#endif
