/* The road FMU's model: a random ISO 8608 road (the core's own seeded generator), the bump of
 * eq. 53, or a measured profile read from a CSV file (road.path: absolute, or relative to the
 * FMU's resources), with the look-ahead sensor (sp_road_with_lookahead).
 *
 * At t_k it shows z0(k), the mean rate w1(k) over [t_k, t_k+1] and yw(k) = w1(k + Np) + eta(k).
 * The CSV is read as road.py's MeasuredRoad.from_csv reads it, with its messages: rows of
 * distance, height (m); empty rows and rows starting with # skipped; one header line allowed.
 */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_config.h"
#include "fmu_models.h"

typedef struct road_model {
    sp_road_with_lookahead road;
    char path[FMU_PATH_SIZE];
} road_model;

static void destroy(const sp_allocator *allocator, void *model)
{
    road_model *m = (road_model *)model;
    sp_road_with_lookahead_free(&m->road, allocator);
    sp_release(allocator, m);
}

/* A growing table of distance, height pairs through the host's allocator. */
typedef struct table {
    double *rows;  /* 2 x capacity: distance, height interleaved */
    size_t count, capacity;
} table;

static int table_add(table *t, const sp_allocator *allocator, double distance, double height)
{
    if (t->count == t->capacity) {
        const size_t capacity = t->capacity ? 2 * t->capacity : 256;
        double *rows = sp_allocate_doubles(allocator, 2 * capacity);
        if (rows == NULL) {
            return -1;
        }
        if (t->rows != NULL) {
            memcpy(rows, t->rows, 2 * t->count * sizeof(double));
            sp_release(allocator, t->rows);
        }
        t->rows = rows;
        t->capacity = capacity;
    }
    t->rows[2 * t->count] = distance;
    t->rows[2 * t->count + 1] = height;
    t->count += 1;
    return 0;
}

/* One CSV field as Python's float() reads it (surrounding blanks allowed); 0 if it is a number. */
static int parse_number(const char *start, const char *end, double *value)
{
    char buffer[64];
    char *stop;
    size_t length;
    while (start < end && isspace((unsigned char)*start)) {
        ++start;
    }
    while (end > start && isspace((unsigned char)end[-1])) {
        --end;
    }
    length = (size_t)(end - start);
    if (length == 0 || length >= sizeof buffer) {
        return -1;
    }
    memcpy(buffer, start, length);
    buffer[length] = '\0';
    *value = strtod(buffer, &stop);
    return *stop == '\0' ? 0 : -1;
}

static void profile_where(fmu_text *message, const char *path)
{
    fmu_text_append(message, "road profile in ");
    fmu_text_append(message, path);
}

/* Read the CSV at path into t; 0, or -1 with the message of road.py. */
static int read_profile(const char *path, const sp_allocator *allocator, table *t, fmu_text *message)
{
    char line[512];
    FILE *file = fopen(path, "r");
    long number = 0;
    int header = 0;
    if (file == NULL) {
        fmu_text_clear(message);
        fmu_text_append(message, "road.path must name an existing file, got ");
        fmu_text_append_string_repr(message, path);
        return -1;
    }
    while (fgets(line, sizeof line, file) != NULL) {
        const char *p = line, *comma, *end;
        double distance, height;
        ++number;
        end = line + strcspn(line, "\r\n");
        while (p < end && isspace((unsigned char)*p)) {
            ++p;
        }
        if (p == end || *p == '#') {
            continue;
        }
        comma = memchr(line, ',', (size_t)(end - line));
        if (comma != NULL) {
            const char *second_end = memchr(comma + 1, ',', (size_t)(end - comma - 1));
            if (second_end == NULL) {
                second_end = end;
            }
            if (parse_number(line, comma, &distance) == 0 && parse_number(comma + 1, second_end, &height) == 0) {
                if (table_add(t, allocator, distance, height) != 0) {
                    fclose(file);
                    fmu_text_clear(message);
                    fmu_text_append(message, "out of memory reading the road profile");
                    return -1;
                }
                continue;
            }
        }
        if (t->count > 0 || header) {
            fclose(file);
            fmu_text_clear(message);
            fmu_text_append(message, "road profile ");
            fmu_text_append(message, path);
            fmu_text_append(message, ": row ");
            fmu_text_append_integer(message, number);
            fmu_text_append(message, " must be two numbers (distance, height), got ");
            *(char *)end = '\0';
            fmu_text_append_string_repr(message, line);
            return -1;
        }
        header = 1;
    }
    fclose(file);
    return 0;
}

/* MeasuredRoad.__post_init__: at least 2 rows, finite, heights within bounds, distance increasing. */
static int check_profile(const char *path, const table *t, fmu_text *message)
{
    size_t i;
    fmu_text_clear(message);
    if (t->count < 2) {
        profile_where(message, path);
        fmu_text_append(message, " must have at least 2 rows of distance, height; got ");
        fmu_text_append_integer(message, (long)t->count);
        return -1;
    }
    for (i = 0; i < 2 * t->count; ++i) {
        if (!isfinite(t->rows[i])) {
            profile_where(message, path);
            fmu_text_append(message, " must hold finite numbers only");
            return -1;
        }
    }
    for (i = 0; i < t->count; ++i) {
        if (fabs(t->rows[2 * i + 1]) > FMU_MAX_ROAD_HEIGHT) {
            profile_where(message, path);
            fmu_text_append(message, ": heights must lie within +-" FMU_MAX_ROAD_HEIGHT_TEXT " m, data row ");
            fmu_text_append_integer(message, (long)i + 1);
            fmu_text_append(message, " has ");
            fmu_text_append_real(message, t->rows[2 * i + 1]);
            fmu_text_append(message, " m");
            return -1;
        }
    }
    for (i = 1; i < t->count; ++i) {
        if (!(t->rows[2 * i] > t->rows[2 * i - 2])) {
            profile_where(message, path);
            fmu_text_append(message, ": distance must increase strictly, row ");
            fmu_text_append_integer(message, (long)i + 1);
            fmu_text_append(message, " has ");
            fmu_text_append_real(message, t->rows[2 * i]);
            fmu_text_append(message, " after ");
            fmu_text_append_real(message, t->rows[2 * i - 2]);
            return -1;
        }
    }
    return 0;
}

static int is_absolute(const char *path)
{
    return path[0] == '/' || path[0] == '\\' ||
           (((path[0] >= 'A' && path[0] <= 'Z') || (path[0] >= 'a' && path[0] <= 'z')) && path[1] == ':');
}

static fmu_model_status create(const sp_allocator *allocator, const fmu_value *v, const char *resource_dir,
                               void **model, fmu_text *message)
{
    sp_road_profile profile;
    sp_error error = {SP_OK, NULL, 0.0};
    road_model *m;
    table t = {NULL, 0, 0};
    double *distance = NULL;
    long Np = 0;
    const double ts = v[VR_CONTROLLER_SAMPLE_TIME].real;
    const char *kind = v[VR_ROAD_PROFILE].string;
    sp_status status;
    fmu_steps_of("controller.preview", v[VR_CONTROLLER_PREVIEW].real, ts, &Np, message);
    memset(&profile, 0, sizeof profile);
    profile.speed = v[VR_ROAD_SPEED].real;
    m = (road_model *)sp_allocate_bytes(allocator, sizeof *m);
    if (m == NULL) {
        fmu_text_append(message, "out of memory");
        return FMU_MODEL_FAILED;
    }
    if (strcmp(kind, "random") == 0) {
        profile.kind = SP_ROAD_RANDOM;
        profile.seed = (uint64_t)v[VR_ROAD_SEED].integer;
        profile.roughness = v[VR_ROAD_ROUGHNESS].real;
        if (profile.roughness == 0.0 &&  /* unset: the class value */
            sp_roughness_of_class(v[VR_ROAD_ISO_CLASS].string[0], &profile.roughness, &error) != SP_OK) {
            goto core_failure;
        }
    } else if (strcmp(kind, "bump") == 0) {
        profile.kind = SP_ROAD_BUMP;
        profile.bump_height = v[VR_ROAD_BUMP_HEIGHT].real;
        profile.bump_length = v[VR_ROAD_BUMP_LENGTH].real;
        profile.bump_start = v[VR_ROAD_BUMP_START].real;
    } else {
        const char *path = v[VR_ROAD_PATH].string;
        size_t i;
        int written;
        if (is_absolute(path) || resource_dir == NULL) {
            written = snprintf(m->path, sizeof m->path, "%s", path);
        } else {
            const size_t length = strlen(resource_dir);
            const int slash = length > 0 && (resource_dir[length - 1] == '/' || resource_dir[length - 1] == '\\');
            written = snprintf(m->path, sizeof m->path, "%s%s%s", resource_dir, slash ? "" : "/", path);
        }
        if (written < 0 || (size_t)written >= sizeof m->path) {
            fmu_text_clear(message);
            fmu_text_append(message, "road.path is too long, got ");
            fmu_text_append_string_repr(message, path);
            sp_release(allocator, m);
            return FMU_MODEL_FAILED;
        }
        if (read_profile(m->path, allocator, &t, message) != 0 || check_profile(m->path, &t, message) != 0) {
            sp_release(allocator, t.rows);
            sp_release(allocator, m);
            return FMU_MODEL_FAILED;
        }
        distance = sp_allocate_doubles(allocator, 2 * t.count);
        if (distance == NULL) {
            sp_release(allocator, t.rows);
            sp_release(allocator, m);
            fmu_text_append(message, "out of memory");
            return FMU_MODEL_FAILED;
        }
        for (i = 0; i < t.count; ++i) {
            distance[i] = t.rows[2 * i];
            distance[t.count + i] = t.rows[2 * i + 1];
        }
        sp_release(allocator, t.rows);
        profile.kind = SP_ROAD_MEASURED;
        profile.count = t.count;
        profile.distance = distance;
        profile.height = distance + t.count;
    }
    status = sp_road_with_lookahead_create(&m->road, &profile, ts, (int)Np, v[VR_NOISE_PREVIEW].real,
                                           (uint64_t)v[VR_NOISE_SEED].integer, allocator, &error);
    sp_release(allocator, distance);  /* the road keeps its own copy */
    if (status == SP_ERROR_PROFILE_END) {
        fmu_text_clear(message);
        fmu_text_append(message, "road profile ");
        fmu_text_append(message, m->path);
        fmu_text_append(message, " is too short for the look-ahead of controller.preview = ");
        fmu_text_append_real(message, v[VR_CONTROLLER_PREVIEW].real);
        fmu_text_append(message, " s");
        sp_release(allocator, m);
        return FMU_MODEL_FAILED;
    }
    if (status != SP_OK) {
        goto core_failure;
    }
    *model = m;
    return FMU_MODEL_OK;

core_failure:
    fmu_text_clear(message);
    fmu_append_core_error(message, &error);
    sp_release(allocator, m);
    return FMU_MODEL_FAILED;
}

static void outputs(void *model, fmu_value *v)
{
    const road_model *m = (const road_model *)model;
    sp_road_outputs o;
    /* The step before checked that the readings of this k exist, so this cannot fail. */
    if (sp_road_with_lookahead_outputs(&m->road, &o) == SP_OK) {
        v[VR_ROAD_HEIGHT].real = o.road_height;
        v[VR_ROAD_RATE].real = o.road_rate;
        v[VR_PREVIEW_MEASUREMENT].real = o.preview_measurement;
    }
}

static fmu_model_status step(void *model, const fmu_value *v, fmu_text *message)
{
    road_model *m = (road_model *)model;
    const sp_road_profile *p = &m->road.profile;
    (void)v;
    if (sp_road_with_lookahead_step(&m->road) == SP_OK) {
        return FMU_MODEL_OK;
    }
    fmu_text_clear(message);
    fmu_text_append(message, "road profile ");
    fmu_text_append(message, m->path);
    fmu_text_append(message, " ends at ");
    fmu_text_append_real(message, p->distance[p->count - 1]);
    fmu_text_append(message, " m, the run needs more at ");
    fmu_text_append_real(message, p->speed);
    fmu_text_append(message, " m/s (t=");
    fmu_text_append_real(message, (double)(m->road.step_count + 1) * m->road.sample_time);
    fmu_text_append(message, " s, with the look-ahead)");
    return FMU_MODEL_FAILED;
}

/* The evolving state: this record; for a random profile then a random_road_state and the rate
 * ring (preview_steps + 1 doubles, w1(k) at head). */
typedef struct road_state {
    int64_t step_count;        /* the FMU's count of completed steps */
    double eta;
    fmu_generator_state rng;   /* look-ahead noise */
} road_state;

typedef struct random_road_state {
    fmu_generator_state road_rng;
    int64_t head;              /* 0..preview_steps */
    double height;
} random_road_state;

static size_t ring_size(const sp_road_with_lookahead *r)
{
    return r->profile.kind == SP_ROAD_RANDOM ? (size_t)r->preview_steps + 1 : 0;
}

static size_t state_size(const void *model)
{
    const sp_road_with_lookahead *r = &((const road_model *)model)->road;
    const size_t ring = ring_size(r);
    return sizeof(road_state) + (ring ? sizeof(random_road_state) + ring * sizeof(double) : 0);
}

static void save_state(const void *model, unsigned char *blob)
{
    const sp_road_with_lookahead *r = &((const road_model *)model)->road;
    const size_t ring = ring_size(r);
    road_state s;
    memset(&s, 0, sizeof s);
    s.step_count = r->step_count;
    s.eta = r->eta;
    fmu_save_generator(&r->rng, &s.rng);
    memcpy(blob, &s, sizeof s);
    if (ring) {
        random_road_state t;
        memset(&t, 0, sizeof t);
        fmu_save_generator(&r->road_rng, &t.road_rng);
        t.head = (int64_t)r->head;
        t.height = r->height;
        memcpy(blob + sizeof s, &t, sizeof t);
        memcpy(blob + sizeof s + sizeof t, r->rates, ring * sizeof(double));
    }
}

static int check_state(const void *model, const unsigned char *blob, long steps, fmu_text *message)
{
    const road_model *m = (const road_model *)model;
    const sp_road_with_lookahead *r = &m->road;
    road_state s;
    memcpy(&s, blob, sizeof s);
    if (fmu_check_range(message, "road state", "step_count", s.step_count, steps, steps,
                        " (the FMU's count of completed steps)") != 0 ||
        fmu_check_generator(message, "road state", "the look-ahead generator", &s.rng) != 0) {
        return -1;
    }
    if (ring_size(r)) {
        random_road_state t;
        memcpy(&t, blob + sizeof s, sizeof t);
        return fmu_check_range(message, "road state", "head", t.head, 0, r->preview_steps,
                               " (the rate ring of controller.preview)") != 0 ||
                       fmu_check_generator(message, "road state", "the road generator", &t.road_rng) != 0
                   ? -1
                   : 0;
    }
    if (r->profile.kind == SP_ROAD_MEASURED) {
        sp_road_with_lookahead at = *r;  /* the readings of step_count must be on the profile */
        sp_road_outputs o;
        at.step_count = (long)s.step_count;
        if (sp_road_with_lookahead_outputs(&at, &o) != SP_OK) {
            fmu_text_append(message, "road state: step_count ");
            fmu_text_append_integer(message, (long)s.step_count);
            fmu_text_append(message, " is past the end of road profile ");
            fmu_text_append(message, m->path);
            return -1;
        }
    }
    return 0;
}

static void restore_state(void *model, const unsigned char *blob)
{
    sp_road_with_lookahead *r = &((road_model *)model)->road;
    const size_t ring = ring_size(r);
    road_state s;
    memcpy(&s, blob, sizeof s);
    r->step_count = (long)s.step_count;
    r->eta = s.eta;
    fmu_load_generator(&r->rng, &s.rng);
    if (ring) {
        random_road_state t;
        memcpy(&t, blob + sizeof s, sizeof t);
        fmu_load_generator(&r->road_rng, &t.road_rng);
        r->head = (size_t)t.head;
        r->height = t.height;
        memcpy(r->rates, blob + sizeof s + sizeof t, ring * sizeof(double));
    }
}

const fmu_model fmu_road_model = {create, destroy, outputs, step, state_size, save_state, check_state,
                                  restore_state};
