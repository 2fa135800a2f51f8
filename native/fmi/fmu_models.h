/* What the three models share: the quarter car from the parameter values, a core error as text.
 * Included after fmu_config.h, whose value references it uses. */
#ifndef FMU_MODELS_H
#define FMU_MODELS_H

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

#endif
