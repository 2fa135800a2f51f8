/* Road excitation and the look-ahead sensor (mirrors road.py; eqs. 4-8, 12, 53).
 *
 * The road height PSD is Gd(n) = Gd(n0) (n/n0)^-2 with n0 = 0.1 cycle/m, so at speed v the road
 * rate w1 = z0' is white noise of intensity Rw = pi Sw, Sw = 0.02 pi Gd(n0) v. Every profile gives,
 * on the sample grid t_k = k Ts, the height z0(k) and the mean rate w1(k) over [t_k, t_k+1] with
 * z0(k+1) = z0(k) + Ts w1(k) (the co-simulation's timing contract).
 */
#ifndef SP_ROAD_H
#define SP_ROAD_H

#include <stddef.h>
#include <stdint.h>

#include "sp_alloc.h"
#include "sp_errors.h"
#include "sp_noise.h"

typedef enum sp_road_kind {
    SP_ROAD_RANDOM = 0,   /* RandomRoad: w1(k) independent normal of variance Rw/Ts */
    SP_ROAD_BUMP = 1,     /* BumpRoad: z0 = Am/2 (1 - cos(2 pi v (t - t0) / L)) over one length (eq. 53) */
    SP_ROAD_MEASURED = 2  /* MeasuredRoad: height against distance, linearly interpolated */
} sp_road_kind;

/* A road profile; only the fields of its kind are read. */
typedef struct sp_road_profile {
    sp_road_kind kind;
    double speed;          /* v (m/s) */
    double roughness;      /* random: Gd(n0) (m^3) */
    uint64_t seed;         /* random: road.seed (stream SP_ROAD_STREAM) */
    double bump_height;    /* bump: Am (m) */
    double bump_length;    /* bump: L (m), > 0 */
    double bump_start;     /* bump: t0 (s) of flat road before the bump */
    size_t count;          /* measured: rows of the table, >= 2 */
    const double *distance;/* measured: distance (m), strictly increasing; the wheel starts at distance[0] */
    const double *height;  /* measured: height (m) */
} sp_road_profile;

/* What the road FMU shows at t_k. */
typedef struct sp_road_outputs {
    double road_height;          /* z0(k) (m) */
    double road_rate;            /* w1(k) (m/s) */
    double preview_measurement;  /* yw(k) = w1(k + Np) + eta(k) (m/s) */
} sp_road_outputs;

/* A profile read on the sample grid, with the look-ahead sensor (RoadWithLookahead). */
typedef struct sp_road_with_lookahead {
    sp_road_profile profile;   /* for a measured profile, distance/height point at the copies below */
    double sample_time;        /* Ts (s) */
    int preview_steps;         /* Np */
    double eta_scale;          /* sqrt(R_eta / Ts) (m/s) */
    uint64_t noise_seed;       /* seed of the look-ahead noise (stream SP_PREVIEW_STREAM) */
    long step_count;           /* k */
    double eta;                /* eta(k) (m/s) */
    sp_generator rng;          /* look-ahead noise */
    /* random profile: w1(k) ... w1(k + Np) in a ring starting at head, and z0(k) */
    sp_generator road_rng;
    double rate_scale;         /* sqrt(Rw / Ts) (m/s) */
    double *rates;
    size_t head;
    double height;
    void *block_;
} sp_road_with_lookahead;

/* Rw = 0.02 pi^2 Gd(n0) v (m^2/s) for roughness Gd(n0) (m^3) and speed v (m/s) (eqs. 7-8). */
double sp_road_rate_intensity(double roughness, double speed);

/* Gd(n0) (m^3) of an ISO 8608 class letter 'A' ... 'H' (either case): 16e-6 * 4^i. */
sp_status sp_roughness_of_class(char iso_class, double *roughness, sp_error *error);

/* Height (m) of a bump profile at time (s). */
double sp_bump_road_height_at(const sp_road_profile *profile, double time);

/* Height (m) of a measured profile at time (s); SP_ERROR_PROFILE_END past its end (distance[count-1]
 * with 1e-12 relative tolerance, as MeasuredRoad.height_at). */
sp_status sp_measured_road_height_at(const sp_road_profile *profile, double time, double *height);

/* What the numerics need: finite values, bump_length > 0, a measured table of >= 2 finite rows
 * with strictly increasing distance, roughness and speed >= 0 for a random road. */
sp_status sp_check_road_profile(const sp_road_profile *profile, sp_error *error);

/* Build the road with its look-ahead sensor; preview_intensity R_eta (m^2/s) >= 0 (0: no noise).
 * Copies a measured table through allocator. Starts at k = 0 (see reset); SP_ERROR_PROFILE_END if
 * a measured profile is too short for the first reading. */
sp_status sp_road_with_lookahead_create(sp_road_with_lookahead *road, const sp_road_profile *profile,
                                        double sample_time, int preview_steps, double preview_intensity,
                                        uint64_t noise_seed, const sp_allocator *allocator, sp_error *error);

void sp_road_with_lookahead_free(sp_road_with_lookahead *road, const sp_allocator *allocator);

/* Back to k = 0 with the noise streams restarted. */
sp_status sp_road_with_lookahead_reset(sp_road_with_lookahead *road);

/* z0(k), w1(k) and yw(k) at t_k. */
sp_status sp_road_with_lookahead_outputs(const sp_road_with_lookahead *road, sp_road_outputs *outputs);

/* Advance to t_k+1; SP_ERROR_PROFILE_END (and no change) if a measured profile runs out. */
sp_status sp_road_with_lookahead_step(sp_road_with_lookahead *road);

#endif
