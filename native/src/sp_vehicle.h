/* The quarter car with a delayed actuator force (mirrors vehicle.py; eqs. 1-3, 9-11).
 *
 * State x = [zs - zu, zu - z0, zs', zu']: suspension travel (m), tire deflection (m), body and
 * wheel velocity (m/s). x' = A x + B u(t - lambda) + E w1 with w1 = z0' the road rate (m/s).
 * Matrices are row-major.
 */
#ifndef SP_VEHICLE_H
#define SP_VEHICLE_H

#include "sp_errors.h"

/* Order of the plant state. */
#define SP_NX 4

/* Quarter-car parameters in SI units (rattle_space, used only to judge results, is not needed here). */
typedef struct sp_quarter_car {
    double sprung_mass;          /* ms (kg) */
    double unsprung_mass;        /* mu (kg) */
    double suspension_stiffness; /* ks (N/m) */
    double suspension_damping;   /* cs (N s/m) */
    double tire_stiffness;       /* kt (N/m) */
} sp_quarter_car;

/* What the numerics need: every parameter finite, both masses > 0 (they divide). The Python side
 * (vehicle.py, scenario.py) applies the full rules (stiffnesses > 0, damping >= 0). */
sp_status sp_check_quarter_car(const sp_quarter_car *car, sp_error *error);

/* ca with zs'' = ca x + u(t - lambda) / ms: [-ks/ms, 0, -cs/ms, cs/ms]. */
void sp_body_acceleration_row(const sp_quarter_car *car, double ca[SP_NX]);

/* Continuous-time A (4 x 4), B (4), E (4), C (2 x 4), D (2) of eqs. 3 and 11. */
void sp_car_matrices(const sp_quarter_car *car, double A[SP_NX * SP_NX], double B[SP_NX], double E[SP_NX],
                     double C[2 * SP_NX], double D[2]);

#endif
