#include "sp_plant.h"

#include <math.h>
#include <string.h>

#include "sp_cost.h"
#include "sp_discretize.h"

sp_status sp_quarter_car_plant_create(sp_quarter_car_plant *plant, const sp_quarter_car *car, double sample_time,
                                      int delay_steps, const double sensor_intensity[2], uint64_t noise_seed,
                                      const sp_allocator *allocator, sp_error *error)
{
    /* The cost weights do not enter F, G, H; the paper's are as good as any (as plant.py). */
    const sp_cost_weights weights = sp_paper_cost_weights();
    sp_discretization disc;
    sp_status status;
    if (plant == NULL || sensor_intensity == NULL || allocator == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "plant", 0.0);
    }
    memset(plant, 0, sizeof *plant);
    if ((status = sp_check_nonnegative("noise.suspension_travel", sensor_intensity[0], error)) != SP_OK ||
        (status = sp_check_nonnegative("noise.body_acceleration", sensor_intensity[1], error)) != SP_OK) {
        return status;
    }
    if (delay_steps < 0 || delay_steps > SP_MAX_STEPS) {
        return sp_fail(error, SP_ERROR_SIZE, "plant.delay_steps", (double)delay_steps);
    }
    status = sp_discretize(car, &weights, sample_time, SP_DEFAULT_DOUBLINGS, &disc, error);
    if (status != SP_OK) {
        return status;
    }
    plant->car = *car;
    sp_body_acceleration_row(car, plant->body_acceleration_row);
    plant->sample_time = sample_time;
    plant->delay_steps = delay_steps;
    plant->noise_scale[0] = sqrt(sensor_intensity[0] / sample_time);
    plant->noise_scale[1] = sqrt(sensor_intensity[1] / sample_time);
    plant->noise_seed = noise_seed;
    memcpy(plant->F, disc.F, sizeof plant->F);
    memcpy(plant->G, disc.G, sizeof plant->G);
    memcpy(plant->H, disc.H, sizeof plant->H);
    plant->commands = sp_allocate_doubles(allocator, (size_t)delay_steps);
    if (plant->commands == NULL) {
        return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "plant", (double)delay_steps);
    }
    sp_quarter_car_plant_reset(plant);
    return SP_OK;
}

void sp_quarter_car_plant_free(sp_quarter_car_plant *plant, const sp_allocator *allocator)
{
    if (plant == NULL) {
        return;
    }
    sp_release(allocator, plant->commands);
    memset(plant, 0, sizeof *plant);
}

static void draw_noise(sp_quarter_car_plant *plant)
{
    plant->noise[0] = sp_generator_standard_normal(&plant->rng) * plant->noise_scale[0];
    plant->noise[1] = sp_generator_standard_normal(&plant->rng) * plant->noise_scale[1];
}

void sp_quarter_car_plant_reset(sp_quarter_car_plant *plant)
{
    int i;
    for (i = 0; i < SP_NX; ++i) {
        plant->state[i] = 0.0;
    }
    for (i = 0; i < plant->delay_steps; ++i) {
        plant->commands[i] = 0.0;
    }
    plant->head = 0;
    plant->step_count = 0;
    /* plant is not NULL: this cannot fail. */
    (void)sp_generator_init(&plant->rng, plant->noise_seed, SP_SENSOR_STREAM);
    draw_noise(plant);
}

double sp_quarter_car_plant_force(const sp_quarter_car_plant *plant, double command)
{
    return plant->delay_steps ? plant->commands[plant->head] : command;
}

void sp_quarter_car_plant_outputs(const sp_quarter_car_plant *plant, double command, double road_height,
                                  sp_plant_outputs *outputs)
{
    const double *x = plant->state, *ca = plant->body_acceleration_row;
    const double force = sp_quarter_car_plant_force(plant, command);
    const double acceleration = (ca[0] * x[0] + ca[1] * x[1] + ca[2] * x[2] + ca[3] * x[3]) +
                                force / plant->car.sprung_mass;
    const double wheel = x[1] + road_height;
    outputs->body_acceleration = acceleration;
    outputs->suspension_travel = x[0];
    outputs->tire_deflection = x[1];
    outputs->control_force = force;
    outputs->measured_suspension_travel = x[0] + plant->noise[0];
    outputs->measured_body_acceleration = acceleration + plant->noise[1];
    outputs->body_displacement = x[0] + wheel;
    outputs->wheel_displacement = wheel;
}

sp_status sp_quarter_car_plant_step(sp_quarter_car_plant *plant, double command, double road_rate)
{
    double next[SP_NX];
    double force;
    int i, j;
    if (!isfinite(command) || !isfinite(road_rate)) {
        return SP_ERROR_INPUT_NOT_FINITE;
    }
    force = sp_quarter_car_plant_force(plant, command);
    for (i = 0; i < SP_NX; ++i) {
        double s = 0.0;
        for (j = 0; j < SP_NX; ++j) {
            s += plant->F[i * SP_NX + j] * plant->state[j];
        }
        next[i] = s + plant->G[i] * force + plant->H[i] * road_rate;
    }
    memcpy(plant->state, next, sizeof next);
    if (plant->delay_steps) {
        /* The oldest command, just applied, makes room for u(k). */
        plant->commands[plant->head] = command;
        plant->head = (plant->head + 1) % plant->delay_steps;
    }
    plant->step_count += 1;
    draw_noise(plant);
    return SP_OK;
}
