/* The quarter car as a running plant: true actuator delay, exact sampling, noisy sensors
 * (mirrors plant.py; the plant FMU's core).
 *
 * Between samples the force and the road rate are held (zero-order hold), so
 * x(k+1) = F x + G u(k - l) + H w1(k) is exact; F, G, H come once from the precise integration.
 * At t_k the outputs use the force in effect on [t_k, t_k+1], u(k - l): for l = 0 that is the
 * command given at t_k, so the outputs depend on the command input.
 */
#ifndef SP_PLANT_H
#define SP_PLANT_H

#include <stdint.h>

#include "sp_alloc.h"
#include "sp_errors.h"
#include "sp_noise.h"
#include "sp_vehicle.h"

/* Truth and sensors at t_k (SI units), the OUTPUTS of plant.py. */
typedef struct sp_plant_outputs {
    double body_acceleration;          /* zs'' (m/s^2) */
    double suspension_travel;          /* zs - zu (m) */
    double tire_deflection;            /* zu - z0 (m) */
    double control_force;              /* u(k - l) (N) */
    double measured_suspension_travel; /* with sensor noise (m) */
    double measured_body_acceleration; /* with sensor noise (m/s^2) */
    double body_displacement;          /* zs (m) */
    double wheel_displacement;         /* zu (m) */
} sp_plant_outputs;

typedef struct sp_quarter_car_plant {
    sp_quarter_car car;
    double body_acceleration_row[SP_NX]; /* ca */
    double sample_time;                  /* Ts (s) */
    int delay_steps;                     /* true delay l */
    double noise_scale[2];               /* sqrt(Rv / Ts): travel (m), body acceleration (m/s^2) */
    uint64_t noise_seed;                 /* stream SP_SENSOR_STREAM, two samples per step */
    double F[SP_NX * SP_NX], G[SP_NX], H[SP_NX];
    double state[SP_NX];                 /* x(k) */
    double *commands;                    /* ring of u(k-l) ... u(k-1), oldest at head */
    int head;
    long step_count;                     /* k */
    sp_generator rng;
    double noise[2];                     /* sensor noise of step k */
} sp_quarter_car_plant;

/* Build the plant. delay_steps l in 0..SP_MAX_STEPS; sensor_intensity Rv (travel m^2 s, body
 * acceleration m^2/s^3), each >= 0 (0: a noiseless sensor). Starts at rest at k = 0. */
sp_status sp_quarter_car_plant_create(sp_quarter_car_plant *plant, const sp_quarter_car *car, double sample_time,
                                      int delay_steps, const double sensor_intensity[2], uint64_t noise_seed,
                                      const sp_allocator *allocator, sp_error *error);

void sp_quarter_car_plant_free(sp_quarter_car_plant *plant, const sp_allocator *allocator);

/* Back to rest at k = 0 with the noise stream restarted. */
void sp_quarter_car_plant_reset(sp_quarter_car_plant *plant);

/* Force in effect on [t_k, t_k+1] (N): u(k - l), or command when l = 0. */
double sp_quarter_car_plant_force(const sp_quarter_car_plant *plant, double command);

/* Truth and sensors at t_k for the command u(k) (N) and the road height z0(k) (m). */
void sp_quarter_car_plant_outputs(const sp_quarter_car_plant *plant, double command, double road_height,
                                  sp_plant_outputs *outputs);

/* Advance from t_k to t_k+1 with command u(k) (N) and road rate w1(k) (m/s).
 * SP_ERROR_INPUT_NOT_FINITE (and no change) if either is not finite. */
sp_status sp_quarter_car_plant_step(sp_quarter_car_plant *plant, double command, double road_rate);

#endif
