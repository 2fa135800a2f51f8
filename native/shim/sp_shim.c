/* Flat entry points over the native core for ctypes (tests and benchmarks only; not FMU sources).
 *
 * Parameters travel as double arrays in a fixed order, objects as opaque handles. Every handle
 * allocates through a counting allocator, so a test can see that a step allocates nothing and
 * that freeing releases everything.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sp_core.h"

#if defined(_WIN32)
#define SHIM_EXPORT __declspec(dllexport)
#else
#define SHIM_EXPORT
#endif

typedef struct counter {
    long calls; /* successful allocations */
    long live;  /* allocations not yet released */
} counter;

static void *count_allocate(void *context, size_t count, size_t size)
{
    counter *c = (counter *)context;
    void *p = calloc(count, size);
    if (p != NULL) {
        c->calls += 1;
        c->live += 1;
    }
    return p;
}

static void count_release(void *context, void *pointer)
{
    counter *c = (counter *)context;
    if (pointer != NULL) {
        c->live -= 1;
        free(pointer);
    }
}

static sp_allocator counting_allocator(counter *c)
{
    sp_allocator a;
    a.allocate = count_allocate;
    a.release = count_release;
    a.context = c;
    return a;
}

static sp_quarter_car car_of(const double *p)
{
    sp_quarter_car car;
    car.sprung_mass = p[0];
    car.unsprung_mass = p[1];
    car.suspension_stiffness = p[2];
    car.suspension_damping = p[3];
    car.tire_stiffness = p[4];
    return car;
}

static sp_cost_weights weights_of(const double *p)
{
    sp_cost_weights w;
    w.body_acceleration = p[0];
    w.suspension_travel = p[1];
    w.tire_deflection = p[2];
    w.control_force = p[3];
    return w;
}

SHIM_EXPORT const char *shim_status_message(int status)
{
    return sp_status_message((sp_status)status);
}

/* ---- discretization and Riccati ---------------------------------------------------------- */

/* out: F(16) G1(16) Z(16) G(4) H(4) Q1(16) Q12(4) Q21 Q22 = 78 doubles. */
SHIM_EXPORT int shim_discretize(const double *car, const double *weights, double sample_time, int doublings,
                                double *out, char *message, size_t message_size)
{
    const sp_quarter_car c = car_of(car);
    const sp_cost_weights w = weights_of(weights);
    sp_discretization d;
    sp_error error;
    sp_status status;
    memset(&error, 0, sizeof error);
    status = sp_discretize(&c, &w, sample_time, doublings, &d, &error);
    if (status != SP_OK) {
        sp_format_error(&error, message, message_size);
        return (int)status;
    }
    memcpy(out, d.F, sizeof d.F);
    memcpy(out + 16, d.G1, sizeof d.G1);
    memcpy(out + 32, d.Z, sizeof d.Z);
    memcpy(out + 48, d.G, sizeof d.G);
    memcpy(out + 52, d.H, sizeof d.H);
    memcpy(out + 56, d.Q1, sizeof d.Q1);
    memcpy(out + 72, d.Q12, sizeof d.Q12);
    out[76] = d.Q21;
    out[77] = d.Q22;
    return SP_OK;
}

SHIM_EXPORT int shim_solve_dare(size_t n, size_t p, const double *A, const double *B, const double *Q,
                                const double *R, const double *S, double *X, int *iterations)
{
    sp_allocator a = sp_libc_allocator();
    sp_dare_workspace ws;
    sp_riccati_info info;
    sp_status status = sp_dare_workspace_create(n, p, &a, &ws);
    if (status != SP_OK) {
        return (int)status;
    }
    status = sp_solve_discrete_are(n, p, A, B, Q, R, S, X, &ws, &info);
    *iterations = info.iterations;
    sp_dare_workspace_free(&ws, &a);
    return (int)status;
}

/* ---- design and controller --------------------------------------------------------------- */

typedef struct shim_design {
    counter count;
    sp_allocator allocator;
    sp_design design;
    sp_preview_controller controller;
    double *W;  /* the dense step matrix, built when asked for */
} shim_design;

/* p: ms mu ks cs kt | rho1 rho2 rho3 rho4 | Ts roughness speed | Rv1 Rv2 R_eta (15 doubles).
 * design_method, step_method: sp_method of the design and of the controller's step. */
SHIM_EXPORT shim_design *shim_design_create(const double *p, int delay_steps, int preview_steps, int lookahead,
                                            int design_method, int step_method, int *status, char *message,
                                            size_t message_size)
{
    shim_design *h = (shim_design *)calloc(1, sizeof *h);
    sp_design_inputs inputs;
    sp_error error;
    sp_status s;
    memset(&error, 0, sizeof error);
    if (h == NULL) {
        *status = SP_ERROR_OUT_OF_MEMORY;
        return NULL;
    }
    h->allocator = counting_allocator(&h->count);
    inputs.car = car_of(p);
    inputs.weights = weights_of(p + 5);
    inputs.sample_time = p[9];
    inputs.roughness = p[10];
    inputs.speed = p[11];
    inputs.sensor_intensity[0] = p[12];
    inputs.sensor_intensity[1] = p[13];
    inputs.preview_intensity = p[14];
    inputs.delay_steps = delay_steps;
    inputs.preview_steps = preview_steps;
    inputs.lookahead = lookahead;
    s = sp_design_create_with(&inputs, (sp_method)design_method, &h->allocator, &h->design, &error);
    if (s == SP_OK) {
        s = sp_preview_controller_create(&h->controller, &h->design, (sp_method)step_method, &h->allocator, &error);
        if (s != SP_OK) {
            sp_design_free(&h->design, &h->allocator);
        }
    }
    *status = (int)s;
    if (s != SP_OK) {
        sp_format_error(&error, message, message_size);
        free(h);
        return NULL;
    }
    return h;
}

/* Outstanding allocations after releasing everything (0 unless something leaked). */
SHIM_EXPORT long shim_design_free(shim_design *h)
{
    long live;
    sp_preview_controller_free(&h->controller, &h->allocator);
    sp_design_free(&h->design, &h->allocator);
    live = h->count.live;
    free(h->W);
    free(h);
    return live;
}

SHIM_EXPORT long shim_design_allocations(const shim_design *h)
{
    return h->count.calls;
}

/* which: 0 n, 1 m, 2 control iterations, 3 filter iterations, 4 the design's method, 5 the step's. */
SHIM_EXPORT long shim_design_size(const shim_design *h, int which)
{
    switch (which) {
    case 0: return (long)h->design.system.n;
    case 1: return (long)h->design.system.m;
    case 2: return h->design.control_riccati.iterations;
    case 3: return h->design.filter_riccati.iterations;
    case 4: return (long)h->design.method;
    case 5: return (long)h->controller.method;
    default: return -1;
    }
}

/* Copy a named array into out; returns the number of doubles, or -1 for an unknown name.
 * "scalars" = J, Rw, Wa, Ra, force_direct. */
SHIM_EXPORT long shim_design_get(shim_design *h, const char *name, double *out)
{
    const sp_design *d = &h->design;
    const sp_augmented_system *s = &d->system;
    const size_t n = s->n, m = s->m;
    const double *src = NULL;
    size_t count = 0;
    if (strcmp(name, "Fa") == 0) { src = s->Fa; count = n * n; }
    else if (strcmp(name, "Ga") == 0) { src = s->Ga; count = n; }
    else if (strcmp(name, "Ca") == 0) { src = s->Ca; count = m * n; }
    else if (strcmp(name, "Dy") == 0) { src = s->Dy; count = m; }
    else if (strcmp(name, "Va") == 0) { src = s->Va; count = m * m; }
    else if (strcmp(name, "Qa") == 0) { src = s->Qa; count = n * n; }
    else if (strcmp(name, "Na") == 0) { src = s->Na; count = n; }
    else if (strcmp(name, "force_row") == 0) { src = s->force_row; count = n; }
    else if (strcmp(name, "Kc") == 0) { src = d->Kc; count = n; }
    else if (strcmp(name, "Ke") == 0) { src = d->Ke; count = n * m; }
    else if (strcmp(name, "Pc") == 0) { src = d->Pc; count = n * n; }
    else if (strcmp(name, "Pe") == 0) { src = d->Pe; count = n * n; }
    else if (strcmp(name, "W") == 0) {
        if (h->W == NULL) {  /* outside the counting allocator: the controller's allocations stay as they were */
            double *scratch = (double *)malloc(m * n * sizeof(double));
            h->W = (double *)malloc((n + 1) * (n + m) * sizeof(double));
            if (h->W == NULL || scratch == NULL) {
                free(scratch);
                free(h->W);
                h->W = NULL;
                return -1;
            }
            sp_step_matrix(d, h->W, scratch);
            free(scratch);
        }
        src = h->W;
        count = (n + 1) * (n + m);
    }
    else if (strcmp(name, "scalars") == 0) {
        out[0] = d->performance_index;
        out[1] = d->road_intensity;
        out[2] = s->Wa;
        out[3] = s->Ra;
        out[4] = s->force_direct;
        return 5;
    } else {
        return -1;
    }
    memcpy(out, src, count * sizeof(double));
    return (long)count;
}

/* The precomputed gain of a channel subset (n x popcount(mask)); -1 if there is none. */
SHIM_EXPORT long shim_partial_gain(const shim_design *h, unsigned mask, double *out)
{
    const size_t n = h->controller.n;
    size_t k = 0, c;
    if (mask >= SP_CHANNEL_SUBSETS || h->controller.gains[mask] == NULL) {
        return -1;
    }
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        k += (mask >> c) & 1u;
    }
    memcpy(out, h->controller.gains[mask], n * k * sizeof(double));
    return (long)(n * k);
}

SHIM_EXPORT int shim_controller_step(shim_design *h, const double *y, unsigned *dropped, double *command)
{
    const sp_status status = sp_preview_controller_step(&h->controller, y, dropped);
    *command = h->controller.command;
    return (int)status;
}

SHIM_EXPORT void shim_controller_estimate(const shim_design *h, double *out)
{
    sp_preview_controller_estimate(&h->controller, out);
}

SHIM_EXPORT void shim_controller_dropouts(const shim_design *h, long *out)
{
    int c;
    for (c = 0; c < SP_MAX_CHANNELS; ++c) {
        out[c] = h->controller.dropouts[c];
    }
}

SHIM_EXPORT void shim_controller_reset(shim_design *h)
{
    sp_preview_controller_reset(&h->controller);
}

/* ---- plant ------------------------------------------------------------------------------- */

typedef struct shim_plant {
    counter count;
    sp_allocator allocator;
    sp_quarter_car_plant plant;
} shim_plant;

SHIM_EXPORT shim_plant *shim_plant_create(const double *car, double sample_time, int delay_steps,
                                          const double *sensor_intensity, uint64_t seed, int *status)
{
    shim_plant *h = (shim_plant *)calloc(1, sizeof *h);
    const sp_quarter_car c = car_of(car);
    if (h == NULL) {
        *status = SP_ERROR_OUT_OF_MEMORY;
        return NULL;
    }
    h->allocator = counting_allocator(&h->count);
    *status = (int)sp_quarter_car_plant_create(&h->plant, &c, sample_time, delay_steps, sensor_intensity, seed,
                                               &h->allocator, NULL);
    if (*status != SP_OK) {
        free(h);
        return NULL;
    }
    return h;
}

SHIM_EXPORT long shim_plant_free(shim_plant *h)
{
    long live;
    sp_quarter_car_plant_free(&h->plant, &h->allocator);
    live = h->count.live;
    free(h);
    return live;
}

/* out: the 8 outputs in the order of plant.OUTPUTS. */
SHIM_EXPORT void shim_plant_outputs(const shim_plant *h, double command, double road_height, double *out)
{
    sp_plant_outputs o;
    sp_quarter_car_plant_outputs(&h->plant, command, road_height, &o);
    out[0] = o.body_acceleration;
    out[1] = o.suspension_travel;
    out[2] = o.tire_deflection;
    out[3] = o.control_force;
    out[4] = o.measured_suspension_travel;
    out[5] = o.measured_body_acceleration;
    out[6] = o.body_displacement;
    out[7] = o.wheel_displacement;
}

SHIM_EXPORT int shim_plant_step(shim_plant *h, double command, double road_rate)
{
    return (int)sp_quarter_car_plant_step(&h->plant, command, road_rate);
}

/* out: state (4), noise (2). */
SHIM_EXPORT void shim_plant_state(const shim_plant *h, double *out)
{
    memcpy(out, h->plant.state, sizeof h->plant.state);
    out[4] = h->plant.noise[0];
    out[5] = h->plant.noise[1];
}

SHIM_EXPORT void shim_plant_reset(shim_plant *h)
{
    sp_quarter_car_plant_reset(&h->plant);
}

/* ---- road -------------------------------------------------------------------------------- */

typedef struct shim_road {
    counter count;
    sp_allocator allocator;
    sp_road_with_lookahead road;
} shim_road;

/* params: speed, roughness, bump_height, bump_length, bump_start. */
SHIM_EXPORT shim_road *shim_road_create(int kind, const double *params, uint64_t road_seed, size_t count,
                                        const double *distance, const double *height, double sample_time,
                                        int preview_steps, double preview_intensity, uint64_t noise_seed,
                                        int *status, char *message, size_t message_size)
{
    shim_road *h = (shim_road *)calloc(1, sizeof *h);
    sp_road_profile profile;
    sp_error error;
    memset(&error, 0, sizeof error);
    memset(&profile, 0, sizeof profile);
    if (h == NULL) {
        *status = SP_ERROR_OUT_OF_MEMORY;
        return NULL;
    }
    h->allocator = counting_allocator(&h->count);
    profile.kind = (sp_road_kind)kind;
    profile.speed = params[0];
    profile.roughness = params[1];
    profile.bump_height = params[2];
    profile.bump_length = params[3];
    profile.bump_start = params[4];
    profile.seed = road_seed;
    profile.count = count;
    profile.distance = distance;
    profile.height = height;
    *status = (int)sp_road_with_lookahead_create(&h->road, &profile, sample_time, preview_steps, preview_intensity,
                                                 noise_seed, &h->allocator, &error);
    if (*status != SP_OK) {
        sp_format_error(&error, message, message_size);
        free(h);
        return NULL;
    }
    return h;
}

SHIM_EXPORT long shim_road_free(shim_road *h)
{
    long live;
    sp_road_with_lookahead_free(&h->road, &h->allocator);
    live = h->count.live;
    free(h);
    return live;
}

/* out: road_height, road_rate, preview_measurement, eta. */
SHIM_EXPORT int shim_road_outputs(const shim_road *h, double *out)
{
    sp_road_outputs o;
    const sp_status status = sp_road_with_lookahead_outputs(&h->road, &o);
    out[0] = o.road_height;
    out[1] = o.road_rate;
    out[2] = o.preview_measurement;
    out[3] = h->road.eta;
    return (int)status;
}

SHIM_EXPORT int shim_road_step(shim_road *h)
{
    return (int)sp_road_with_lookahead_step(&h->road);
}

SHIM_EXPORT int shim_road_reset(shim_road *h)
{
    return (int)sp_road_with_lookahead_reset(&h->road);
}

SHIM_EXPORT long shim_road_allocations(const shim_road *h)
{
    return h->count.calls;
}

SHIM_EXPORT double shim_road_rate_intensity(double roughness, double speed)
{
    return sp_road_rate_intensity(roughness, speed);
}

/* ---- generator --------------------------------------------------------------------------- */

SHIM_EXPORT sp_generator *shim_generator_create(uint64_t seed, unsigned stream, int *status)
{
    sp_generator *g = (sp_generator *)calloc(1, sizeof *g);
    if (g == NULL) {
        *status = SP_ERROR_OUT_OF_MEMORY;
        return NULL;
    }
    *status = (int)sp_generator_init(g, seed, stream);
    if (*status != SP_OK) {
        free(g);
        return NULL;
    }
    return g;
}

SHIM_EXPORT void shim_generator_free(sp_generator *g)
{
    free(g);
}

SHIM_EXPORT void shim_generator_seek(sp_generator *g, uint64_t index)
{
    sp_generator_seek(g, index);
}

SHIM_EXPORT uint64_t shim_generator_index(const sp_generator *g)
{
    return g->index;
}

SHIM_EXPORT void shim_philox4x64_10(const uint64_t *counter, const uint64_t *key, uint64_t *out)
{
    sp_philox4x64_10(counter, key, out);
}

/* kind: 1 the words' uniforms, 2 their normals, 3 sp_portable_log of the doubles whose bits they are. */
SHIM_EXPORT void shim_of_bits(int kind, size_t count, const uint64_t *words, double *out)
{
    size_t i;
    for (i = 0; i < count; ++i) {
        if (kind == 1) {
            out[i] = sp_uniform_of_bits(words[i]);
        } else if (kind == 2) {
            out[i] = sp_normal_of_bits(words[i]);
        } else {
            double x;
            memcpy(&x, &words[i], sizeof x);
            out[i] = sp_portable_log(x);
        }
    }
}

/* kind: 0 raw 64-bit outputs (into out as uint64), 1 uniforms, 2 standard normals. */
SHIM_EXPORT void shim_generator_fill(sp_generator *g, int kind, size_t count, void *out)
{
    size_t i;
    for (i = 0; i < count; ++i) {
        if (kind == 0) {
            ((uint64_t *)out)[i] = sp_generator_next(g);
        } else if (kind == 1) {
            ((double *)out)[i] = sp_generator_uniform(g);
        } else {
            ((double *)out)[i] = sp_generator_standard_normal(g);
        }
    }
}
