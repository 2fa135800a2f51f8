#include "sp_road.h"

#include <math.h>
#include <string.h>


#define SP_PI 3.14159265358979323846

double sp_road_rate_intensity(double roughness, double speed)
{
    return SP_PI * (0.02 * SP_PI * roughness * speed);
}

sp_status sp_roughness_of_class(char iso_class, double *roughness, sp_error *error)
{
    static const char CLASSES[] = "ABCDEFGH";
    int i;
    for (i = 0; i < 8; ++i) {
        if (iso_class == CLASSES[i] || iso_class == CLASSES[i] + ('a' - 'A')) {
            *roughness = 16e-6 * ldexp(1.0, 2 * i);
            return SP_OK;
        }
    }
    return sp_fail(error, SP_ERROR_SIZE, "road.iso_class", (double)iso_class);
}

double sp_bump_road_height_at(const sp_road_profile *profile, double time)
{
    const double s = profile->speed * (time - profile->bump_start);
    if (s >= 0.0 && s <= profile->bump_length) {
        return 0.5 * profile->bump_height * (1.0 - cos(2.0 * SP_PI * s / profile->bump_length));
    }
    return 0.0;
}

sp_status sp_measured_road_height_at(const sp_road_profile *profile, double time, double *height)
{
    const double *xp = profile->distance, *fp = profile->height;
    const size_t last = profile->count - 1;
    const double s = xp[0] + profile->speed * time;
    size_t lo = 0, hi = last;
    if (s > xp[last] * (1.0 + 1e-12)) {
        return SP_ERROR_PROFILE_END;
    }
    /* numpy.interp: the end values outside the table, the node value on a node, else
     * slope * (x - xp[j]) + fp[j] with xp[j] <= x < xp[j+1]. */
    if (s >= xp[last]) {
        *height = fp[last];
        return SP_OK;
    }
    if (s < xp[0]) {
        *height = fp[0];
        return SP_OK;
    }
    while (hi - lo > 1) {
        const size_t mid = lo + (hi - lo) / 2;
        if (xp[mid] <= s) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    if (xp[lo] == s) {
        *height = fp[lo];
    } else {
        const double slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo]);
        *height = slope * (s - xp[lo]) + fp[lo];
    }
    return SP_OK;
}

sp_status sp_check_road_profile(const sp_road_profile *profile, sp_error *error)
{
    sp_status status;
    size_t i;
    if (profile == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "road profile", 0.0);
    }
    if ((status = sp_check_finite("road.speed", profile->speed, error)) != SP_OK) {
        return status;
    }
    switch (profile->kind) {
    case SP_ROAD_RANDOM:
        if ((status = sp_check_nonnegative("road.roughness", profile->roughness, error)) != SP_OK ||
            (status = sp_check_nonnegative("road.speed", profile->speed, error)) != SP_OK) {
            return status;
        }
        return SP_OK;
    case SP_ROAD_BUMP:
        if ((status = sp_check_finite("road.bump_height", profile->bump_height, error)) != SP_OK ||
            (status = sp_check_positive("road.bump_length", profile->bump_length, error)) != SP_OK ||
            (status = sp_check_finite("road.bump_start", profile->bump_start, error)) != SP_OK) {
            return status;
        }
        return SP_OK;
    case SP_ROAD_MEASURED:
        if (profile->distance == NULL || profile->height == NULL) {
            return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "road profile", 0.0);
        }
        if (profile->count < 2) {
            return sp_fail(error, SP_ERROR_SIZE, "road profile rows", (double)profile->count);
        }
        for (i = 0; i < profile->count; ++i) {
            if (!isfinite(profile->distance[i]) || !isfinite(profile->height[i])) {
                return sp_fail(error, SP_ERROR_PROFILE_INVALID, "road profile must hold finite numbers only; row",
                               (double)(i + 1));
            }
            if (i > 0 && !(profile->distance[i] > profile->distance[i - 1])) {
                return sp_fail(error, SP_ERROR_PROFILE_INVALID, "road profile distance must increase strictly; row",
                               (double)(i + 1));
            }
        }
        return SP_OK;
    }
    return sp_fail(error, SP_ERROR_SIZE, "road profile kind", (double)profile->kind);
}

/* Height z0(k) (m) of a bump or measured profile. */
static sp_status height_of(const sp_road_with_lookahead *road, long k, double *height)
{
    const double time = road->sample_time * (double)k;
    if (road->profile.kind == SP_ROAD_BUMP) {
        *height = sp_bump_road_height_at(&road->profile, time);
        return SP_OK;
    }
    return sp_measured_road_height_at(&road->profile, time, height);
}

/* Mean rate w1(k) = (z0(k+1) - z0(k)) / Ts of a bump or measured profile. A measured profile has
 * w1(k) while z0(k+1) is on the table: for distance[0] >= 0 this is exactly where
 * RoadWithLookahead raises ProfileEndError. */
static sp_status rate_of(const sp_road_with_lookahead *road, long k, double *rate)
{
    double h0, h1;
    sp_status status = height_of(road, k, &h0);
    if (status == SP_OK) {
        status = height_of(road, k + 1, &h1);
    }
    if (status == SP_OK) {
        *rate = (h1 - h0) / road->sample_time;
    }
    return status;
}

sp_status sp_road_with_lookahead_create(sp_road_with_lookahead *road, const sp_road_profile *profile,
                                        double sample_time, int preview_steps, double preview_intensity,
                                        uint64_t noise_seed, const sp_allocator *allocator, sp_error *error)
{
    sp_status status;
    size_t doubles = 0;
    double *p;
    if (road == NULL || allocator == NULL) {
        return sp_fail(error, SP_ERROR_NULL_ARGUMENT, "road", 0.0);
    }
    memset(road, 0, sizeof *road);
    if ((status = sp_check_road_profile(profile, error)) != SP_OK ||
        (status = sp_check_positive("sample_time", sample_time, error)) != SP_OK ||
        (status = sp_check_nonnegative("noise.preview", preview_intensity, error)) != SP_OK) {
        return status;
    }
    if (preview_steps < 0 || preview_steps > SP_MAX_STEPS) {
        return sp_fail(error, SP_ERROR_SIZE, "preview_steps", (double)preview_steps);
    }
    road->profile = *profile;
    road->sample_time = sample_time;
    road->preview_steps = preview_steps;
    road->eta_scale = sqrt(preview_intensity / sample_time);
    road->noise_seed = noise_seed;
    if (profile->kind == SP_ROAD_RANDOM) {
        doubles = (size_t)preview_steps + 1;
        road->rate_scale = sqrt(sp_road_rate_intensity(profile->roughness, profile->speed) / sample_time);
    } else if (profile->kind == SP_ROAD_MEASURED) {
        doubles = 2 * profile->count;
    }
    if (doubles) {
        p = sp_allocate_doubles(allocator, doubles);
        if (p == NULL) {
            return sp_fail(error, SP_ERROR_OUT_OF_MEMORY, "road", (double)doubles);
        }
        road->block_ = p;
        if (profile->kind == SP_ROAD_RANDOM) {
            road->rates = p;
        } else {
            memcpy(p, profile->distance, profile->count * sizeof(double));
            memcpy(p + profile->count, profile->height, profile->count * sizeof(double));
            road->profile.distance = p;
            road->profile.height = p + profile->count;
        }
    }
    status = sp_road_with_lookahead_reset(road);
    if (status != SP_OK) {
        sp_road_with_lookahead_free(road, allocator);
        return sp_fail(error, status, "road", 0.0);
    }
    return SP_OK;
}

void sp_road_with_lookahead_free(sp_road_with_lookahead *road, const sp_allocator *allocator)
{
    if (road == NULL) {
        return;
    }
    sp_release(allocator, road->block_);
    memset(road, 0, sizeof *road);
}

sp_status sp_road_with_lookahead_reset(sp_road_with_lookahead *road)
{
    sp_status status;
    road->step_count = 0;
    status = sp_generator_init(&road->rng, road->noise_seed, SP_PREVIEW_STREAM);
    if (status != SP_OK) {
        return status;
    }
    road->eta = sp_generator_standard_normal(&road->rng) * road->eta_scale;
    if (road->profile.kind == SP_ROAD_RANDOM) {
        size_t i;
        status = sp_generator_init(&road->road_rng, road->profile.seed, SP_ROAD_STREAM);
        if (status != SP_OK) {
            return status;
        }
        for (i = 0; i <= (size_t)road->preview_steps; ++i) {
            road->rates[i] = road->rate_scale * sp_generator_standard_normal(&road->road_rng);
        }
        road->head = 0;
        road->height = 0.0;
        return SP_OK;
    }
    if (road->profile.kind == SP_ROAD_MEASURED) {
        double rate;
        return rate_of(road, road->preview_steps, &rate);  /* the first reading needs w1(Np) */
    }
    return SP_OK;
}

sp_status sp_road_with_lookahead_outputs(const sp_road_with_lookahead *road, sp_road_outputs *outputs)
{
    const long k = road->step_count;
    sp_status status;
    double preview;
    if (road->profile.kind == SP_ROAD_RANDOM) {
        const size_t size = (size_t)road->preview_steps + 1;
        outputs->road_height = road->height;
        outputs->road_rate = road->rates[road->head];
        preview = road->rates[(road->head + (size_t)road->preview_steps) % size];
    } else if ((status = height_of(road, k, &outputs->road_height)) != SP_OK ||
               (status = rate_of(road, k, &outputs->road_rate)) != SP_OK ||
               (status = rate_of(road, k + road->preview_steps, &preview)) != SP_OK) {
        return status;
    }
    outputs->preview_measurement = preview + road->eta;
    return SP_OK;
}

sp_status sp_road_with_lookahead_step(sp_road_with_lookahead *road)
{
    if (road->profile.kind == SP_ROAD_RANDOM) {
        const size_t size = (size_t)road->preview_steps + 1;
        /* z0(k+1) = z0(k) + Ts w1(k), as heights_from_rates; w1(k) makes room for w1(k + Np + 1). */
        road->height += road->sample_time * road->rates[road->head];
        road->rates[road->head] = road->rate_scale * sp_generator_standard_normal(&road->road_rng);
        road->head = (road->head + 1) % size;
    } else if (road->profile.kind == SP_ROAD_MEASURED) {
        double rate;
        const sp_status status = rate_of(road, road->step_count + 1 + road->preview_steps, &rate);
        if (status != SP_OK) {
            return status;
        }
    }
    road->step_count += 1;
    road->eta = sp_generator_standard_normal(&road->rng) * road->eta_scale;
    return SP_OK;
}
